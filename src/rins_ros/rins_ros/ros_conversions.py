"""
Conversions between ROS messages and the core's arrays: the only module that knows both.

Time in the core is float seconds since the start of the simulation; on the wire it is an
integer-nanosecond stamp. The simulated clock starts at 0, so a stamp of ``k * period_ns``
is sample ``k`` exactly.
"""

from collections.abc import Iterable, Mapping, Sequence
import math
from typing import Any

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    PoseWithCovarianceStamped,
    TransformStamped,
    TwistWithCovarianceStamped,
)
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, NavSatFix, NavSatStatus
from std_msgs.msg import String

from rins_ros.cdr import JointReading
from rins_ros.turntable_model import frame

GIMBAL_JOINT_NAMES = ('outer', 'inner')
NS = 1_000_000_000

IMU_FRAME = 'imu_link'
"""Frame of /imu/data_raw: the installation frame ``m`` (docs/design.md section 1.1)."""

WORLD_FRAME = 'odom'
"""Local ENU frame of /nav/odometry and /truth/odometry, origin at the start point
(REP-105: world-fixed, continuous, drifting with the navigation error)."""

BODY_FRAME = 'base_link'
"""REP-103 vehicle frame: x forward, y left, z up."""

UNKNOWN_COVARIANCE_36 = [-1.0 if i % 7 == 0 else 0.0 for i in range(36)]
"""Odometry covariance marked unknown: -1 on the diagonal, the sensor_msgs convention for
"not estimated" (a free-running INS has no covariance of its own)."""


STATUS_OK, STATUS_WARN, STATUS_ERROR = 0, 1, 2
"""diagnostic_msgs/DiagnosticStatus levels."""

TRUTH_COVARIANCE_36 = [0.0] * 36
"""The truth is exact: zero covariance (/truth/odometry, live and batch)."""


def time_from_ns(stamp_ns: int) -> Time:
    """``builtin_interfaces/Time`` of an integer-nanosecond stamp (>= 0)."""
    sec, nanosec = divmod(int(stamp_ns), NS)
    return Time(sec=sec, nanosec=nanosec)


def ns_from_time(stamp: Time) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


def clock_message(stamp_ns: int) -> Clock:
    """``/clock`` message for the simulated time ``stamp_ns``."""
    return Clock(clock=time_from_ns(stamp_ns))


def joint_state_message(
    stamp_ns: int, alpha: float, beta: float, alpha_rate: float, beta_rate: float
) -> JointState:
    """``/turntable/joint_states``: names outer, inner; position rad; velocity rad/s."""
    msg = JointState()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = ''
    msg.name = list(GIMBAL_JOINT_NAMES)
    msg.position = [float(alpha), float(beta)]
    msg.velocity = [float(alpha_rate), float(beta_rate)]
    return msg


def _outer_inner(names: Sequence[str]) -> tuple[int, int]:
    """Indices of the ``outer`` and ``inner`` joints in a joint state's names."""
    try:
        return names.index('outer'), names.index('inner')
    except ValueError as exc:
        raise ValueError(f'joint state without outer/inner joints: names = {names}') from exc


def gimbal_angles_from_joint_state(msg: JointState) -> tuple[int, float, float]:
    """
    Stamp (ns) and (alpha, beta) in rad from a joint state, by joint name.

    Raises
    ------
    ValueError
        If the message lacks the ``outer`` or ``inner`` joint.
    """
    outer, inner = _outer_inner(list(msg.name))
    return ns_from_time(msg.header.stamp), float(msg.position[outer]), \
        float(msg.position[inner])


def joint_state_values(msg: JointState) -> tuple[int, float, float, float, float]:
    """
    Stamp (ns), (alpha, beta) in rad and their rates in rad/s from a joint state, by name.

    Works on rclpy messages and on the rosbags messages of a bag alike.

    Raises
    ------
    ValueError
        If the message lacks the ``outer`` or ``inner`` joint or their velocities.
    """
    stamp, alpha, beta = gimbal_angles_from_joint_state(msg)
    names = list(msg.name)
    outer, inner = _outer_inner(names)
    velocity = list(msg.velocity)
    if len(velocity) != len(names):
        raise ValueError(f'joint state at {stamp} ns: {len(velocity)} velocities for '
                         f'{len(names)} joints')
    return stamp, alpha, beta, float(velocity[outer]), float(velocity[inner])


