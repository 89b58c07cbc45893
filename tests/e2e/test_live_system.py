"""
The live system end to end: real processes talking DDS in this run's isolated domain
(tests/conftest.py), recorded with the real recorder, read back with rosbags.

Every wait is on a condition with a deadline; nothing sleeps for a fixed time.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from rins_bringup.bag import bag_topics, read_bag
from rins_bringup.run_config import RunOptions, build_run_config
from rins_core.batch import OutputChunk, run_batch
from rins_core.units import DEG

RINS = [sys.executable, '-m', 'rins_bringup.cli']
DURATION_S = 120.0
RATE_HZ = 100.0
OUTPUT_EVERY = 100  # nav_node.output_rate_hz = 1 Hz


def run(argv: list[str], *, timeout: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ})


@pytest.fixture(scope='module')
def live_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """120 s simulated at max rate, recorded: the run every test here looks at."""
    bag = tmp_path_factory.mktemp('live') / 'bag'
    result = run(RINS + ['launch', '--rate', 'max', '--duration', str(DURATION_S),
                         '--bag', str(bag)], timeout=600)
    assert result.returncode == 0, result.stderr[-4000:]
    # The launcher's Fast DDS profile (data/fastdds_profile.xml) parsed: Fast DDS reports a
    # bad profile on stderr and carries on with its defaults.
    assert 'XMLPARSER' not in result.stderr, result.stderr[-4000:]
    return bag


def test_every_sample_reaches_the_bag_with_the_right_types(live_bag: Path) -> None:
    topics = bag_topics(live_bag)
    n = int(DURATION_S * RATE_HZ)
    assert topics['/turntable/joint_states'] == ('sensor_msgs/msg/JointState', n + 1)
    assert topics['/imu/data_raw'] == ('sensor_msgs/msg/Imu', n)
    assert topics['/truth/odometry'][0] == 'nav_msgs/msg/Odometry'
    assert topics['/nav/odometry'] == ('nav_msgs/msg/Odometry', n // OUTPUT_EVERY)
    assert topics['/nav/fix'] == ('sensor_msgs/msg/NavSatFix', n // OUTPUT_EVERY)
    assert topics['/clock'][0] == 'rosgraph_msgs/msg/Clock'
    stamps = [stamp for _, _, stamp, _ in read_bag(live_bag, ['/imu/data_raw'])]
    # Exact stamps, each once, in order: sample k at k * 10 ms.
    assert stamps == [k * 10_000_000 for k in range(1, n + 1)]


def _batch_nav_outputs() -> dict[int, OutputChunk]:
    config = build_run_config(None, RunOptions(hours=DURATION_S / 3600.0))
    chunks: list[OutputChunk] = []
    run_batch(config, on_chunk=chunks.append)
    return {int(k): (c, i) for c in chunks for i, k in enumerate(c.sample)}  # type: ignore[misc]


def test_live_solution_equals_the_batch_run(live_bag: Path) -> None:
    batch = _batch_nav_outputs()
    fixes = list(read_bag(live_bag, ['/nav/fix']))
    assert len(fixes) == int(DURATION_S * RATE_HZ) // OUTPUT_EVERY
    worst = 0.0
    for _, _, stamp, msg in fixes:
        chunk, i = batch[stamp // 10_000_000]  # type: ignore[misc]
        lat = chunk.nav_latitude[i] / DEG
        lon = chunk.nav_longitude[i] / DEG
        worst = max(worst, abs(msg.latitude - lat) / abs(lat), abs(msg.longitude - lon) / abs(lon))
    # The live IMU message carries dtheta/dt and the navigator multiplies by dt again:
    # one rounding each per sample, ~1e-16 relative, far below 1e-9 after 12000 samples.
    assert worst < 1e-9


class Listener:
    """Collects messages of one topic in an rclpy context of its own (the test's process)."""

    def __init__(self, topic: str, msg_type: type) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from rins_ros.topics import LOSSLESS

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node('e2e_listener', context=self.context)
        self.messages: list[object] = []
        self.subscription = self.node.create_subscription(msg_type, topic,
                                                          self.messages.append, LOSSLESS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, done: object, *, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not done() and time.monotonic() < deadline:  # type: ignore[operator]
            self.executor.spin_once(timeout_sec=0.05)
        assert done(), f'{what}: not within {timeout_s} s ({len(self.messages)} messages)'  # type: ignore[operator]

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def test_replaying_the_bag_into_a_nav_node_reproduces_its_nav_topics(live_bag: Path) -> None:
    from sensor_msgs.msg import NavSatFix

    from rins_ros.ros_conversions import ns_from_time

    expected = [(stamp, msg.latitude, msg.longitude)
                for _, _, stamp, msg in read_bag(live_bag, ['/nav/fix'])]
    listener = Listener('/nav/fix', NavSatFix)
    nav = subprocess.Popen([str(Path(sys.prefix) / 'lib/rins_nav/nav_node'), '--ros-args',
                            '-p', 'use_sim_time:=true'], env={**os.environ})
    # /nav/fix is volatile: the listener must be matched with the nav node before the first
    # fix, or it misses it (the replay starts once the nav node listens, not the listener).
    listener.spin_until(lambda: listener.subscription.get_publisher_count() > 0
                        or nav.poll() is not None, timeout_s=60, what='nav_node /nav/fix')
    replay = subprocess.Popen(RINS + ['replay', str(live_bag), '--rate', 'max', '--topics',
                                      '/turntable/joint_states', '/imu/data_raw',
                                      '--wait-for-subscribers', '1'], env={**os.environ})
    try:
        listener.spin_until(
            lambda: len(listener.messages) >= len(expected) or replay.poll() not in (None, 0),
            timeout_s=300, what='replayed /nav/fix')
        assert replay.wait(timeout=60) == 0
    finally:
        for process in (replay, nav):
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                process.wait(timeout=30)
        listener.close()
    got = [(ns_from_time(m.header.stamp), m.latitude, m.longitude)  # type: ignore[attr-defined]
           for m in listener.messages]
    # Same code, same serialised inputs: the replayed solution is the recorded one exactly.
    assert got == expected


def test_sigint_mid_run_leaves_a_readable_bag(tmp_path: Path) -> None:
    from sensor_msgs.msg import JointState

    from rins_ros.ros_conversions import ns_from_time

    bag = tmp_path / 'bag'
    listener = Listener('/turntable/joint_states', JointState)
    launcher = subprocess.Popen(RINS + ['launch', '--rate', '1', '--duration', '600', '--bag',
                                        str(bag)], env={**os.environ},
                                stderr=subprocess.PIPE, text=True)
    try:
        listener.spin_until(lambda: len(listener.messages) >= 300, timeout_s=120,
                            what='300 joint states of the running system')
        seen = [ns_from_time(m.header.stamp) for m in listener.messages]  # type: ignore[attr-defined]
    finally:
        listener.close()
        launcher.send_signal(signal.SIGINT)
        _, stderr = launcher.communicate(timeout=120)
    assert launcher.returncode == 128 + signal.SIGINT, stderr[-3000:]
    stamps = [s for _, _, s, _ in read_bag(bag, ['/turntable/joint_states'])]
    # Readable, complete from the start, no gaps, and holding what we saw before SIGINT.
    assert stamps == [k * 10_000_000 for k in range(len(stamps))]
    assert set(seen) <= set(stamps)


@pytest.mark.parametrize(('executable', 'param'), [
    ('rins_turntable/turntable_node', 'rate_hz:=-1.0'),
    ('rins_imu_sim/imu_sim_node', 'gyro_arw_deg_per_sqrt_h:=[-1.0]'),
    ('rins_nav/nav_node', "mount:='sideways'"),
])
def test_bad_parameter_exits_non_zero_naming_it(executable: str, param: str) -> None:
    result = run([str(Path(sys.prefix) / 'lib' / executable), '--ros-args', '-p', param],
                 timeout=60)
    assert result.returncode == 2
    name = executable.split('/')[1] + '.' + param.split(':=')[0]
    assert name in result.stderr


def test_launcher_rejects_a_bad_config_before_starting(tmp_path: Path) -> None:
    config = tmp_path / 'bad.yaml'
    config.write_text('imu_sim_node:\n  ros__parameters:\n    accel_bias_ug: fast\n')
    result = run(RINS + ['launch', '--config', str(config), '--duration', '5'], timeout=60)
    assert result.returncode == 2
    assert 'imu_sim_node.accel_bias_ug' in result.stderr
    assert 'starting' not in result.stderr

