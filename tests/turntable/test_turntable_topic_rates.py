"""
The turntable at 1 kHz: joint states at every sample, /clock and /tf on their 100 Hz grid.
"""

import time

import numpy as np
import pytest
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from rins_core.params import ParamError
from rins_ros.ros_conversions import ns_from_time
from rins_ros.topics import LOSSLESS
from rins_turntable.turntable_node import TurntableNode, decimation

PERIOD_NS = 1_000_000  # 1 kHz


def test_clock_and_tf_follow_their_rates_at_a_fast_imu(context: Context) -> None:
    node = TurntableNode(context=context, parameter_overrides=[
        Parameter('rate_hz', value=1000.0), Parameter('real_time_factor', value=1.0)])
    listener = Node('listener', context=context)
    joints: list[JointState] = []
    clocks: list[Clock] = []
    transforms: list[TFMessage] = []
    listener.create_subscription(JointState, '/turntable/joint_states', joints.append, LOSSLESS)
    listener.create_subscription(Clock, '/clock', clocks.append, LOSSLESS)
    listener.create_subscription(TFMessage, '/tf', transforms.append, LOSSLESS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(listener)
    executor.add_node(node)
    deadline = time.monotonic() + 60.0
    while len(joints) < 400 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    # The rest of what was published with them (same tick) arrives within a few spins.
    for _ in range(20):
        executor.spin_once(timeout_sec=0.01)
    executor.shutdown()
    assert len(joints) >= 400
    joint_ns = [ns_from_time(m.header.stamp) for m in joints]
    assert joint_ns == list(range(0, len(joints) * PERIOD_NS, PERIOD_NS))
    # Up to a stamp all three topics have passed (the node goes on publishing meanwhile).
    last = joint_ns[-1] - 50 * PERIOD_NS
    # /clock and /tf at 100 Hz (the defaults): the joint states on the 10 ms grid, each once.
    grid = list(range(0, last + 1, 10 * PERIOD_NS))
    assert [ns_from_time(c.clock) for c in clocks if ns_from_time(c.clock) <= last] == grid
    tf_ns = [[ns_from_time(t.header.stamp) for t in m.transforms] for m in transforms]
    assert [s for s in tf_ns if s[0] <= last] == [[s, s] for s in grid]
    # The transforms are the gimbal angles of the joint state with the same stamp.
    by_stamp = {ns_from_time(m.header.stamp): m for m in joints}
    for m in transforms:
        if ns_from_time(m.transforms[0].header.stamp) > last:
            continue
        joint = by_stamp[ns_from_time(m.transforms[0].header.stamp)]
        q = m.transforms[0].transform.rotation
        # Rz(alpha) as a quaternion: (0, 0, sin(alpha/2), cos(alpha/2)), to round-off.
        assert np.arctan2(q.z, q.w) * 2 == pytest.approx(joint.position[0], abs=1e-12)
    node.destroy_node()
    listener.destroy_node()


def test_topic_rates_must_divide_the_sample_rate(context: Context) -> None:
    assert decimation(1000.0, 100.0, name='x') == 10
    assert decimation(100.0, 100.0, name='x') == 1
    assert decimation(100.0, 0.0, name='x') == 1
    assert decimation(50.0, 100.0, name='x') == 1
    with pytest.raises(ParamError, match=r'turntable_node\.tf_rate_hz = 30'):
        TurntableNode(context=context, parameter_overrides=[
            Parameter('rate_hz', value=100.0), Parameter('tf_rate_hz', value=30.0)])
