"""
The nav node, in an isolated rclpy context, navigates exactly as the batch runner does.

Joint states and IMU messages are built from the core batch pipeline (the messages the
turntable and IMU nodes publish), fed to the node over DDS, and its /nav/odometry compared
with the batch solution at the same samples.
"""

from collections.abc import Callable
import dataclasses
import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState, NavSatFix, NavSatStatus

from rins_bringup.run_config import RunOptions, build_run_config
from rins_core.batch import BatchRun, OutputChunk, RunConfig
from rins_core.config import NAV_PARAMS, calibration_from_params
from rins_core.params import ParamError, validate_params
from rins_core.rep103 import C_b_n_from_ros_orientation, odometry_arrays
from rins_core.rotation import rotvec_from_dcm
from rins_core.units import ARCSEC
from rins_nav.nav_node import NavNode
from rins_ros.ros_conversions import (
    imu_message,
    joint_state_message,
    navsatfix_message,
    ns_from_time,
    odometry_message,
)
from rins_ros.topics import LOSSLESS

PERIOD_NS = 10_000_000
SECONDS = 20.0
OUTPUT_RATE_HZ = 10.0
GYRO_BIAS_KNOWN_DEG_PER_H = [0.004, -0.002, 0.003]
NODE_PARAMETERS = [
    Parameter('mount', value='body_diagonal'),
    Parameter('output_rate_hz', value=OUTPUT_RATE_HZ),
    Parameter('calibrated_gyro_bias_deg_per_h', value=GYRO_BIAS_KNOWN_DEG_PER_H),
    Parameter('use_truth', value=True),
]


@pytest.fixture(scope='module')
def batch() -> tuple[RunConfig, list[OutputChunk]]:
    """20 s of zha16, body-diagonal, every IMU error on, a known gyro bias removed."""
    config = build_run_config(None, RunOptions(mount='body_diagonal', hours=SECONDS / 3600.0,
                                               output_rate_hz=OUTPUT_RATE_HZ))
    known = validate_params(NAV_PARAMS, {
        'calibrated_gyro_bias_deg_per_h': GYRO_BIAS_KNOWN_DEG_PER_H})
    config = dataclasses.replace(config, calibration=calibration_from_params(known))
    run = BatchRun(config, keep_imu=True)
    return config, list(run.chunks(700))


def input_messages(config: RunConfig, chunks: list[OutputChunk]
                   ) -> list[tuple[int, JointState | None, Imu | None]]:
    """Per sample k: its joint state and IMU message, as the live nodes publish them."""
    rate = config.rate_hz
    zeros = [0.0, 0.0, 0.0]
    messages: dict[int, list[JointState | Imu | None]] = {}
    for out in chunks:
        assert out.joint_sample is not None and out.imu_sample is not None
        assert out.imu_dtheta_m is not None and out.imu_dv_m is not None
        for j, k in enumerate(out.joint_sample.tolist()):
            messages.setdefault(k, [None, None])[0] = joint_state_message(
                k * PERIOD_NS, out.joint_alpha[j], out.joint_beta[j],  # type: ignore[index]
                out.joint_alpha_rate[j], out.joint_beta_rate[j])  # type: ignore[index]
        for j, k in enumerate(out.imu_sample.tolist()):
            messages.setdefault(k, [None, None])[1] = imu_message(
                k * PERIOD_NS, out.imu_dtheta_m[j] * rate, out.imu_dv_m[j] * rate, zeros, zeros)
    return [(k, m[0], m[1]) for k, m in sorted(messages.items())]  # type: ignore[misc]


def publish_truth(harness: 'Harness', config: RunConfig, chunks: list[OutputChunk]) -> None:
    """/truth/odometry and /truth/fix at the output samples, as the IMU node publishes them."""
    origin = tuple(float(x) for x in config.scenario.position(0.0))
    for out in chunks:
        p, q, v, w = odometry_arrays(out.true_latitude, out.true_longitude, out.true_height,
                                     out.true_C_b_n, out.true_v_n, out.true_w_nb_b,
                                     origin=origin)  # type: ignore[arg-type]
        for i, k in enumerate(out.sample.tolist()):
            harness.truth_odometry_pub.publish(odometry_message(k * PERIOD_NS, p[i], q[i],
                                                                v[i], w[i]))
            harness.truth_fix_pub.publish(navsatfix_message(
                k * PERIOD_NS, float(np.degrees(out.true_latitude[i])),
                float(np.degrees(out.true_longitude[i])), float(out.true_height[i])))


def spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool],
               timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    assert done(), f'condition not met within {timeout_s} s'


class Harness:
    """The nav node, a feeder publishing the inputs and a listener of its outputs."""

    def __init__(self, context: Context, parameters: list[Parameter] | None = None) -> None:
        self.node = NavNode(context=context, parameter_overrides=parameters or NODE_PARAMETERS)
        self.feeder = Node('feeder', context=context)
        self.joint_pub = self.feeder.create_publisher(JointState, '/turntable/joint_states',
                                                      LOSSLESS)
        self.imu_pub = self.feeder.create_publisher(Imu, '/imu/data_raw', LOSSLESS)
        self.truth_odometry_pub = self.feeder.create_publisher(Odometry, '/truth/odometry',
                                                               LOSSLESS)
        self.truth_fix_pub = self.feeder.create_publisher(NavSatFix, '/truth/fix', LOSSLESS)
        self.odometry: list[Odometry] = []
        self.fixes: list[NavSatFix] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.feeder.create_subscription(Odometry, '/nav/odometry', self.odometry.append,
                                        LOSSLESS)
        self.feeder.create_subscription(NavSatFix, '/nav/fix', self.fixes.append, LOSSLESS)
        self.feeder.create_subscription(DiagnosticArray, '/diagnostics',
                                        self.diagnostics.append, LOSSLESS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.executor.add_node(self.feeder)
        spin_until(self.executor, lambda: self.joint_pub.get_subscription_count() >= 1
                   and self.imu_pub.get_subscription_count() >= 1
                   and self.node.count_publishers('/nav/odometry') >= 1
                   and self.feeder.count_subscribers('/nav/odometry') >= 1, 10.0)

    def feed(self, samples: list[tuple[int, JointState | None, Imu | None]],
             *, batch: int = 50) -> None:
        """Publish in batches, letting the node catch up after each (no back-pressure)."""
        for start in range(0, len(samples), batch):
            sent = 0
            for _, joint, imu in samples[start:start + batch]:
                for pub, msg in ((self.imu_pub, imu), (self.joint_pub, joint)):
                    if msg is not None:
                        pub.publish(msg)  # type: ignore[attr-defined]
                        sent += 1
            wanted = self.received + sent
            spin_until(self.executor, lambda n=wanted: self.received >= n, 20.0)

    @property
    def received(self) -> int:
        """Messages the node has taken in."""
        return self.node.navigator.messages

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.feeder.destroy_node()


def test_solution_equals_the_batch_runs(
    context: Context, batch: tuple[RunConfig, list[OutputChunk]]
) -> None:
    config, chunks = batch
    harness = Harness(context)
    harness.feed(input_messages(config, chunks))
    publish_truth(harness, config, chunks)
    n_out = int(SECONDS * OUTPUT_RATE_HZ)
    final = str(config.n_samples)

    def errors() -> list[dict[str, str]]:
        return [{kv.key: kv.value for kv in d.status[0].values} for d in harness.diagnostics
                if d.status[0].name == 'nav/errors']

    def all_out() -> bool:
        return len(harness.odometry) >= n_out and len(harness.fixes) >= n_out and any(
            kv.key == 'samples' and kv.value == final
            for d in harness.diagnostics for kv in d.status[0].values) \
            and len(errors()) >= n_out

    spin_until(harness.executor, all_out, 10.0)
    harness.close()
    assert harness.node.navigator.samples == config.n_samples
    odometry = harness.odometry
    assert len(odometry) == n_out and len(harness.fixes) == n_out  # decimated 100 Hz -> 10 Hz
    stamps = np.array([ns_from_time(m.header.stamp) for m in odometry])
    np.testing.assert_array_equal(stamps, np.arange(1, n_out + 1) * 10 * PERIOD_NS)
    assert {(m.header.frame_id, m.child_frame_id) for m in odometry} == {('odom', 'base_link')}

    sample = np.concatenate([c.sample for c in chunks])
    np.testing.assert_array_equal(sample * PERIOD_NS, stamps)
    cat = {name: np.concatenate([getattr(c, name) for c in chunks]) for name in (
        'nav_latitude', 'nav_longitude', 'nav_height', 'nav_C_b_n', 'nav_v_n', 'nav_w_nb_b')}
    origin = tuple(float(x) for x in config.scenario.position(0.0))
    position, _, linear, angular = odometry_arrays(
        cat['nav_latitude'], cat['nav_longitude'], cat['nav_height'], cat['nav_C_b_n'],
        cat['nav_v_n'], cat['nav_w_nb_b'], origin=origin)  # type: ignore[arg-type]
    p = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                  for m in odometry])
    q = np.array([[m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                   m.pose.pose.orientation.z, m.pose.pose.orientation.w] for m in odometry])
    v = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z]
                  for m in odometry])
    w = np.array([[m.twist.twist.angular.x, m.twist.twist.angular.y, m.twist.twist.angular.z]
                  for m in odometry])
    # The node recovers the increments as rate * dt from the messages' rates (dtheta / dt
    # of the batch): ~1 ulp per increment, so the solutions agree to round-off, far below
    # the physical resolution (1e-9 of ~100 m is 0.1 um; 1e-12 rad is 2e-7 arcsec).
    scale = np.max(np.abs(position))
    np.testing.assert_allclose(p, position, rtol=0.0, atol=1e-9 * scale)
    attitude = rotvec_from_dcm(C_b_n_from_ros_orientation(q) @ np.swapaxes(
        cat['nav_C_b_n'], -1, -2))
    assert np.max(np.linalg.norm(attitude, axis=-1)) < 1e-12
    np.testing.assert_allclose(v, linear, rtol=0.0, atol=1e-9 * np.max(np.abs(linear)))
    np.testing.assert_allclose(w, angular, rtol=0.0, atol=1e-12)
    latitude = np.array([f.latitude for f in harness.fixes])
    np.testing.assert_allclose(np.radians(latitude), cat['nav_latitude'], rtol=0.0, atol=1e-15)
    # Error figures against the truth topics: the batch's figures (the truth goes through
    # degrees and a quaternion on the wire: ~1e-16 relative, 1e-9 nmi is 2 um).
    figures = errors()
    lat_nmi = np.concatenate([c.errors.lat_nmi for c in chunks])
    np.testing.assert_allclose([float(f['lat_error_nmi']) for f in figures], lat_nmi,
                               rtol=0.0, atol=1e-9)
    attitude = np.concatenate([np.linalg.norm(c.errors.attitude, axis=-1) for c in chunks])
    np.testing.assert_allclose([float(f['attitude_error_arcsec']) for f in figures],
                               attitude / ARCSEC, rtol=0.0, atol=1e-6)
    status = [d.status[0] for d in harness.diagnostics if d.status[0].name == 'nav']
    assert status and all(s.level == b'\x00' for s in status)
    assert {kv.key: kv.value for kv in status[-1].values}['samples'] == final


