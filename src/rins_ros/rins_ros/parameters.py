"""
Declare a node's ROS parameters from the core's :class:`~rins_core.params.ParamSpec` list.

Every parameter gets a default and a ``ParameterDescriptor`` (description with unit, range,
read-only: these nodes are configured at start-up only), and the values are validated with
the same :func:`~rins_core.params.validate_params` the batch runner uses. A bad value ends
the node before it does anything, with a message naming the parameter.
"""

from collections.abc import Iterable
import sys
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from rins_core.params import ParamError, ParamSpec, ParamValue, format_params, validate_params


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ROS descriptor of one spec: description with unit and allowed values, range."""
    text = spec.description + (f' [{spec.unit}]' if spec.unit else '')
    if spec.choices:
        text += ' (one of: ' + ', '.join(spec.choices) + ')'
    d = ParameterDescriptor(description=text, read_only=True)
    scalar = not isinstance(spec.default, list | str | bool)
    if scalar and (spec.minimum is not None or spec.maximum is not None):
        low = spec.minimum if spec.minimum is not None else -sys.float_info.max
        high = spec.maximum if spec.maximum is not None else sys.float_info.max
        if isinstance(spec.default, int):
            d.integer_range = [IntegerRange(from_value=int(max(low, -2**63)),
                                            to_value=int(min(high, 2**63 - 1)), step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                         to_value=float(high), step=0.0)]
    return d


def declare_and_validate(node: Node, specs: Iterable[ParamSpec]) -> dict[str, ParamValue]:
    """
    Declare every spec on ``node``, read the values and validate them.

    Range violations are caught here with our message rather than rclpy's (rclpy rejects an
    out-of-range override with an exception that does not always name the parameter).

    Raises
    ------
    ParamError
        Naming the node, the parameter, its value and what is allowed.
    """
    specs = tuple(specs)
    values: dict[str, Any] = {}
    for spec in specs:
        # Declare without the range and with dynamic typing, so that every override reaches
        # the one validation the batch runner applies too (and its message) instead of
        # failing inside rclpy: an integer given for a double (`rate_hz: 100`, as users
        # write it) is accepted there and converted, an out-of-range value named.
        d = descriptor(spec)
        d.floating_point_range = []
        d.integer_range = []
        d.dynamic_typing = True
        try:
            param = node.declare_parameter(spec.name, spec.default, d)
        except Exception as exc:  # rclpy raises several types for a mistyped override
            raise ParamError(
                f'{node.get_name()}.{spec.name}: {exc}; allowed: {spec.allowed()}'
            ) from exc
        values[spec.name] = param.value
    result = validate_params(specs, values, section=node.get_name())
    node.get_logger().info('parameters:\n' + format_params(specs, result))
    return result