def joint_reading_values(reading: JointReading, *, rates: bool = True
                         ) -> tuple[int, float, float, float, float]:
    """
    :func:`joint_state_values` of a joint state read from its CDR bytes (a raw subscription).

    Without ``rates`` the velocities are neither needed nor checked (returned as NaN).

    Raises
    ------
    ValueError
        If the message lacks the ``outer`` or ``inner`` joint, their positions, or (with
        ``rates``) their velocities.
    """
    names, stamp = reading.name, reading.stamp_ns
    outer, inner = _outer_inner(names)
    position = reading.position
    if len(position) != len(names):
        raise ValueError(f'joint state at {stamp} ns: {len(position)} positions for '
                         f'{len(names)} joints')
    if not rates:
        return stamp, position[outer], position[inner], math.nan, math.nan
    velocity = reading.velocity
    if len(velocity) != len(names):
        raise ValueError(f'joint state at {stamp} ns: {len(velocity)} velocities for '
                         f'{len(names)} joints')
    return stamp, position[outer], position[inner], velocity[outer], velocity[inner]


def diagnostic_array(
    stamp_ns: int, name: str, values: Mapping[str, object], *, level: int = 0,
    message: str = 'ok', hardware_id: str = 'rins',
) -> DiagnosticArray:
    """One-status ``/diagnostics`` array with ``values`` as key-value pairs."""
    status = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                              hardware_id=hardware_id)
    status.values = [KeyValue(key=str(k), value=_format(v)) for k, v in values.items()]
    array = DiagnosticArray()
    array.header.stamp = time_from_ns(stamp_ns)
    array.status = [status]
    return array


def _format(value: object) -> str:
    if isinstance(value, float):
        return f'{value:.12g}'
    if isinstance(value, Iterable) and not isinstance(value, str):
        return '[' + ', '.join(_format(v) for v in value) + ']'
    return str(value)


def imu_message(
    stamp_ns: int, angular_velocity_m: Sequence[float], linear_acceleration_m: Sequence[float],
    angular_velocity_variance: Sequence[float], linear_acceleration_variance: Sequence[float],
    *, frame_prefix: str = '',
) -> Imu:
    """
    ``/imu/data_raw``: interval-mean rates ``dtheta/dt`` (rad/s) and ``dv/dt`` (m/s^2) in ``m``.

    Orientation is not provided (orientation_covariance[0] = -1); the rate covariances are
    diagonal, from the white-noise model.
    """
    msg = Imu()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame(frame_prefix, IMU_FRAME)
    msg.orientation_covariance = [-1.0] + [0.0] * 8
    w, a = angular_velocity_m, linear_acceleration_m
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = map(float, w)
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = map(
        float, a)
    msg.angular_velocity_covariance = _diagonal9(angular_velocity_variance)
    msg.linear_acceleration_covariance = _diagonal9(linear_acceleration_variance)
    return msg


def imu_data_message(
    stamp_ns: int, orientation_xyzw: Sequence[float], angular_velocity_body: Sequence[float],
    linear_acceleration_body: Sequence[float], angular_velocity_covariance: Sequence[float],
    linear_acceleration_covariance: Sequence[float],
    orientation_covariance: Sequence[float] | None = None, *, frame_prefix: str = '',
) -> Imu:
    """
    ``imu/data``: the IMU's rates and specific force in ``base_link``, with an orientation.

    As INS drivers publish it: ``orientation`` is ``base_link`` in ENU, rates and specific
    force are resolved in ``base_link``; covariances are full 3x3 (row-major). An orientation
    covariance of all zeros means "known orientation, covariance unknown" (the message
    definition's convention), used until a filter provides one.
    """
    msg = Imu()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame(frame_prefix, BODY_FRAME)
    q, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    q.x, q.y, q.z, q.w = map(float, orientation_xyzw)
    w.x, w.y, w.z = map(float, angular_velocity_body)
    a.x, a.y, a.z = map(float, linear_acceleration_body)
    msg.orientation_covariance = [float(v) for v in (orientation_covariance or [0.0] * 9)]
    msg.angular_velocity_covariance = [float(v) for v in angular_velocity_covariance]
    msg.linear_acceleration_covariance = [float(v) for v in linear_acceleration_covariance]
    return msg


