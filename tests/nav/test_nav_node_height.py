"""
The nav node with the damped vertical channel over DDS: aiding/height references in, the
integrated height out on /nav/odometry and /nav/fix, equal to the batch run's.
"""

from collections.abc import Callable
import dataclasses
import time

from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState, NavSatFix

from rins_bringup.run_config import RunOptions, build_run_config
from rins_core.aiding import SimulatedHeightReference
from rins_core.batch import BatchRun
from rins_nav.nav_node import NavNode
from rins_ros.ros_conversions import imu_message, joint_state_message, ns_from_time, time_from_ns
from rins_ros.topics import LOSSLESS

PERIOD_NS = 10_000_000
SECONDS = 20.0
TAU_S = 5.0


def spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool],
               timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
    assert done(), f'condition not met within {timeout_s} s'


def test_height_references_over_dds_give_the_batch_height(context: Context) -> None:
    config = build_run_config(None, RunOptions(hours=SECONDS / 3600.0, output_rate_hz=10.0,
                                               vertical_channel='free'))
    # The batch's damped run with the references every second that the topic will carry.
    config = dataclasses.replace(config, vertical_channel='damped',
                                 vertical_time_constant_s=TAU_S, height_reference_every=100)
    chunks = list(BatchRun(config, keep_imu=True).chunks(700))
    source = SimulatedHeightReference(config.scenario, config.rate_hz, config.seed,
                                      period=100, sigma=1.0)
    node = NavNode(context=context, parameter_overrides=[
        Parameter('output_rate_hz', value=10.0), Parameter('vertical_channel', value='damped'),
        Parameter('vertical_time_constant_s', value=TAU_S)])
    feeder = Node('feeder', context=context)
    joint_pub = feeder.create_publisher(JointState, '/turntable/joint_states', LOSSLESS)
    imu_pub = feeder.create_publisher(Imu, '/imu/data_raw', LOSSLESS)
    height_pub = feeder.create_publisher(PoseWithCovarianceStamped, 'aiding/height', LOSSLESS)
    odometry: list[Odometry] = []
    fixes: list[NavSatFix] = []
    feeder.create_subscription(Odometry, '/nav/odometry', odometry.append, LOSSLESS)
    feeder.create_subscription(NavSatFix, '/nav/fix', fixes.append, LOSSLESS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(feeder)
    try:
        spin_until(executor, lambda: height_pub.get_subscription_count() >= 1
                   and imu_pub.get_subscription_count() >= 1
                   and feeder.count_subscribers('/nav/odometry') >= 1, 10.0)
        navigator = node.navigator
        origin_h = float(config.scenario.position(0.0)[2])
        for out in chunks:
            assert out.joint_sample is not None and out.imu_sample is not None
            assert out.imu_dtheta_m is not None and out.imu_dv_m is not None
            samples = out.joint_sample.tolist()
            for start in range(0, len(samples), 100):
                block = samples[start:start + 100]
                # Each block's references first, all taken in, then its samples: every
                # reference reaches the navigator before the sample it goes with.
                refs = [k for k in block if k > 0 and k % 100 == 0]
                for k in refs:
                    msg = PoseWithCovarianceStamped()
                    msg.header.stamp = time_from_ns(k * PERIOD_NS)
                    msg.header.frame_id = 'odom'
                    msg.pose.pose.position.z = float(source.references(k - 1, k)[0]) - origin_h
                    cov = [0.0] * 36
                    cov[14] = 1.0
                    msg.pose.covariance = cov
                    height_pub.publish(msg)
                wanted = navigator.height_references_received + len(refs)
                spin_until(executor, lambda n=wanted: navigator.height_references_received >= n,
                           20.0)
                sent = 0
                for k in block:
                    j = k - int(out.joint_sample[0])
                    if k in out.imu_sample:
                        i = k - int(out.imu_sample[0])
                        imu_pub.publish(imu_message(k * PERIOD_NS,
                                                    out.imu_dtheta_m[i] * config.rate_hz,
                                                    out.imu_dv_m[i] * config.rate_hz,
                                                    [0.0] * 3, [0.0] * 3))
                        sent += 1
                    joint_pub.publish(joint_state_message(
                        k * PERIOD_NS, out.joint_alpha[j], out.joint_beta[j],  # type: ignore[index]
                        out.joint_alpha_rate[j], out.joint_beta_rate[j]))  # type: ignore[index]
                    sent += 1
                wanted = navigator.messages + sent
                spin_until(executor, lambda n=wanted: navigator.messages >= n, 20.0)
        expected = np.concatenate([c.nav_height for c in chunks])
        spin_until(executor, lambda: len(odometry) >= len(expected)
                   and len(fixes) >= len(expected), 20.0)
    finally:
        executor.shutdown()
        node.destroy_node()
        feeder.destroy_node()
    stamps = [ns_from_time(m.header.stamp) for m in odometry]
    np.testing.assert_array_equal(stamps, np.concatenate([c.sample for c in chunks]) * PERIOD_NS)
    # The node's increments are rate * dt of the batch's (1 ulp) and the topic's z goes
    # through a subtraction and addition of the origin height (0 here): round-off only.
    z = np.array([m.pose.pose.position.z for m in odometry])
    np.testing.assert_allclose(z + origin_h, expected, rtol=0.0, atol=1e-9)
    altitude = np.array([m.altitude for m in fixes])
    np.testing.assert_allclose(altitude, expected, rtol=0.0, atol=1e-9)
    assert navigator.height_references_received == 20
    assert np.std(expected) > 0.05  # the loop moved the height
