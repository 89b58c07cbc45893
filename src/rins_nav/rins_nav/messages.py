"""
The nav node's messages from the navigator's output: one builder for the node and ``rins nav``.

Message types only (through :mod:`rins_ros.ros_conversions`), no rclpy node, so the offline
tool builds byte-for-byte what the node publishes without ROS running.
"""

import copy

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import (
    PoseWithCovarianceStamped,
    TransformStamped,
    TwistWithCovarianceStamped,
)
from nav_msgs.msg import Odometry
import numpy as np
from numpy.typing import ArrayLike, NDArray
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from rins_core.filter_nav import POSITION_FIX, VELOCITY_B, VELOCITY_N
from rins_core.rep103 import (
    C_BASELINK_B,
    ros_orientation_enu_flu,
    vector_b_to_base_link,
    vector_base_link_to_b,
)
from rins_nav.navigator import Navigator, NavSolution, StreamIssue, degrees
from rins_ros.cdr import IMU_DATA_FIELDS, CdrTemplate, stamp_columns
from rins_ros.ros_conversions import (
    aiding_fix_values,
    aiding_height_values,
    aiding_velocity_values,
    diagnostic_array,
    imu_data_message,
    navsatfix_message,
    odometry_message,
    time_from_ns,
    transform_message,
)
from rins_ros.turntable_model import BASE_LINK, ODOM, frame

DIAGNOSTIC_NAME = 'nav'
OK = 0
WARN = 1
ERROR = 2


def solution_messages(
    navigator: Navigator, solution: NavSolution, *, frame_prefix: str = '',
) -> list[tuple[int, Odometry, NavSatFix]]:
    """
    ``/nav/odometry`` and ``/nav/fix`` of each output sample, with its stamp (ns).

    With the filter the covariances are the solution's (the filter's P in the messages'
    frames, :func:`rins_core.nav_covariance.ros_covariances`) and the fix's type KNOWN;
    without, they are marked unknown (a free-running INS has no covariance of its own).
    """
    solution = solution.outputs()
    if len(solution) == 0:
        return []
    position, orientation, linear, angular = navigator.odometry(solution)
    latitude_deg, longitude_deg = degrees(solution.latitude), degrees(solution.longitude)
    out = []
    for i, stamp in enumerate(solution.stamp_ns.tolist()):
        known = bool(np.all(np.isfinite(solution.pose_covariance[i])))
        pose = solution.pose_covariance[i].reshape(-1).tolist() if known else None
        twist = solution.twist_covariance[i].reshape(-1).tolist() if known else None
        fix = solution.fix_covariance[i].reshape(-1).tolist() if known else None
        out.append((
            int(stamp),
            odometry_message(int(stamp), position[i], orientation[i], linear[i], angular[i],
                             pose, twist, frame_prefix=frame_prefix),
            navsatfix_message(int(stamp), float(latitude_deg[i]), float(longitude_deg[i]),
                              float(solution.height[i]), frame_prefix=frame_prefix,
                              position_covariance_enu=fix)))
    return out


def waiting_fix_messages(navigator: Navigator, stamps_ns: list[int], *,
                         frame_prefix: str = '') -> list[NavSatFix]:
    """
    ``/nav/fix`` at the output samples of the alignment: STATUS_NO_FIX, covariance unknown.

    The position is the known mooring position the alignment uses (the ``odom`` origin), so
    that a consumer sees where the system is, but no fix to take.
    """
    if not stamps_ns:
        return []
    origin = navigator.origin
    assert origin is not None  # the first joint state is in
    latitude_deg, longitude_deg = degrees(np.array(origin[:2]))
    out = []
    for stamp in stamps_ns:
        msg = navsatfix_message(int(stamp), float(latitude_deg), float(longitude_deg),
                                origin[2], frame_prefix=frame_prefix)
        msg.status.status = NavSatStatus.STATUS_NO_FIX
        out.append(msg)
    return out


def feed_aiding_fix(navigator: Navigator, msg: NavSatFix) -> int | None:
    """
    An ``aiding/fix`` message into the navigator's filter; the epoch stamp it goes to.

    None when it is not used (STATUS_NO_FIX, or :meth:`Navigator.add_aiding` declines it).

    Raises
    ------
    ValueError
        For a fix without a known covariance or a position (the message names it).
    """
    values = aiding_fix_values(msg)
    if values is None:
        return None
    stamp, latitude, longitude, sigma_north, sigma_east = values
    return navigator.add_aiding(POSITION_FIX, stamp, [latitude, longitude],
                                [sigma_north, sigma_east])


