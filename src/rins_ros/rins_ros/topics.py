"""
The topic contract of rins (docs/design.md section 6): every topic's name, type and QoS.

The nodes, the recorder, the batch bag writer and offline navigation all take their topics
from here, so a name, a type or a QoS is written once.

Names
    Data topics have relative names (``imu/data_raw``): they follow the node's namespace, so
    ``--ros-args -r __ns:=/ins_a`` moves a node and its topics together. ``/clock`` (one
    simulated time for every instance), ``/diagnostics`` (the ROS convention: one
    aggregated topic, statuses told apart by name), ``/tf`` and ``/tf_static`` (tf2's:
    frames are told apart by their prefix) and the back-pressure topic are absolute.
QoS
    Data topics are reliable and keep everything until every reliable subscriber has it
    (:data:`LOSSLESS`): a lost sample ends the navigation. A reliable writer also serves
    best-effort readers (``SensorDataQoS``), which then simply get what the network
    delivers and never slow the writer down. ``/tf`` is reliable and keep-last (as tf2's
    listeners subscribe; deep enough for a recorder within the back-pressure window, and a
    viewer that stops reading never blocks the time source); ``/tf_static`` and
    ``robot_description`` are transient-local (latched), as tf2 and robot_state_publisher
    expect.
"""

from dataclasses import dataclass
import importlib

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

LOSSLESS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_ALL)
"""Reliable, keep all: a writer whose reliable readers lag is held back, never drops."""

CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST)
"""/clock only needs its latest value; keep-last never blocks the time source."""

DIAGNOSTICS_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                             history=HistoryPolicy.KEEP_LAST)
"""Reliable and deep enough that a recorder held within the back-pressure window misses
nothing, but keep-last: a status report must never block a node."""

# Only the latest report of each consumer matters: keep-last never blocks a consumer, and
# transient-local hands a time source that matches late the last report it missed. The
# topic has no key, so all consumers share one reader queue: it must hold more than the
# reports that arrive between two takes, or one consumer's reports could always be
# overwritten by the others' and it would look stuck.
TF_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                    history=HistoryPolicy.KEEP_LAST)
"""/tf: reliable keep-last, as tf2's TransformListener subscribes (depth 100 there)."""

LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""/tf_static and robot_description: the last message, kept for late subscribers."""

PROGRESS_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
PROGRESS_MONITOR_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                  history=HistoryPolicy.KEEP_LAST,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL)


@dataclass(frozen=True)
class Topic:
    """
    One topic of the contract.

    Attributes
    ----------
    name : str, as the nodes create it (relative names follow the node's namespace)
    msgtype : str, e.g. ``'sensor_msgs/msg/Imu'``
    qos : the publishers' (and the lossless subscribers') QoS
    description : what it carries, for documentation and ``--help``
    """

    name: str
    msgtype: str
    qos: QoSProfile
    description: str

    def resolve(self, namespace: str = '/') -> str:
        """The absolute name under ``namespace`` (absolute names stay as they are)."""
        if self.name.startswith('/'):
            return self.name
        return join_namespace(namespace, self.name)

    @property
    def message_class(self) -> type:
        """The rclpy message class."""
        return message_class(self.msgtype)


def join_namespace(namespace: str, name: str) -> str:
    """``'/ins_a'`` and ``'imu/data_raw'`` -> ``'/ins_a/imu/data_raw'``; ``'/'`` -> root."""
    prefix = '/' + namespace.strip('/')
    return (prefix.rstrip('/') + '/' + name.lstrip('/')) if prefix != '/' else '/' + name


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``'package/msg/Name'``."""
    package, _, name = msgtype.split('/')
    cls: type = getattr(importlib.import_module(f'{package}.msg'), name)
    return cls


CLOCK = Topic('/clock', 'rosgraph_msgs/msg/Clock', CLOCK_QOS,
              'simulated time, published by the time source (the turntable)')
JOINT_STATES = Topic('turntable/joint_states', 'sensor_msgs/msg/JointState', LOSSLESS,
                     'gimbal angles (rad, encoder readings) and rates (rad/s), joints outer '
                     'and inner, one per IMU sample tick')
IMU_RAW = Topic('imu/data_raw', 'sensor_msgs/msg/Imu', LOSSLESS,
                'erroneous IMU output in imu_link (m): interval-mean rates dtheta/dt, dv/dt')
IMU_DTHETA = Topic('imu/dtheta', 'geometry_msgs/msg/Vector3Stamped', LOSSLESS,
                   'angle increments (rad) in imu_link, with publish_increments')
IMU_DV = Topic('imu/dv', 'geometry_msgs/msg/Vector3Stamped', LOSSLESS,
               'velocity increments (m/s) in imu_link, with publish_increments')
TRUTH_ODOMETRY = Topic('truth/odometry', 'nav_msgs/msg/Odometry', LOSSLESS,
                       'true vehicle pose in odom (ENU) and twist in base_link')
