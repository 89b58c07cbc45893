"""
The recorder stops without losing what reached it: a real ``rins record`` process, a real
publisher in this process, this run's isolated domain (tests/conftest.py).
"""

from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.duration import Duration
from sensor_msgs.msg import Imu

from rins_bringup.bag import read_bag
from rins_ros.ros_conversions import time_from_ns
from rins_ros.topics import LOSSLESS

TOPIC = '/imu/data_raw'
COUNT = 20_000
DEADLINE_S = 60.0


@pytest.fixture()
def ros_context():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


def test_sigint_right_after_delivery_keeps_every_acknowledged_message(
        tmp_path: Path, ros_context: rclpy.Context) -> None:
    bag = tmp_path / 'bag'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'rins_bringup.cli', 'record', '--topics', TOPIC,
         '--out', str(bag), '--progress-topic', ''],
        stderr=subprocess.PIPE, text=True)
    node = rclpy.create_node('recorder_test_publisher', context=ros_context)
    try:
        publisher = node.create_publisher(Imu, TOPIC, LOSSLESS)
        deadline = time.monotonic() + DEADLINE_S
        while publisher.get_subscription_count() == 0:
            assert time.monotonic() < deadline, 'the recorder did not subscribe'
            assert recorder.poll() is None, recorder.communicate()[1]
            time.sleep(0.05)
        for k in range(1, COUNT + 1):
            msg = Imu()
            msg.header.stamp = time_from_ns(k * 10_000_000)
            msg.header.frame_id = 'imu_link'
            while True:  # a keep-all reader that lags pushes back: retry, as replay does
                try:
                    publisher.publish(msg)
                    break
                except RCLError:
                    time.sleep(0.001)
        # Every message is now in the recorder's reader queue; much of it is not yet
        # written (it writes far slower than this loop publishes). As `rins launch` does,
        # the publisher goes first, then the recorder is stopped at once.
        assert publisher.wait_for_all_acked(Duration(seconds=DEADLINE_S))
        node.destroy_node()
        node = None
        recorder.send_signal(signal.SIGINT)
        _, stderr = recorder.communicate(timeout=DEADLINE_S)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        if node is not None:
            node.destroy_node()
    assert recorder.returncode == 0, stderr[-3000:]
    stamps = [stamp for _, _, stamp, _ in read_bag(bag, [TOPIC])]
    assert stamps == [k * 10_000_000 for k in range(1, COUNT + 1)]