def feed_aiding_velocity(navigator: Navigator, msg: TwistWithCovarianceStamped, *,
                         frame_prefix: str = '') -> int | None:
    """
    An ``aiding/velocity`` message into the navigator's filter; the epoch stamp it goes to.

    Frame ``odom``: East and North in ``n`` (``velocity_n``); frame ``base_link``: the three
    components turned into the vehicle frame ``b`` (``velocity_b``, ``v_b = C_baselink_b
    v_baselink``, the sigmas with them: ``b``'s x is ``base_link``'s -y).

    Raises
    ------
    ValueError
        For another frame, a non-finite value or a sigma not > 0.
    """
    stamp, frame_id, v, sigma = aiding_velocity_values(msg)
    if frame_id == frame(frame_prefix, ODOM):
        return navigator.add_aiding(VELOCITY_N, stamp, v[:2], sigma[:2])
    if frame_id == frame(frame_prefix, BASE_LINK):
        sigma_b = np.abs(C_BASELINK_B) @ np.array(sigma)
        return navigator.add_aiding(VELOCITY_B, stamp, vector_base_link_to_b(v), sigma_b)
    raise ValueError(f'aiding velocity at {stamp} ns: frame_id {frame_id!r}: allowed: '
                     f'{frame(frame_prefix, ODOM)!r} (E N in n) or '
                     f'{frame(frame_prefix, BASE_LINK)!r} (the vehicle frame)')


def feed_aiding_height(navigator: Navigator, msg: PoseWithCovarianceStamped, *,
                       frame_prefix: str = '') -> int | None:
    """
    An ``aiding/height`` message into the vertical channel; the stamp it goes to.

    Frame ``odom``: ``z`` is the height above the ``odom`` origin (its height plus ``z`` is
    the reference). The damped channel's fixed-gain loop does not use the variance, which
    must still be known; the filter with the free channel weighs the measurement with it.
    None when it is not used (:meth:`Navigator.add_height_reference` declines it).

    Raises
    ------
    ValueError
        For another frame, a non-finite z or a variance that is not > 0.
    """
    stamp, frame_id, z, sigma = aiding_height_values(msg)
    if frame_id != frame(frame_prefix, ODOM):
        raise ValueError(f'height reference at {stamp} ns: frame_id {frame_id!r}: allowed: '
                         f'{frame(frame_prefix, ODOM)!r} (height above the odom origin)')
    origin = navigator.origin
    if origin is None:
        return None
    return navigator.add_height_reference(stamp, origin[2] + z, sigma)


def _imu_data_arrays(solution: NavSolution, angular_velocity_covariance_m: ArrayLike,
                     linear_acceleration_covariance_m: ArrayLike
                     ) -> tuple[NDArray[np.float64], ...]:
    """Orientation, rates, specific force and covariances of ``imu/data`` per sample."""
    orientation = ros_orientation_enu_flu(solution.C_b_n)
    w = vector_b_to_base_link(solution.w_ib_b)
    a = vector_b_to_base_link(solution.f_b)
    R = C_BASELINK_B.T @ solution.C_m_b

    def rotate(covariance_m: ArrayLike) -> NDArray[np.float64]:
        S = np.asarray(covariance_m, dtype=np.float64).reshape(3, 3)
        rotated: NDArray[np.float64] = np.einsum('nij,jk,nlk->nil', R, S, R).reshape(-1, 9)
        return rotated

    return (orientation, w, a, rotate(angular_velocity_covariance_m),
            rotate(linear_acceleration_covariance_m))


def imu_data_messages(solution: NavSolution, angular_velocity_covariance_m: ArrayLike,
                      linear_acceleration_covariance_m: ArrayLike, *, frame_prefix: str = ''
                      ) -> list[Imu]:
    """
    ``imu/data`` of every sample of ``solution``: the IMU as a vehicle-fixed one would read it.

    Rates and specific force in ``base_link`` (interval means), the orientation of
    ``base_link`` in ENU from the navigation, and the covariances of ``imu/data_raw`` turned
    from ``imu_link`` into ``base_link`` (``R S R^T`` with ``R = C_baselink_m``).
    """
    if len(solution) == 0:
        return []
    orientation, w, a, w_cov, a_cov = _imu_data_arrays(
        solution, angular_velocity_covariance_m, linear_acceleration_covariance_m)
    return [imu_data_message(int(stamp), orientation[i], w[i], a[i], w_cov[i], a_cov[i],
                             frame_prefix=frame_prefix)
            for i, stamp in enumerate(solution.stamp_ns.tolist())]


_IMU_DATA_FIELDS = {
    **IMU_DATA_FIELDS,
    **{f'wc{i}': (f'angular_velocity_covariance[{i}]', 'f8') for i in range(9)},
    **{f'ac{i}': (f'linear_acceleration_covariance[{i}]', 'f8') for i in range(9)},
}