TRUTH_FIX = Topic('truth/fix', 'sensor_msgs/msg/NavSatFix', LOSSLESS,
                  'true geodetic position')
NAV_ODOMETRY = Topic('nav/odometry', 'nav_msgs/msg/Odometry', LOSSLESS,
                     'navigated vehicle pose in odom (ENU) and twist in base_link')
NAV_FIX = Topic('nav/fix', 'sensor_msgs/msg/NavSatFix', LOSSLESS,
                'navigated geodetic position')
IMU_DATA = Topic('imu/data', 'sensor_msgs/msg/Imu', LOSSLESS,
                 'IMU rates and specific force in base_link with the navigated orientation '
                 '(as INS drivers publish)')
TF = Topic('/tf', 'tf2_msgs/msg/TFMessage', TF_QOS,
           'gimbal transforms (turntable, per joint state), odom -> base_link (nav)')
TF_STATIC = Topic('/tf_static', 'tf2_msgs/msg/TFMessage', LATCHED_QOS,
                  'fixed transforms: base_link -> turntable_base, the IMU mounting')
ROBOT_DESCRIPTION = Topic('robot_description', 'std_msgs/msg/String', LATCHED_QOS,
                          'URDF of the turntable with the IMU mounted')
DIAGNOSTICS = Topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', DIAGNOSTICS_QOS,
                    'status of every node: step, samples, stream issues, error figures')
AIDING_FIX = Topic('aiding/fix', 'sensor_msgs/msg/NavSatFix', LOSSLESS,
                   'position fixes for the nav filter (GNSS, a known mooring): latitude and '
                   'longitude with their ENU covariance (m^2); STATUS_NO_FIX ones are ignored')
AIDING_VELOCITY = Topic('aiding/velocity', 'geometry_msgs/msg/TwistWithCovarianceStamped',
                        LOSSLESS, 'velocity measurements for the nav filter: frame odom, E N '
                        'in n (the up component unused); frame base_link, all three in the '
                        'vehicle frame (log, DVL); the linear covariance diagonal is the noise')
AIDING_HEIGHT = Topic('aiding/height', 'geometry_msgs/msg/PoseWithCovarianceStamped',
                      LOSSLESS, 'height references for the damped vertical channel: frame '
                      'odom, pose.position.z the height above the odom origin (m) and '
                      'covariance[14] its variance (m^2, > 0); x, y and the orientation unused')
PROGRESS = Topic('/rins/progress', 'std_msgs/msg/Header', PROGRESS_QOS,
                 "each consumer's last completed stamp (the time source's back-pressure)")

CONTRACT: tuple[Topic, ...] = (
    CLOCK, JOINT_STATES, IMU_RAW, IMU_DTHETA, IMU_DV, TRUTH_ODOMETRY, TRUTH_FIX,
    NAV_ODOMETRY, NAV_FIX, IMU_DATA, DIAGNOSTICS, TF, TF_STATIC, ROBOT_DESCRIPTION,
    AIDING_FIX, AIDING_VELOCITY, AIDING_HEIGHT,
)
"""Every topic of the contract (the back-pressure topic is the live system's own)."""

RECORDED: tuple[Topic, ...] = (
    CLOCK, JOINT_STATES, IMU_RAW, TRUTH_ODOMETRY, TRUTH_FIX, NAV_ODOMETRY, NAV_FIX,
    IMU_DATA, DIAGNOSTICS, TF, TF_STATIC, ROBOT_DESCRIPTION,
)
"""What ``rins launch --bag`` records: the whole contract but the optional increments."""

SHARED_BY_INSTANCES: tuple[Topic, ...] = (CLOCK, JOINT_STATES, DIAGNOSTICS, TF, TF_STATIC)
"""Topics of the one time source (turntable) that every instance of ``--instances`` uses."""


def recorded_topics(namespace: str = '/') -> tuple[str, ...]:
    """The absolute names of :data:`RECORDED` under ``namespace``."""
    return tuple(t.resolve(namespace) for t in RECORDED)


def instance_topics(instances: list[str]) -> tuple[str, ...]:
    """What a bag of several instances records: the shared topics, then each instance's."""
    names = [t.resolve() for t in SHARED_BY_INSTANCES]
    for instance in instances:
        names += [t.resolve(instance) for t in RECORDED if t not in SHARED_BY_INSTANCES]
    return tuple(names)


def contract_topic(name: str) -> Topic | None:
    """
    The contract's topic of an absolute topic name, in any namespace, or None.

    ``/ins_a/imu/data_raw`` is :data:`IMU_RAW` like ``/imu/data_raw``.
    """
    for topic in CONTRACT:
        if topic.name.startswith('/'):
            if name == topic.name:
                return topic
        elif name == '/' + topic.name or name.endswith('/' + topic.name):
            return topic
    return None


def contract_type(name: str) -> str | None:
    """The type of an absolute topic name on the contract, in any namespace, or None."""
    topic = contract_topic(name)
    return topic.msgtype if topic is not None else None
