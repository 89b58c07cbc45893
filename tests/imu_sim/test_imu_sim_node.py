"""
The IMU simulator node, in an isolated rclpy context, publishes exactly the core's samples.
"""

from collections.abc import Callable
import time
import uuid

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState, NavSatFix

from rins_core.config import IMU_SIM_PARAMS, imu_errors_from_params, seconds_from_ns
from rins_core.imu_model import ImuErrorInjector
from rins_core.imu_truth import TruthGenerator
from rins_core.params import defaults
from rins_core.schedule import builtin_scheme
from rins_core.trajectory import default_scenario
from rins_core.turntable import Turntable
from rins_imu_sim.imu_sim_node import ImuSimNode
from rins_ros.ros_conversions import joint_state_message, ns_from_time
from rins_ros.topics import LOSSLESS

PERIOD_NS = 10_000_000  # 100 Hz
EPS = np.finfo(float).eps
TOPICS = ('/turntable/joint_states', '/imu/data_raw', '/truth/odometry', '/truth/fix',
          '/imu/dtheta', '/imu/dv', '/diagnostics')


def isolated_topics() -> tuple[dict[str, str], list[str]]:
    """
    Private names for the node's topics, and the remapping arguments that give them.

    The live-system tests run real turntable and IMU processes in the same ROS domain; a
    straggler publishing /turntable/joint_states would otherwise feed this node too.
    """
    prefix = f'/test_{uuid.uuid4().hex[:12]}'
    names = {topic: prefix + topic for topic in TOPICS}
    args = ['--ros-args']
    for topic, name in names.items():
        args += ['-r', f'{topic}:={name}']
    return names, args


def spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool],
               timeout_s: float, feed: Callable[[], None] = lambda: None) -> None:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        feed()
        executor.spin_once(timeout_sec=0.02)
    assert done(), f'condition not met within {timeout_s} s'


class Harness:
    """A plain joint-state publisher and listeners of every output, around the node."""

    def __init__(self, context: Context, node: ImuSimNode, joints: list[JointState],
                 names: dict[str, str]) -> None:
        self.node = node
        self.peer = Node('peer', context=context)
        self.publisher = self.peer.create_publisher(JointState, names['/turntable/joint_states'],
                                                    LOSSLESS)
        self.imu: list[Imu] = []
        self.odometry: list[Odometry] = []
        self.fix: list[NavSatFix] = []
        self.dtheta: list[Vector3Stamped] = []
        self.dv: list[Vector3Stamped] = []
        self.diagnostics: list[DiagnosticArray] = []
        for msgtype, topic, sink in (
                (Imu, '/imu/data_raw', self.imu), (Odometry, '/truth/odometry', self.odometry),
                (NavSatFix, '/truth/fix', self.fix), (Vector3Stamped, '/imu/dtheta', self.dtheta),
                (Vector3Stamped, '/imu/dv', self.dv),
                (DiagnosticArray, '/diagnostics', self.diagnostics)):
            self.peer.create_subscription(msgtype, names[topic], sink.append, LOSSLESS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.peer)
        self.executor.add_node(node)
        self.pending = list(joints)

    def feed(self) -> None:
        """Publish a few joint states per spin, so the keep-all queues never fill."""
        for msg in self.pending[:20]:
            self.publisher.publish(msg)
        del self.pending[:20]

    def run(self, n_imu: int, timeout_s: float = 60.0) -> None:
        # Wait until the node's subscription has matched, so nothing is sent into the void.
        spin_until(self.executor, lambda: self.publisher.get_subscription_count() > 0, 10.0)
        spin_until(self.executor, lambda: len(self.imu) >= n_imu and not self.pending,
                   timeout_s, self.feed)
        # A little longer: anything beyond n_imu would be a bug.
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()


def zha16_joint_states(n: int) -> tuple[np.ndarray, np.ndarray, list[JointState]]:
    """Joint states k = 0 .. n of the ideal zha16 turntable, as the turntable node sends."""
    state = Turntable(builtin_scheme('zha16')).state(
        seconds_from_ns(np.arange(n + 1) * PERIOD_NS))
    msgs = [joint_state_message(k * PERIOD_NS, state.alpha[k], state.beta[k],
                                state.alpha_rate[k], state.beta_rate[k]) for k in range(n + 1)]
    return state.alpha, state.beta, msgs