class ImuDataEncoder:
    """
    The serialised ``imu/data`` messages of :func:`imu_data_messages`, without building them.

    The same numbers packed into a template of the message (:mod:`rins_ros.cdr`): bytes as
    the message travels, for the node to publish sample by sample.
    """

    def __init__(self, *, frame_prefix: str = '') -> None:
        zeros = (0.0, 0.0, 0.0)
        self._cdr = CdrTemplate(
            lambda: imu_data_message(0, (0.0, 0.0, 0.0, 1.0), zeros, zeros, [0.0] * 9,
                                     [0.0] * 9, frame_prefix=frame_prefix), _IMU_DATA_FIELDS)

    def encode(self, solution: NavSolution, angular_velocity_covariance_m: ArrayLike,
               linear_acceleration_covariance_m: ArrayLike) -> list[bytes]:
        """One message's bytes per sample of ``solution``."""
        if len(solution) == 0:
            return []
        orientation, w, a, w_cov, a_cov = _imu_data_arrays(
            solution, angular_velocity_covariance_m, linear_acceleration_covariance_m)
        sec, nanosec = stamp_columns(solution.stamp_ns)
        # All rows at once (the template's column fill): a pack per sample cost the node more.
        rows = self._cdr.rows(
            len(solution), sec=sec, nanosec=nanosec,
            **{f'q{c}': orientation[:, j] for j, c in enumerate('xyzw')},
            **{f'w{c}': w[:, j] for j, c in enumerate('xyz')},
            **{f'a{c}': a[:, j] for j, c in enumerate('xyz')},
            **{f'wc{j}': w_cov[:, j] for j in range(9)},
            **{f'ac{j}': a_cov[:, j] for j in range(9)})
        return [row.tobytes() for row in rows]


def odom_transforms(navigator: Navigator, solution: NavSolution, *, frame_prefix: str = ''
                    ) -> list[TransformStamped]:
    """``odom -> base_link`` of each output sample: the navigated pose, for ``/tf``."""
    solution = solution.outputs()
    if len(solution) == 0:
        return []
    position, orientation, _, _ = navigator.odometry(solution)
    parent, child = frame(frame_prefix, ODOM), frame(frame_prefix, BASE_LINK)
    out = []
    for i, stamp in enumerate(solution.stamp_ns.tolist()):
        msg = transform_message(int(stamp), parent, child, orientation[i])
        t = msg.transform.translation
        t.x, t.y, t.z = (float(v) for v in position[i])
        out.append(msg)
    return out


def no_fix_message(stamp_ns: int, last_fix: NavSatFix | None) -> NavSatFix:
    """
    ``/nav/fix`` once the navigation has halted: STATUS_NO_FIX, so no consumer takes it.

    The position is the last one published (NaN before any), its covariance unknown.
    """
    msg = copy.deepcopy(last_fix) if last_fix is not None else navsatfix_message(
        stamp_ns, float('nan'), float('nan'), float('nan'))
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.status.status = NavSatStatus.STATUS_NO_FIX
    msg.position_covariance = [0.0] * 9
    msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
    return msg


def issue_diagnostic(stamp_ns: int, issue: StreamIssue, samples: int) -> DiagnosticArray:
    """``/diagnostics`` of a stream issue: ERROR when it halts the navigation, else WARN."""
    return diagnostic_array(
        stamp_ns, DIAGNOSTIC_NAME,
        {'issue': issue.kind, 'topic': issue.topic, 'stamps_ns': list(issue.stamps_ns),
         'samples': samples},
        level=ERROR if issue.halts else WARN, message=issue.text)


def status_diagnostic(stamp_ns: int, navigator: Navigator,
                      values: dict[str, object]) -> DiagnosticArray:
    """
    ``/diagnostics`` status: samples integrated, halted or not, and ``values``.

    With the filter also the alignment phase (coarse, fine, navigation) and the estimated
    biases with their sigma (:meth:`Navigator.filter_status`); the message says
    ``aligning`` until the solutions begin.
    """
    filter_status = navigator.filter_status()
    message = 'halted' if navigator.halted else 'ok'
    if not navigator.halted and 'phase' in filter_status and not navigator.aligned:
        message = f'aligning ({filter_status["phase"]})'
    return diagnostic_array(
        stamp_ns, DIAGNOSTIC_NAME,
        {'samples': navigator.samples, 'halted': navigator.halted, **filter_status, **values},
        level=ERROR if navigator.halted else OK, message=message)


assert DiagnosticStatus.ERROR == bytes([ERROR]) and DiagnosticStatus.WARN == bytes([WARN])