def transform_message(stamp_ns: int, parent: str, child: str,
                      rotation_xyzw: Sequence[float]) -> TransformStamped:
    """A rotation-only ``geometry_msgs/TransformStamped`` (the turntable has no offsets)."""
    msg = TransformStamped()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = parent
    msg.child_frame_id = child
    r = msg.transform.rotation
    r.x, r.y, r.z, r.w = map(float, rotation_xyzw)
    return msg


def tf_message(transforms: Sequence[TransformStamped]) -> Any:
    """``tf2_msgs/TFMessage`` of the transforms (tf2_msgs is built into the venv)."""
    from tf2_msgs.msg import TFMessage

    return TFMessage(transforms=list(transforms))


def string_message(text: str) -> String:
    """``std_msgs/String`` (robot_description)."""
    return String(data=text)


def imu_vectors(msg: Imu) -> tuple[int, list[float], list[float]]:
    """Stamp (ns), angular velocity and linear acceleration (in ``m``) of an Imu message."""
    w, a = msg.angular_velocity, msg.linear_acceleration
    return ns_from_time(msg.header.stamp), [w.x, w.y, w.z], [a.x, a.y, a.z]


def odometry_message(
    stamp_ns: int, position_enu: Sequence[float], orientation_xyzw: Sequence[float],
    linear_velocity_body: Sequence[float], angular_velocity_body: Sequence[float],
    pose_covariance: Sequence[float] | None = None,
    twist_covariance: Sequence[float] | None = None, *, frame_prefix: str = '',
) -> Odometry:
    """
    Vehicle odometry: pose in the local ENU ``odom`` frame, twist in ``base_link``.

    Covariances are marked unknown unless given.
    """
    msg = Odometry()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame(frame_prefix, WORLD_FRAME)
    msg.child_frame_id = frame(frame_prefix, BODY_FRAME)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = map(float, position_enu)
    q.x, q.y, q.z, q.w = map(float, orientation_xyzw)
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    v.x, v.y, v.z = map(float, linear_velocity_body)
    w.x, w.y, w.z = map(float, angular_velocity_body)
    msg.pose.covariance = list(pose_covariance or UNKNOWN_COVARIANCE_36)
    msg.twist.covariance = list(twist_covariance or UNKNOWN_COVARIANCE_36)
    return msg


def navsatfix_message(
    stamp_ns: int, latitude_deg: float, longitude_deg: float, altitude_m: float,
    position_variance_enu: Sequence[float] | None = None, *, frame_prefix: str = '',
    position_covariance_enu: Sequence[float] | None = None,
) -> NavSatFix:
    """
    Geodetic position (WGS-84, degrees, metres) as a NavSatFix.

    A finite altitude and STATUS_FIX, as robot_localization's navsat_transform requires.
    Covariance type unknown unless given: diagonal E, N, U variances in m^2
    (``position_variance_enu``, DIAGONAL_KNOWN) or the full ENU matrix, 9 values row-major
    (``position_covariance_enu``, KNOWN).
    """
    msg = NavSatFix()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame(frame_prefix, BODY_FRAME)
    msg.status.status = NavSatStatus.STATUS_FIX
    msg.status.service = 0  # not a GNSS receiver: no GNSS service flags apply
    msg.latitude = float(latitude_deg)
    msg.longitude = float(longitude_deg)
    msg.altitude = float(altitude_m)
    if position_covariance_enu is not None:
        msg.position_covariance = [float(v) for v in position_covariance_enu]
        msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_KNOWN
    elif position_variance_enu is None:
        msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
    else:
        msg.position_covariance = _diagonal9(position_variance_enu)
        msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
    return msg


