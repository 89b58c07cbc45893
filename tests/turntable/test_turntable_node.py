"""
The turntable node, in an isolated rclpy context, publishes exactly the core's kinematics.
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

from rins_core.config import seconds_from_ns
from rins_core.schedule import builtin_scheme
from rins_core.turntable import Turntable
from rins_ros.topics import LOSSLESS
from rins_turntable.turntable_node import TurntableNode


def spin_until(executor: SingleThreadedExecutor, done: object, timeout_s: float,
               progress: object = None) -> None:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:  # type: ignore[operator]
        executor.spin_once(timeout_sec=0.05)
    got = f': {progress()}' if progress is not None else ''  # type: ignore[operator]
    assert done(), f'condition not met within {timeout_s} s{got}'  # type: ignore[operator]


def test_publishes_core_kinematics_at_its_stamps(context: Context) -> None:
    n_wanted = 7000  # 70 s at 100 Hz: step 1 (turn + rest) and into step 2
    node = TurntableNode(context=context, parameter_overrides=[
        # 10x real time: fast, and slow enough for a listener in the same executor.
        Parameter('real_time_factor', value=10.0),
        Parameter('scheme', value='zha16'),
    ])
    listener = Node('listener', context=context)
    joints: list[JointState] = []
    clocks: list[Clock] = []
    listener.create_subscription(JointState, '/turntable/joint_states', joints.append, LOSSLESS)
    listener.create_subscription(Clock, '/clock', clocks.append, LOSSLESS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(listener)
    executor.add_node(node)
    spin_until(executor, lambda: len(joints) >= n_wanted, timeout_s=120.0,
               progress=lambda: f'{len(joints)} joint states, {len(clocks)} clocks')
    executor.shutdown()

    stamps_ns = np.array([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in joints])
    # Reliable keep-all delivery in one process: every sample arrives, in order, from k = 0.
    np.testing.assert_array_equal(stamps_ns[:n_wanted], np.arange(n_wanted) * 10_000_000)
    assert all(list(m.name) == ['outer', 'inner'] for m in joints)
    position = np.array([m.position for m in joints])
    velocity = np.array([m.velocity for m in joints])
    truth = Turntable(builtin_scheme('zha16')).state(seconds_from_ns(stamps_ns))
    # Same function, same float inputs: the node adds nothing, so equality is exact.
    np.testing.assert_array_equal(position[:, 0], truth.alpha)
    np.testing.assert_array_equal(position[:, 1], truth.beta)
    np.testing.assert_array_equal(velocity[:, 0], truth.alpha_rate)
    np.testing.assert_array_equal(velocity[:, 1], truth.beta_rate)
    # And the physics: step 1 turns alpha to 180 deg in 30 s, step 2 starts turning beta.
    assert position[3000, 0] == pytest.approx(np.pi, abs=1e-12)
    assert velocity[6500, 1] == pytest.approx(np.radians(6.0), abs=1e-15)
    clock_ns = [c.clock.sec * 10**9 + c.clock.nanosec for c in clocks]
    assert clock_ns[:100] == list(range(0, 100 * 10_000_000, 10_000_000))
    node.destroy_node()
    listener.destroy_node()


def test_bad_parameter_is_rejected_naming_it(context: Context) -> None:
    from rins_core.params import ParamError

    with pytest.raises(ParamError, match=r'turntable_node\.rate_hz = 0\.5'):
        TurntableNode(context=context, parameter_overrides=[Parameter('rate_hz', value=0.5)])
    with pytest.raises(ValueError, match=r'turntable_node\.scheme = .no_such_scheme'):
        TurntableNode(context=context,
                      parameter_overrides=[Parameter('scheme', value='no_such_scheme')])
