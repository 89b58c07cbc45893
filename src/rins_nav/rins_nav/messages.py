"""
The nav node's messages from the navigator's output: one builder for the node and ``rins nav``.

Message types only (through :mod:`rins_ros.ros_conversions`), no rclpy node, so the offline
tool builds byte-for-byte what the node publishes without ROS running.
"""

import copy

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
import numpy as np
from numpy.typing import ArrayLike, NDArray
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from rins_core.rep103 import C_BASELINK_B, ros_orientation_enu_flu, vector_b_to_base_link
from rins_nav.navigator import Navigator, NavSolution, StreamIssue, degrees
from rins_ros.cdr import IMU_DATA_FIELDS, CdrTemplate
from rins_ros.ros_conversions import (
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
    """``/nav/odometry`` and ``/nav/fix`` of each output sample, with its stamp (ns)."""
    solution = solution.outputs()
    if len(solution) == 0:
        return []
    position, orientation, linear, angular = navigator.odometry(solution)
    latitude_deg, longitude_deg = degrees(solution.latitude), degrees(solution.longitude)
    return [
        (int(stamp),
         odometry_message(int(stamp), position[i], orientation[i], linear[i], angular[i],
                          frame_prefix=frame_prefix),
         navsatfix_message(int(stamp), float(latitude_deg[i]), float(longitude_deg[i]),
                           float(solution.height[i]), frame_prefix=frame_prefix))
        for i, stamp in enumerate(solution.stamp_ns.tolist())
    ]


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
        out = []
        for i, stamp in enumerate(solution.stamp_ns.tolist()):
            sec, nanosec = divmod(int(stamp), 1_000_000_000)
            q, wi, ai, wc, ac = (orientation[i].tolist(), w[i].tolist(), a[i].tolist(),
                                 w_cov[i].tolist(), a_cov[i].tolist())
            out.append(self._cdr.pack(
                sec=sec, nanosec=nanosec, qx=q[0], qy=q[1], qz=q[2], qw=q[3], wx=wi[0],
                wy=wi[1], wz=wi[2], ax=ai[0], ay=ai[1], az=ai[2],
                **{f'wc{j}': wc[j] for j in range(9)}, **{f'ac{j}': ac[j] for j in range(9)}))
        return out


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
    """``/diagnostics`` status: samples integrated, halted or not, and ``values``."""
    return diagnostic_array(
        stamp_ns, DIAGNOSTIC_NAME,
        {'samples': navigator.samples, 'halted': navigator.halted, **values},
        level=ERROR if navigator.halted else OK,
        message='halted' if navigator.halted else 'ok')


assert DiagnosticStatus.ERROR == bytes([ERROR]) and DiagnosticStatus.WARN == bytes([WARN])
