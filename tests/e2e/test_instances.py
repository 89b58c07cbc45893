"""
Two IMUs on one turntable in one graph (``rins launch --instances``), as a ROS navigation
stack sees them: per-namespace topics, each complete in one bag; a TF tree per instance
that composes to the core's IMU attitude; outputs a best-effort (SensorDataQoS) subscriber
receives too.
"""

import os
from pathlib import Path
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Imu, NavSatFix

from rins_bringup.bag import bag_topics, read_bag
from rins_core.rep103 import C_BASELINK_B
from rins_core.rotation import dcm_from_quat
from rins_core.schedule import builtin_scheme
from rins_core.turntable import C_p_b, Turntable, mounting_matrix

RINS = [sys.executable, '-m', 'rins_bringup.cli']
DURATION_S = 30.0
RATE_HZ = 100.0
INSTANCES = ('traditional', 'body_diagonal')


class BestEffortListener:
    """Counts /<instance>/imu/data_raw and /<instance>/nav/fix with SensorDataQoS."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node('best_effort_listener', context=self.context)
        self.counts = {f'/{i}/{t}': 0 for i in INSTANCES for t in ('imu/data_raw', 'nav/fix')}
        for topic in self.counts:
            kind = Imu if topic.endswith('imu/data_raw') else NavSatFix
            self.node.create_subscription(kind, topic, self._counter(topic),
                                          qos_profile_sensor_data)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _counter(self, topic: str):  # type: ignore[no-untyped-def]
        def count(_msg: object) -> None:
            self.counts[topic] += 1
        return count

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> dict[str, int]:
        self._stop.set()
        self._thread.join(timeout=10)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        return self.counts


@pytest.fixture(scope='module')
def instances_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, int]]:
    bag = tmp_path_factory.mktemp('instances') / 'bag'
    listener = BestEffortListener()
    try:
        # Wall-paced at 5x: a best-effort subscriber only keeps up with what it can take.
        result = subprocess.run(
            RINS + ['launch', '--instances', ','.join(INSTANCES), '--rate', '5',
                    '--duration', str(DURATION_S), '--bag', str(bag)],
            capture_output=True, text=True, timeout=600, env={**os.environ})
        time.sleep(0.5)  # the last best-effort samples in flight (counts are only shown)
    finally:
        counts = listener.close()
    assert result.returncode == 0, result.stderr[-4000:]
    return bag, counts


def test_each_instance_is_complete_in_the_one_bag(instances_run: tuple[Path, dict]) -> None:
    bag, _ = instances_run
    topics = bag_topics(bag)
    n = int(DURATION_S * RATE_HZ)
    assert topics['/turntable/joint_states'][1] == n + 1
    for instance in INSTANCES:
        assert topics[f'/{instance}/imu/data_raw'][1] == n
        assert topics[f'/{instance}/imu/data'][1] == n
        assert topics[f'/{instance}/nav/fix'][1] == n // 100
        assert topics[f'/{instance}/robot_description'][1] == 1
        frames = {msg.header.frame_id for _, _, _, msg in
                  read_bag(bag, [f'/{instance}/imu/data_raw', f'/{instance}/imu/data'])}
        assert frames == {f'{instance}/imu_link', f'{instance}/base_link'}
    assert topics['/tf_static'][1] == 1
    # The gimbal transforms of every joint state, and each navigator's odom -> base_link.
    assert topics['/tf'][1] == (n + 1) + len(INSTANCES) * (n // 100)


def test_tf_tree_of_each_instance_is_the_cores_imu_attitude(
        instances_run: tuple[Path, dict]) -> None:
    bag, _ = instances_run
    edges: dict[str, tuple[str, np.ndarray]] = {}
    for _, _, _, msg in read_bag(bag, ['/tf_static']):
        for t in msg.transforms:
            r = t.transform.rotation
            edges[t.child_frame_id] = (t.header.frame_id, dcm_from_quat([r.x, r.y, r.z, r.w]))
    turntable = Turntable(builtin_scheme('zha16'))
    worst = {i: 0.0 for i in INSTANCES}
    checked = 0
    for _, _, stamp, msg in read_bag(bag, ['/tf']):
        moving = dict(edges)
        for t in msg.transforms:
            r = t.transform.rotation
            moving[t.child_frame_id] = (t.header.frame_id, dcm_from_quat([r.x, r.y, r.z, r.w]))
        if not any(t.child_frame_id.endswith('/outer_gimbal') for t in msg.transforms):
            continue  # a navigator's odom -> base_link
        state = turntable.state(stamp / 1e9)
        for instance in INSTANCES:
            R, link = np.eye(3), f'{instance}/imu_link'
            while link in moving:  # composed as tf2 does, up to the root
                parent, step = moving[link]
                R = step @ R
                link = parent
            assert link == f'{instance}/base_link'
            expected = C_BASELINK_B.T @ C_p_b(float(state.alpha), float(state.beta)) @ \
                mounting_matrix(instance)
            worst[instance] = max(worst[instance], float(np.max(np.abs(R - expected))))
        checked += 1
    assert checked == int(DURATION_S * RATE_HZ) + 1
    # Quaternions through CDR and back to matrices: a few ulp per factor.
    assert max(worst.values()) < 1e-12, worst


def test_a_best_effort_subscriber_receives_the_outputs(instances_run: tuple[Path, dict]
                                                       ) -> None:
    _, counts = instances_run
    n = int(DURATION_S * RATE_HZ)
    print('best-effort counts of', n, 'IMU samples and', n // 100, 'fixes:', counts)
    for instance in INSTANCES:
        # What is under test is that the QoS match (a reliable writer and a best-effort
        # reader): an incompatible pair delivers nothing at all. How many arrive depends on
        # the load (best effort drops what the reader does not take in time).
        assert counts[f'/{instance}/imu/data_raw'] > 0, counts
        assert counts[f'/{instance}/nav/fix'] > 0, counts
