"""The IMU simulator at 1 kHz: every IMU sample, the truth topics on their 100 Hz grid."""

from rclpy.context import Context
from rclpy.parameter import Parameter
from test_imu_sim_node import Harness, isolated_topics

from rins_core.config import seconds_from_ns
from rins_core.schedule import builtin_scheme
from rins_core.turntable import Turntable
from rins_imu_sim.imu_sim_node import ImuSimNode
from rins_ros.ros_conversions import joint_state_message, ns_from_time

PERIOD_NS = 1_000_000  # 1 kHz


def _run(ctx: Context, n: int, truth_rate_hz: float) -> Harness:
    import numpy as np

    state = Turntable(builtin_scheme('zha16')).state(
        seconds_from_ns(np.arange(n + 1) * PERIOD_NS))
    joints = [joint_state_message(k * PERIOD_NS, state.alpha[k], state.beta[k],
                                  state.alpha_rate[k], state.beta_rate[k])
              for k in range(n + 1)]
    names, remap = isolated_topics()
    node = ImuSimNode(context=ctx, cli_args=remap, parameter_overrides=[
        Parameter('truth_rate_hz', value=truth_rate_hz)])
    harness = Harness(ctx, node, joints, names)
    harness.run(n)
    harness.close()
    return harness


def test_truth_topics_follow_truth_rate_hz(context: Context) -> None:  # noqa: F811 - fixture
    n = 200
    decimated = _run(context, n, 100.0)
    every = _run(context, n, 0.0)
    assert len(decimated.imu) == len(every.imu) == n
    grid = list(range(10 * PERIOD_NS, n * PERIOD_NS + 1, 10 * PERIOD_NS))
    assert [ns_from_time(m.header.stamp) for m in decimated.odometry] == grid
    assert [ns_from_time(m.header.stamp) for m in decimated.fix] == grid
    assert len(every.odometry) == len(every.fix) == n
    # The same truth where both have one: the decimated topics are a subset, bit for bit.
    full = {ns_from_time(m.header.stamp): m for m in every.odometry}
    fixes = {ns_from_time(m.header.stamp): m for m in every.fix}
    for odometry, fix in zip(decimated.odometry, decimated.fix, strict=True):
        stamp = ns_from_time(odometry.header.stamp)
        assert odometry == full[stamp]
        assert fix == fixes[stamp]
    # And the IMU stream is the same whatever the truth rate.
    assert decimated.imu == every.imu
