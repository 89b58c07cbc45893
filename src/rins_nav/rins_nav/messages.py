"""
The nav node's messages from the navigator's output: one builder for the node and ``rins nav``.

Message types only (through :mod:`rins_ros.ros_conversions`), no rclpy node, so the offline
tool builds byte-for-byte what the node publishes without ROS running.
"""

import copy

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from sensor_msgs.msg import NavSatFix, NavSatStatus

from rins_nav.navigator import Navigator, NavSolution, StreamIssue, degrees
from rins_ros.ros_conversions import (
    diagnostic_array,
    navsatfix_message,
    odometry_message,
    time_from_ns,
)

DIAGNOSTIC_NAME = 'nav'
OK = 0
WARN = 1
ERROR = 2


def solution_messages(
    navigator: Navigator, solution: NavSolution
) -> list[tuple[int, Odometry, NavSatFix]]:
    """``/nav/odometry`` and ``/nav/fix`` of each output sample, with its stamp (ns)."""
    if len(solution) == 0:
        return []
    position, orientation, linear, angular = navigator.odometry(solution)
    latitude_deg, longitude_deg = degrees(solution.latitude), degrees(solution.longitude)
    return [
        (int(stamp),
         odometry_message(int(stamp), position[i], orientation[i], linear[i], angular[i]),
         navsatfix_message(int(stamp), float(latitude_deg[i]), float(longitude_deg[i]),
                           float(solution.height[i])))
        for i, stamp in enumerate(solution.stamp_ns.tolist())
    ]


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
