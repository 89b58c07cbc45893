"""
Conversions between ROS messages and the core's arrays: the only module that knows both.

Time in the core is float seconds since the start of the simulation; on the wire it is an
integer-nanosecond stamp. The simulated clock starts at 0, so a stamp of ``k * period_ns``
is sample ``k`` exactly.
"""

from collections.abc import Iterable, Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

GIMBAL_JOINT_NAMES = ('outer', 'inner')
NS = 1_000_000_000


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


def gimbal_angles_from_joint_state(msg: JointState) -> tuple[int, float, float]:
    """
    Stamp (ns) and (alpha, beta) in rad from a joint state, by joint name.

    Raises
    ------
    ValueError
        If the message lacks the ``outer`` or ``inner`` joint.
    """
    names = list(msg.name)
    try:
        outer, inner = names.index('outer'), names.index('inner')
    except ValueError as exc:
        raise ValueError(f'joint state without outer/inner joints: names = {names}') from exc
    return ns_from_time(msg.header.stamp), float(msg.position[outer]), \
        float(msg.position[inner])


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