def test_imu_samples_are_the_cores_increments_with_errors(context: Context) -> None:
    n = 1000  # 10 s of zha16 at 100 Hz (the first outer turn)
    alpha, beta, joints = zha16_joint_states(n)
    names, remap = isolated_topics()
    node = ImuSimNode(context=context, cli_args=remap, parameter_overrides=[
        Parameter('mount', value='body_diagonal'), Parameter('publish_increments', value=True),
        Parameter('seed', value=11), Parameter('error_draw', value='gaussian')])
    harness = Harness(context, node, joints, names)
    harness.run(n)
    harness.close()

    assert len(harness.imu) == n and node.samples == n and node.anomalies == 0
    stamps = np.array([ns_from_time(m.header.stamp) for m in harness.imu])
    # Sample k covers (t_(k-1), t_k] and carries the joint state's stamp t_k exactly.
    np.testing.assert_array_equal(stamps, np.arange(1, n + 1) * PERIOD_NS)
    assert all(m.header.frame_id == 'imu_link' for m in harness.imu)
    assert all(m.orientation_covariance[0] == -1.0 for m in harness.imu)

    # The core, the same samples: truth from the joint-state angles, errors drawn from the
    # seed as every batch run draws them.
    assert node.truth is not None
    truth = TruthGenerator(default_scenario(), None, 'body_diagonal', 100.0,
                           nodes=node.truth.nodes).increments_at_ticks(0, alpha, beta)
    values = defaults(IMU_SIM_PARAMS)
    values['seed'] = 11
    values['error_draw'] = 'gaussian'
    injector = ImuErrorInjector(imu_errors_from_params(values), 100.0)
    dtheta, dv = injector.apply(truth.dtheta_m, truth.dv_m)
    dt = PERIOD_NS / 1e9
    w = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
                  for m in harness.imu])
    a = np.array([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
                  for m in harness.imu])
    # rate = increment / dt then rate * dt: two roundings of half an ulp each, so within
    # 2 ulp relative (the increments themselves are bit-identical, see /imu/dtheta below).
    np.testing.assert_allclose(w * dt, dtheta, rtol=2 * EPS, atol=0)
    np.testing.assert_allclose(a * dt, dv, rtol=2 * EPS, atol=0)
    np.testing.assert_array_equal(
        np.array([[m.vector.x, m.vector.y, m.vector.z] for m in harness.dtheta]), dtheta)
    np.testing.assert_array_equal(
        np.array([[m.vector.x, m.vector.y, m.vector.z] for m in harness.dv]), dv)
    assert all(m.header.frame_id == 'imu_link' for m in harness.dtheta)

    # The truth topics: one per sample at the same stamps, starting at the origin.
    assert [ns_from_time(m.header.stamp) for m in harness.odometry] == list(stamps)
    assert [ns_from_time(m.header.stamp) for m in harness.fix] == list(stamps)
    assert all(m.child_frame_id == 'base_link' for m in harness.odometry)
    assert abs(harness.odometry[0].pose.pose.position.x) < 1e-9
    assert harness.odometry[0].pose.covariance[0] == 0.0
    assert harness.fix[0].latitude == pytest.approx(np.degrees(default_scenario().latitude))
    # Diagnostics a few times per simulated second, with count, stamp and selection.
    diags = [d for d in harness.diagnostics if d.status[0].name == 'imu_sim']
    assert 30 <= len(diags) <= 50
    values = {kv.key: kv.value for kv in diags[-1].status[0].values}
    assert values['errors'] == 'all' and int(values['last_stamp_ns']) <= n * PERIOD_NS
    assert values['error_draw'] == 'gaussian'
    assert int(values['samples']) >= n - 25


def test_gaps_duplicates_and_reordering_are_reported_not_filled(context: Context) -> None:
    _, _, joints = zha16_joint_states(60)
    # Drop joint state 20 (a gap 19 -> 21), repeat 30, send 41 before 40.
    sent = joints[:20] + joints[21:31] + [joints[30]] + joints[31:40] + [joints[41], joints[40]] \
        + joints[42:]
    names, remap = isolated_topics()
    node = ImuSimNode(context=context, cli_args=remap)
    harness = Harness(context, node, sent, names)
    harness.run(56)
    harness.close()
    stamps = [ns_from_time(m.header.stamp) // PERIOD_NS for m in harness.imu]
    # Samples 20 and 21 need joint state 20; 40 and 41 need joint state 40, which came
    # late and is ignored (39 -> 41 is a gap). The stream resumes at each following state.
    assert stamps == [k for k in range(1, 61) if k not in (20, 21, 40, 41)]
    assert node.anomalies == 4  # gap 19 -> 21, duplicate 30, gap 39 -> 41, 40 after 41
    texts = [kv.value for d in harness.diagnostics for kv in d.status[0].values
             if kv.key == 'last_anomaly']
    assert any('gap' in t and '190000000 ns -> 210000000 ns' in t for t in texts)
    assert any('duplicate' in t and '300000000' in t for t in texts)
    assert any('out-of-order' in t and '400000000 ns after 410000000 ns' in t for t in texts)


def test_bad_parameter_is_rejected_naming_it(context: Context) -> None:
    from rins_core.params import ParamError

    with pytest.raises(ParamError, match=r'imu_sim_node\.mount = .diagonal'):
        ImuSimNode(context=context, parameter_overrides=[Parameter('mount', value='diagonal')])
    with pytest.raises(ParamError, match=r'imu_sim_node\.errors'):
        ImuSimNode(context=context,
                   parameter_overrides=[Parameter('errors', value='bias,nonsense')])
