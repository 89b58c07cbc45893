"""
The stall watchdog's start-up grace (rins_ros.progress.ProgressMonitor), without processes.

A live run on a loaded machine showed the false alarm this guards against: the IMU
simulator reports joint state 0 done at once, then loads or compiles its kernels for the
first sample; the watchdog named it after ``stall_timeout_s`` ("no progress ... at stamp
0 ns"), and with a short ``stall_abort_s`` it would have stopped a healthy run.
"""

import pytest
from std_msgs.msg import Header

from rins_ros import progress
from rins_ros.progress import FIRST_SAMPLE_NS, READY_NS, STARTUP_GRACE_S, ProgressMonitor
from rins_ros.ros_conversions import time_from_ns

PERIOD_NS = 10_000_000
TIMEOUT_S = 3.0


class _Node:
    """Just what ProgressMonitor asks of a node."""

    def create_subscription(self, *_: object, **__: object) -> None:
        return None


def test_a_consumer_busy_with_its_first_sample_gets_the_grace_one_that_worked_does_not(
        monkeypatch: pytest.MonkeyPatch) -> None:
    now = [1000.0]
    monkeypatch.setattr(progress.time, 'monotonic', lambda: now[0])
    monitor = ProgressMonitor(_Node(), ['imu_sim_node', 'nav_node', 'recorder'])  # type: ignore[arg-type]

    def report(name: str, stamp_ns: int) -> None:
        monitor._on_report(Header(stamp=time_from_ns(stamp_ns), frame_id=name))

    for name in monitor.consumers:
        report(name, READY_NS)
    report('imu_sim_node', FIRST_SAMPLE_NS)  # took joint state 0; compiling for sample 1
    report('nav_node', 3 * PERIOD_NS)  # integrated three samples, then went quiet
    # recorder: announced, nothing recorded yet
    published_ns = 200 * PERIOD_NS
    now[0] += TIMEOUT_S + 1.0
    assert monitor.stalled(published_ns, TIMEOUT_S) == {'nav_node': TIMEOUT_S + 1.0}
    now[0] += STARTUP_GRACE_S
    quiet = TIMEOUT_S + 1.0 + STARTUP_GRACE_S
    assert monitor.stalled(published_ns, TIMEOUT_S) == {
        'imu_sim_node': quiet, 'nav_node': quiet, 'recorder': quiet}