def test_gap_in_the_imu_stream_is_reported(
    context: Context, batch: tuple[RunConfig, list[OutputChunk]]
) -> None:
    config, chunks = batch
    samples = input_messages(config, chunks)[:40]
    k_lost = 25
    k, joint, _ = samples[k_lost]
    samples[k_lost] = (k, joint, None)  # IMU sample 25 lost, its joint state delivered
    harness = Harness(context)
    harness.feed(samples, batch=10)
    stamp = k_lost * PERIOD_NS

    def reported() -> bool:
        return any(s.level == b'\x02' and str(stamp) in s.message and 'gap' in s.message
                   for d in harness.diagnostics for s in d.status)

    spin_until(harness.executor, reported, 10.0)
    harness.close()
    # Navigated up to the sample before the gap, then halted: nothing is made up.
    assert harness.node.navigator.samples == k_lost - 1
    assert harness.node.navigator.halted
    gap = next(s for d in harness.diagnostics for s in d.status if 'gap' in s.message)
    values = {kv.key: kv.value for kv in gap.values}
    assert values['topic'] == '/imu/data_raw' and values['issue'] == 'gap'
    assert str(stamp) in values['stamps_ns'] and str(stamp + PERIOD_NS) in values['stamps_ns']


def test_bad_parameter_is_rejected_naming_it(context: Context) -> None:
    with pytest.raises(ParamError, match=r'nav_node\.output_rate_hz = 0\.0'):
        NavNode(context=context, parameter_overrides=[Parameter('output_rate_hz', value=0.0)])
    with pytest.raises(ParamError, match=r'nav_node\.mount = .sideways'):
        NavNode(context=context, parameter_overrides=[Parameter('mount', value='sideways')])


