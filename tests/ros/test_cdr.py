"""Templates of serialised messages: the bytes the nodes publish are the messages' own."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, JointState

from rins_bringup.bag import serialize
from rins_ros.cdr import (
    CLOCK_FIELDS,
    FIX_FIELDS,
    IMU_FIELDS,
    JOINT_FIELDS,
    ODOMETRY_FIELDS,
    CdrTemplate,
    serialize_wire,
    stamp_columns,
    tf_fields,
)
from rins_ros.ros_conversions import (
    TRUTH_COVARIANCE_36,
    clock_message,
    imu_message,
    joint_state_message,
    navsatfix_message,
    odometry_message,
    tf_message,
    transform_message,
)

ZEROS = (0.0, 0.0, 0.0)
RNG = np.random.default_rng(3)


def test_wire_bytes_are_rosbags_bytes_without_the_stray_tail() -> None:
    messages = [
        joint_state_message(123_456_789_012, 0.1, -0.2, 0.3, 0.0),
        imu_message(5, (1.0, 2.0, 3.0), (4.0, 5.0, 6.0), [1e-9] * 3, [2e-9] * 3,
                    frame_prefix='ins_a'),
        odometry_message(7, (1.0, 2.0, 3.0), (0.0, 0.0, 0.6, 0.8), ZEROS, ZEROS,
                         TRUTH_COVARIANCE_36, TRUTH_COVARIANCE_36),
        navsatfix_message(9, 30.5, 114.2, 0.0, ZEROS),
        clock_message(11),
        tf_message([transform_message(13, 'a', 'b', (0.0, 0.0, 0.0, 1.0)),
                    transform_message(13, 'b', 'c', (0.6, 0.0, 0.0, 0.8))]),
    ]
    for msg in messages:
        # rosbags is the reference serialiser (the bags are read by it and by ros2 bag).
        assert serialize_wire(msg) == serialize(msg), type(msg).__name__
    # The JointState case: rclpy's own bytes carry 4 more after the empty effort sequence.
    from rclpy.serialization import serialize_message

    joint = messages[0]
    assert len(serialize_message(joint)) == len(serialize_wire(joint)) + 4


VAR = ([1e-8, 2e-8, 3e-8], [4e-8, 5e-8, 6e-8])
COV = TRUTH_COVARIANCE_36
ODOMETRY_NAMES = ('px', 'py', 'pz', 'qx', 'qy', 'qz', 'qw', 'vx', 'vy', 'vz', 'wx', 'wy', 'wz')


def _tf(stamp: int, q0: object, q1: object) -> object:
    return tf_message([transform_message(stamp, 'a', 'b', q0),  # type: ignore[arg-type]
                       transform_message(stamp, 'b', 'c', q1)])  # type: ignore[arg-type]


# kind: (message from a stamp and 14 numbers, layout, the numbers' field names)
CASES = {
    'joint': (lambda t, v: joint_state_message(t, *v[:4]), JOINT_FIELDS,
              ('alpha', 'beta', 'alpha_rate', 'beta_rate')),
    'imu': (lambda t, v: imu_message(t, v[:3], v[3:6], *VAR), IMU_FIELDS,
            ('wx', 'wy', 'wz', 'ax', 'ay', 'az')),
    'odometry': (lambda t, v: odometry_message(t, v[:3], v[3:7], v[7:10], v[10:13], COV, COV),
                 ODOMETRY_FIELDS, ODOMETRY_NAMES),
    'fix': (lambda t, v: navsatfix_message(t, *v[:3], ZEROS), FIX_FIELDS, ('lat', 'lon', 'alt')),
    'clock': (lambda t, v: clock_message(t), CLOCK_FIELDS, ()),
    'tf': (lambda t, v: _tf(t, v[:4], v[4:8]), tf_fields(2),
           tuple(f'q{j}{a}' for j in range(2) for a in 'xyzw')),
}


@pytest.mark.parametrize('kind', sorted(CASES))
def test_packed_and_row_messages_equal_the_built_ones(kind: str) -> None:
    build, fields, names = CASES[kind]
    n = 20
    stamps = RNG.integers(0, 2**40, n)
    sec, nanosec = stamp_columns(stamps)
    values = RNG.normal(size=(14, n)) * 10.0
    # The template: the same message with zero stamp and numbers (unit quaternions).
    zero = np.zeros(14)
    zero[[3, 6]] = 1.0
    if kind == 'tf':
        stamps_named = {f'{p}{j}': c for j in range(2)
                        for p, c in (('sec', sec), ('nanosec', nanosec))}
    else:
        stamps_named = {'sec': sec, 'nanosec': nanosec}
    columns = {**stamps_named, **dict(zip(names, values, strict=False))}
    cdr = CdrTemplate(lambda: build(0, zero), fields)
    rows = cdr.rows(n, **columns)
    assert rows.shape == (n, cdr.message_size)
    for i in range(n):
        expected = serialize_wire(build(int(stamps[i]), values[:, i]))
        assert rows[i].tobytes() == expected
        assert cdr.pack(**{k: v[i] for k, v in columns.items()}) == expected


def test_packed_bytes_deserialise_in_rclpy() -> None:
    cdr = CdrTemplate(lambda: joint_state_message(0, 0.0, 0.0, 0.0, 0.0), JOINT_FIELDS)
    msg = deserialize_message(cdr.pack(sec=3, nanosec=5, alpha=1.5, beta=-2.5), JointState)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (3, 5)
    assert list(msg.position) == [1.5, -2.5] and list(msg.name) == ['outer', 'inner']
    imu = CdrTemplate(lambda: imu_message(0, ZEROS, ZEROS, [1.0] * 3, [2.0] * 3), IMU_FIELDS)
    back = deserialize_message(imu.pack(wz=7.0), Imu)
    assert back.angular_velocity.z == 7.0 and back.angular_velocity_covariance[8] == 1.0


def test_a_field_that_is_not_numeric_at_a_fixed_place_is_refused() -> None:
    with pytest.raises(ValueError, match='sentinel'):
        CdrTemplate(lambda: joint_state_message(0, 0.0, 0.0, 0.0, 0.0),
                    {'x': ('position[0]', 'f8'), 'y': ('position[0]', 'f8')})


@pytest.mark.parametrize('prefix', ['', 'a', 'ins_a', 'ins_abc'])
def test_an_imu_read_from_rclpy_bytes_has_the_messages_numbers(prefix: str) -> None:
    from rclpy.serialization import serialize_message

    from rins_ros.cdr import read_imu

    # Frame ids of every length mod 8 (the doubles' padding after the string differs).
    for _ in range(5):
        v = RNG.normal(size=12)
        msg = imu_message(int(RNG.integers(0, 2**40)), v[:3], v[3:6], list(v[6:9] ** 2),
                          list(v[9:12] ** 2), frame_prefix=prefix)
        msg.orientation.x, msg.orientation.w = 0.6, 0.8
        for data in (serialize_message(msg), serialize_wire(msg)):
            got = read_imu(data)
            assert got.stamp_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            w, a, q = msg.angular_velocity, msg.linear_acceleration, msg.orientation
            assert got.angular_velocity == (w.x, w.y, w.z)
            assert got.linear_acceleration == (a.x, a.y, a.z)
            assert got.orientation == (q.x, q.y, q.z, q.w)
            assert got.angular_velocity_covariance == tuple(msg.angular_velocity_covariance)
            assert got.linear_acceleration_covariance == tuple(
                msg.linear_acceleration_covariance)
            assert got.orientation_covariance == tuple(msg.orientation_covariance)


@pytest.mark.parametrize('names', [['outer', 'inner'], ['inner', 'outer', 'x'], ['ab'], []])
def test_a_joint_state_read_from_rclpy_bytes_has_the_messages_numbers(names: list[str]
                                                                      ) -> None:
    from rclpy.serialization import serialize_message

    from rins_ros.cdr import read_joint_state

    for frame_id in ('', 'base', 'turntable_base'):
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = 12345, 678_901_234
        msg.header.frame_id = frame_id
        msg.name = names
        msg.position = list(RNG.normal(size=len(names)))
        msg.velocity = list(RNG.normal(size=len(names)))
        for data in (serialize_message(msg), serialize_wire(msg)):
            got = read_joint_state(data)
            assert got.stamp_ns == 12345 * 10**9 + 678_901_234
            assert got.name == names
            assert got.position == tuple(msg.position)
            assert got.velocity == tuple(msg.velocity)


def test_the_turntables_template_bytes_read_back() -> None:
    from rins_ros.cdr import read_joint_state

    cdr = CdrTemplate(lambda: joint_state_message(0, 0.0, 0.0, 0.0, 0.0), JOINT_FIELDS)
    got = read_joint_state(cdr.pack(sec=3, nanosec=5, alpha=1.5, beta=-2.5, alpha_rate=0.25,
                                    beta_rate=-0.5))
    assert got == (3_000_000_005, ['outer', 'inner'], (1.5, -2.5), (0.25, -0.5))


def test_bytes_that_are_not_the_message_are_refused_by_name() -> None:
    from rins_ros.cdr import CdrError, read_imu, read_joint_state

    imu = serialize_wire(imu_message(5, ZEROS, ZEROS, [1.0] * 3, [1.0] * 3))
    joint = serialize_wire(joint_state_message(5, 0.1, 0.2, 0.3, 0.4))
    with pytest.raises(CdrError, match='sensor_msgs/Imu: 100 bytes'):
        read_imu(imu[:100])
    with pytest.raises(CdrError, match='not a little-endian CDR'):
        read_imu(b'\x00\x00\x00\x00' + imu[4:])  # big-endian encapsulation
    with pytest.raises(CdrError, match='sensor_msgs/JointState'):
        read_joint_state(joint[:40])
    with pytest.raises(CdrError, match='sensor_msgs/Imu frame_id'):
        read_imu(imu[:12] + b'\xff\xff\x00\x00' + imu[16:])  # a string past the end
