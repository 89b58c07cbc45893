"""
The nav node: strapdown navigation of the IMU with turntable rotation compensation.

A thin ROS shell around :class:`rins_nav.navigator.Navigator` (which ``rins nav`` runs on
bags too): messages become numbers here, the navigator pairs and integrates them a batch at a
time (:mod:`rins_ros.batching`), and its solutions and stream issues are published.
"""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped, TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState, NavSatFix
from tf2_msgs.msg import TFMessage

from rins_core.config import mounting_from_params
from rins_core.rep103 import C_b_n_from_ros_orientation, vector_base_link_to_b
from rins_core.units import DEG
from rins_nav.messages import (
    DIAGNOSTIC_NAME,
    ImuDataEncoder,
    feed_aiding_fix,
    feed_aiding_height,
    feed_aiding_velocity,
    issue_diagnostic,
    no_fix_message,
    odom_transforms,
    solution_messages,
    status_diagnostic,
    waiting_fix_messages,
)
from rins_nav.navigator import Navigator, TruthComparer, degrees, navigator_from_params
from rins_ros.batching import SampleBatcher
from rins_ros.cdr import CdrError, read_imu, read_joint_state
from rins_ros.live_params import NAV_NODE_PARAMS
from rins_ros.node_main import run_node
from rins_ros.parameters import declare_and_validate
from rins_ros.progress import ProgressReporter, full_name
from rins_ros.ros_conversions import (
    diagnostic_array,
    joint_reading_values,
    ns_from_time,
    tf_message,
)
from rins_ros.topics import (
    AIDING_FIX,
    AIDING_HEIGHT,
    AIDING_VELOCITY,
    DIAGNOSTICS,
    IMU_DATA,
    IMU_RAW,
    JOINT_STATES,
    NAV_FIX,
    NAV_ODOMETRY,
    TF,
    TRUTH_FIX,
    TRUTH_ODOMETRY,
)