def _diagonal9(values: Sequence[float]) -> list[float]:
    out = [0.0] * 9
    out[0], out[4], out[8] = (float(v) for v in values)
    return out


def aiding_fix_values(msg: NavSatFix) -> tuple[int, float, float, float, float] | None:
    """
    An aiding fix as numbers: (stamp ns, latitude rad, longitude rad, sigma N m, sigma E m).

    The sigmas are the square roots of the ENU covariance's N and E diagonal (its other
    entries are not used: the filter takes independent North and East noise). None for a
    fix without a position (STATUS_NO_FIX).

    Raises
    ------
    ValueError
        For a fix with a non-finite position or without a known covariance.
    """
    if msg.status.status == NavSatStatus.STATUS_NO_FIX:
        return None
    cov = msg.position_covariance
    if msg.position_covariance_type == NavSatFix.COVARIANCE_TYPE_UNKNOWN or not (
            math.isfinite(cov[0]) and math.isfinite(cov[4]) and cov[0] > 0.0
            and cov[4] > 0.0):
        raise ValueError(f'aiding fix at {ns_from_time(msg.header.stamp)} ns: position '
                         f'covariance E {cov[0]!r}, N {cov[4]!r} m^2 (type '
                         f'{msg.position_covariance_type}): allowed: known, > 0')
    if not (math.isfinite(msg.latitude) and math.isfinite(msg.longitude)):
        raise ValueError(f'aiding fix at {ns_from_time(msg.header.stamp)} ns: latitude '
                         f'{msg.latitude!r}, longitude {msg.longitude!r}: allowed: finite')
    return (ns_from_time(msg.header.stamp), math.radians(msg.latitude),
            math.radians(msg.longitude), math.sqrt(cov[4]), math.sqrt(cov[0]))


def aiding_height_values(msg: PoseWithCovarianceStamped) -> tuple[int, str, float, float]:
    """
    A height reference as numbers: (stamp ns, frame id, z m, its sigma m).

    ``pose.pose.position.z`` and the square root of ``covariance[14]`` (the z variance);
    the other components are not used (a partial pose, as robot_localization takes them).

    Raises
    ------
    ValueError
        For a non-finite z or a variance that is not > 0.
    """
    z = float(msg.pose.pose.position.z)
    variance = float(msg.pose.covariance[14])
    if not (math.isfinite(z) and math.isfinite(variance) and variance > 0.0):
        raise ValueError(f'height reference at {ns_from_time(msg.header.stamp)} ns: z {z!r} '
                         f'm, variance {variance!r} m^2: allowed: finite, variance > 0')
    return ns_from_time(msg.header.stamp), msg.header.frame_id, z, math.sqrt(variance)


def aiding_velocity_values(msg: TwistWithCovarianceStamped
                           ) -> tuple[int, str, list[float], list[float]]:
    """
    An aiding velocity as numbers: (stamp ns, frame id, linear velocity, its sigmas).

    The sigmas are the square roots of the linear block's diagonal, in the message's frame.

    Raises
    ------
    ValueError
        For a non-finite velocity or a sigma that is not > 0.
    """
    v = msg.twist.twist.linear
    cov = msg.twist.covariance
    values = [float(v.x), float(v.y), float(v.z)]
    variances = [float(cov[0]), float(cov[7]), float(cov[14])]
    if not all(math.isfinite(x) for x in values + variances) or min(variances) <= 0.0:
        raise ValueError(f'aiding velocity at {ns_from_time(msg.header.stamp)} ns: '
                         f'{values} m/s, variances {variances}: allowed: finite, variances '
                         '> 0')
    return (ns_from_time(msg.header.stamp), msg.header.frame_id, values,
            [math.sqrt(x) for x in variances])