ALIGN_PARAMETERS = [
    Parameter('mount', value='body_diagonal'),
    Parameter('output_rate_hz', value=OUTPUT_RATE_HZ),
    Parameter('start', value='align'),
    Parameter('coarse_align_duration_s', value=8.0),
    Parameter('align_duration_s', value=12.0),
]
"""A short alignment (8 s coarse, 4 s fine), then 8 s of navigation: every phase over DDS."""


def test_solution_with_alignment_equals_the_batch_runs(context: Context) -> None:
    config = build_run_config(None, RunOptions(mount='body_diagonal', hours=8.0 / 3600.0,
                                               output_rate_hz=OUTPUT_RATE_HZ, start='align'))
    assert config.nav_filter is not None
    config = dataclasses.replace(config, nav_filter=dataclasses.replace(
        config.nav_filter, coarse_align_duration_s=8.0, align_duration_s=12.0))
    chunks = list(BatchRun(config, keep_imu=True).chunks(700))
    harness = Harness(context, ALIGN_PARAMETERS)
    harness.feed(input_messages(config, chunks))
    n_out = int(8.0 * OUTPUT_RATE_HZ) + 1  # the alignment's end included
    n_waiting = int(12.0 * OUTPUT_RATE_HZ) - 1

    def all_out() -> bool:
        return len(harness.odometry) >= n_out and len(harness.fixes) >= n_out + n_waiting

    spin_until(harness.executor, all_out, 10.0)
    harness.close()
    assert harness.node.navigator.samples == config.n_samples
    odometry = harness.odometry
    assert len(odometry) == n_out
    sample = np.concatenate([c.sample for c in chunks])
    stamps = np.array([ns_from_time(m.header.stamp) for m in odometry])
    np.testing.assert_array_equal(stamps, sample * PERIOD_NS)
    C = np.concatenate([c.nav_C_b_n for c in chunks])
    q = np.array([[m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                   m.pose.pose.orientation.z, m.pose.pose.orientation.w] for m in odometry])
    # Round-off only (the increments are rate * dt): the alignment's heading is
    # ill-conditioned, a 1-ulp change of the increments moves it by ~1e-10 rad
    # (tests/nav/test_navigator_filter.py), hence 1e-9 rad.
    difference = rotvec_from_dcm(C_b_n_from_ros_orientation(q) @ np.swapaxes(C, -1, -2))
    assert np.max(np.linalg.norm(difference, axis=-1)) < 1e-9
    latitude = np.concatenate([c.nav_latitude for c in chunks])
    fixes = harness.fixes
    waiting = fixes[:n_waiting]
    assert {f.status.status for f in waiting} == {NavSatStatus.STATUS_NO_FIX}
    assert {f.position_covariance_type for f in waiting} == {NavSatFix.COVARIANCE_TYPE_UNKNOWN}
    aligned = fixes[n_waiting:]
    assert {f.status.status for f in aligned} == {NavSatStatus.STATUS_FIX}
    assert {f.position_covariance_type for f in aligned} == {NavSatFix.COVARIANCE_TYPE_KNOWN}
    # 1e-15 rad: a few ulp of the latitude, the heading's round-off does not reach it.
    np.testing.assert_allclose(np.radians([f.latitude for f in aligned]), latitude, rtol=0.0,
                               atol=1e-15)
    for m in odometry:
        assert min(m.pose.covariance[i * 7] for i in range(6)) > 0.0
        assert min(m.twist.covariance[i * 7] for i in range(6)) > 0.0
    status = [{kv.key: kv.value for kv in d.status[0].values} for d in harness.diagnostics
              if d.status[0].name == 'nav']
    phases = [s['phase'] for s in status]
    assert phases[0] == 'coarse' and 'fine' in phases and phases[-1] == 'navigation'
    assert 'gyro_bias_sigma_deg_per_h' in status[-1] and 'accel_bias_ug' in status[-1]
    messages = [d.status[0].message for d in harness.diagnostics if d.status[0].name == 'nav']
    assert messages[0] == 'aligning (coarse)' and messages[-1] == 'ok'