class NavNode(Node):
    """
    Strapdown navigator with rotation compensation (rins_nav).

    Subscribes /imu/data_raw (sensor_msgs/Imu) and /turntable/joint_states
    (sensor_msgs/JointState), paired by exact stamp; publishes /nav/odometry
    (nav_msgs/Odometry, odom -> base_link, REP-103), /nav/fix (sensor_msgs/NavSatFix) at
    output_rate_hz and /diagnostics (status, samples, every stream issue, and with use_truth
    the errors against /truth/fix and /truth/odometry). Parameters: the mounting, the
    scenario (its true state at the first joint state starts the navigation), the known IMU
    errors (calibrated_*), output_rate_hz and use_truth; start (truth or align), the
    alignment and the filter (covariances on /nav/odometry and /nav/fix, alignment phase and
    biases on /diagnostics, /nav/fix STATUS_NO_FIX while aligning).
    """

    def __init__(self, **kwargs: object) -> None:
        super().__init__('nav_node', **kwargs)  # type: ignore[arg-type]
        params = declare_and_validate(self, NAV_NODE_PARAMS)
        self._mount = mounting_from_params(params)[0]
        self._frame_prefix = str(params['frame_prefix'])
        self._publish_imu_data = bool(params['publish_imu_data'])
        self._navigator = navigator_from_params(params, section=self.get_name(),
                                                every_sample=self._publish_imu_data)
        # Covariances of imu/data_raw (constant: the noise model), turned into base_link.
        self._imu_covariance = ([0.0] * 9, [0.0] * 9)
        self._published = 0
        self._last_fix: NavSatFix | None = None
        self._no_fix_sent = False
        self._odometry_pub = self.create_publisher(Odometry, NAV_ODOMETRY.name,
                                                   NAV_ODOMETRY.qos)
        self._fix_pub = self.create_publisher(NavSatFix, NAV_FIX.name, NAV_FIX.qos)
        self._imu_data_pub = self.create_publisher(Imu, IMU_DATA.name, IMU_DATA.qos) \
            if self._publish_imu_data else None
        # Per IMU sample: serialised from a template (building messages cost more).
        self._imu_data = ImuDataEncoder(frame_prefix=self._frame_prefix)
        self._tf_pub = self.create_publisher(TFMessage, TF.name, TF.qos) \
            if params['publish_tf'] else None
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name,
                                               DIAGNOSTICS.qos)
        # Every sample matters (a lost one ends the navigation): lossless inputs.
        self.create_subscription(Imu, IMU_RAW.name, self._on_imu, IMU_RAW.qos, raw=True)
        self.create_subscription(JointState, JOINT_STATES.name, self._on_joint_state,
                                 JOINT_STATES.qos, raw=True)
        if self._navigator.has_filter:
            # Aiding for the filter, each at its own rate and noise (from the messages).
            self.create_subscription(NavSatFix, AIDING_FIX.name, self._on_aiding_fix,
                                     AIDING_FIX.qos)
            self.create_subscription(TwistWithCovarianceStamped, AIDING_VELOCITY.name,
                                     self._on_aiding_velocity, AIDING_VELOCITY.qos)
        if params['vertical_channel'] == 'damped' or (
                params['vertical_channel'] == 'free' and self._navigator.has_filter):
            # Height references for the damped vertical channel (the plain strapdown's), or
            # the filter's height measurement with the free channel.
            self.create_subscription(PoseWithCovarianceStamped, AIDING_HEIGHT.name,
                                     self._on_aiding_height, AIDING_HEIGHT.qos)
        # Back-pressure of the live system: tell the time source how far the navigation is.
        # The aiding topics may never have a publisher: not waited for (else no start).
        self._progress = ProgressReporter(self, full_name(self), optional_topics=(
            AIDING_FIX.name, AIDING_VELOCITY.name, AIDING_HEIGHT.name))
        self._reported_ns = -1
        # The navigator steps once per batch of messages: its per-call costs, once per batch.
        self._last_stamp_ns = 0
        self._batcher = SampleBatcher(self, self._work)
        self._truth: TruthComparer | None = None
        if params['use_truth']:
            self._truth = TruthComparer()
            self.create_subscription(Odometry, TRUTH_ODOMETRY.name, self._on_truth_odometry,
                                     TRUTH_ODOMETRY.qos)
            self.create_subscription(NavSatFix, TRUTH_FIX.name, self._on_truth_fix,
                                     TRUTH_FIX.qos)
        self.get_logger().info(f'mount {self._mount}; waiting for {JOINT_STATES.name} and '
                               f'{IMU_RAW.name}')

    @property
    def navigator(self) -> Navigator:
        """The navigator (for tests and composition)."""
        return self._navigator

    def _on_imu(self, data: bytes) -> None:
        # Raw subscriptions: the numbers read from the CDR bytes, no rclpy message built.
        try:
            imu = read_imu(data)
        except CdrError as exc:
            self.get_logger().error(str(exc))
            return
        self._imu_covariance = (imu.angular_velocity_covariance,
                                imu.linear_acceleration_covariance)
        self._navigator.add_imu(imu.stamp_ns, imu.angular_velocity, imu.linear_acceleration)
        self._last_stamp_ns = imu.stamp_ns
        self._batcher.added()

    def _on_joint_state(self, data: bytes) -> None:
        try:
            values = joint_reading_values(read_joint_state(data))
        except ValueError as exc:  # CdrError included
            self.get_logger().error(str(exc))
            return
        self._navigator.add_joint_state(*values)
        self._last_stamp_ns = values[0]
        self._batcher.added()

    def _work(self) -> None:
        """Navigate what has come (a batch of messages, :mod:`rins_ros.batching`)."""
        self._advance(self._last_stamp_ns)

    def _on_aiding_fix(self, msg: NavSatFix) -> None:
        try:
            feed_aiding_fix(self._navigator, msg)
        except ValueError as exc:
            self.get_logger().error(f'{AIDING_FIX.name}: {exc}; message ignored')

    def _on_aiding_velocity(self, msg: TwistWithCovarianceStamped) -> None:
        try:
            feed_aiding_velocity(self._navigator, msg, frame_prefix=self._frame_prefix)
        except ValueError as exc:
            self.get_logger().error(f'{AIDING_VELOCITY.name}: {exc}; message ignored')

    def _on_aiding_height(self, msg: PoseWithCovarianceStamped) -> None:
        try:
            feed_aiding_height(self._navigator, msg, frame_prefix=self._frame_prefix)
        except ValueError as exc:
            self.get_logger().error(f'{AIDING_HEIGHT.name}: {exc}; message ignored')

    def _on_truth_odometry(self, msg: Odometry) -> None:
        assert self._truth is not None
        q, v = msg.pose.pose.orientation, msg.twist.twist.linear
        C_b_n = C_b_n_from_ros_orientation([q.x, q.y, q.z, q.w])
        self._truth.add_pose(ns_from_time(msg.header.stamp), C_b_n,
                             C_b_n @ vector_base_link_to_b([v.x, v.y, v.z]))
        self._publish_errors()

    def _on_truth_fix(self, msg: NavSatFix) -> None:
        assert self._truth is not None
        self._truth.add_fix(ns_from_time(msg.header.stamp), msg.latitude * DEG,
                            msg.longitude * DEG)
        self._publish_errors()

    def _publish_errors(self) -> None:
        if self._truth is None:
            return
        for stamp, figures in self._truth.take():
            self._diag_pub.publish(diagnostic_array(stamp, DIAGNOSTIC_NAME + '/errors',
                                                    figures))

    def _advance(self, stamp_ns: int) -> None:
        nav = self._navigator
        solution = nav.step()
        for issue in nav.take_issues():
            # One call site per severity: rclpy's logger fixes a call site's severity at its
            # first use and raises if the same line logs at another.
            if issue.halts:
                self.get_logger().error(issue.text)
            else:
                self.get_logger().warning(issue.text)
            self._diag_pub.publish(issue_diagnostic(stamp_ns, issue, nav.samples))
        if self._imu_data_pub is not None:
            for imu in self._imu_data.encode(solution, *self._imu_covariance):
                self._imu_data_pub.publish(imu)
        for _, odometry, fix in solution_messages(nav, solution,
                                                  frame_prefix=self._frame_prefix):
            self._odometry_pub.publish(odometry)
            self._fix_pub.publish(fix)
            self._last_fix = fix
            self._published += 1
        waiting = nav.take_waiting()
        for fix in waiting_fix_messages(nav, waiting, frame_prefix=self._frame_prefix):
            self._fix_pub.publish(fix)  # aligning: STATUS_NO_FIX, no odometry yet
        if self._tf_pub is not None:
            transforms = odom_transforms(nav, solution, frame_prefix=self._frame_prefix)
            if transforms:
                self._tf_pub.publish(tf_message(transforms))
        if nav.halted and not self._no_fix_sent:
            # Consumers that only read /nav/fix must learn that the position is gone.
            self._no_fix_sent = True
            last = ns_from_time(self._last_fix.header.stamp) if self._last_fix else -1
            self._fix_pub.publish(no_fix_message(max(stamp_ns, last + 1), self._last_fix))
        # After a halt the inputs are only dropped; report them done so the pipeline ends.
        done = stamp_ns if nav.halted else nav.done_ns
        if done is not None and done > self._reported_ns:
            self._reported_ns = done
            self._progress.report(done)
        if self._truth is not None and len(solution):
            self._truth.add_solution(solution)
            self._publish_errors()
        outputs = solution.outputs()
        if len(outputs):  # a status at the output rate, not per IMU sample
            self._diag_pub.publish(status_diagnostic(int(outputs.stamp_ns[-1]), nav, {
                'outputs': self._published,
                'latitude_deg': float(degrees(outputs.latitude[-1:])[0]),
                'longitude_deg': float(degrees(outputs.longitude[-1:])[0]),
            }))
        elif waiting:
            self._diag_pub.publish(status_diagnostic(waiting[-1], nav,
                                                     {'outputs': self._published}))


def main() -> None:
    """Entry point of ``ros2 run rins_nav nav_node``."""
    raise SystemExit(run_node(NavNode))
