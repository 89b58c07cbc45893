"""
Declarative parameter descriptions shared by the ROS nodes, the batch runner and the tests.

Each node's parameters are a tuple of :class:`ParamSpec`. The nodes declare ROS parameters
from them (with descriptors: description, unit, range, read-only), the batch runner
validates a ``--params-file`` section against the same specs, and the launch description is
generated from them, so there is one description of every parameter.

Values keep their human units at this layer (the name carries the unit suffix, e.g.
``gyro_bias_deg_per_h``); the ``*_from_params`` builders of each module convert to SI once.
"""

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

ParamValue = bool | int | float | str | list[float] | list[int] | list[str]


class ConfigError(ValueError):
    """Base of every configuration error of rins: caught at the edges, reported, exit 2."""


class ParamError(ConfigError):
    """A parameter value is not allowed; the message names it, its value and what is allowed."""


def not_allowed(name: str, value: Any, allowed: str, *,
                error: type[ConfigError] = ParamError) -> ConfigError:
    """The one form of every configuration message: ``'<name> = <value>: allowed: <what>'``."""
    return error(f'{name} = {value!r}: allowed: {allowed}')


def _bounds_text(minimum: float | None, maximum: float | None, above: float | None,
                 below: float | None, unit: str) -> str:
    parts = ['a finite number']
    parts += [f'>= {minimum:g}'] if minimum is not None else []
    parts += [f'> {above:g}'] if above is not None else []
    parts += [f'<= {maximum:g}'] if maximum is not None else []
    parts += [f'< {below:g}'] if below is not None else []
    return ' '.join(parts) + (f' [{unit}]' if unit else '')


def check_number(
    name: str, value: Any, *, minimum: float | None = None, maximum: float | None = None,
    above: float | None = None, below: float | None = None, unit: str = '',
    error: type[ConfigError] = ParamError,
) -> float:
    """
    A finite real number (an integer is accepted) within inclusive or strict bounds.

    Raises
    ------
    ConfigError (``error``)
        ``'<name> = <value>: allowed: a finite number > 0 [unit]'`` and the like.
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise not_allowed(name, value, _bounds_text(minimum, maximum, above, below, unit),
                          error=error)
    x = float(value)
    if not math.isfinite(x) or (minimum is not None and x < minimum) or (
            maximum is not None and x > maximum) or (above is not None and x <= above) or (
            below is not None and x >= below):
        raise not_allowed(name, value, _bounds_text(minimum, maximum, above, below, unit),
                          error=error)
    return x


def check_array(
    name: str, value: Any, *, shape: tuple[int, ...], unit: str = '',
    error: type[ConfigError] = ParamError,
) -> NDArray[np.float64]:
    """
    A finite float array of exactly ``shape`` (a copy).

    Raises
    ------
    ConfigError (``error``)
        Naming ``name``, the value and the shape allowed.
    """
    what = ('a finite number' if shape == () else
            f'{shape[0]} finite numbers' if len(shape) == 1 else
            'a finite ' + 'x'.join(map(str, shape)) + ' matrix') + (f' [{unit}]' if unit else '')
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise not_allowed(name, value, what, error=error) from None
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise not_allowed(name, value, what, error=error)
    return array


@dataclass(frozen=True)
class ParamSpec:
    """
    One parameter: name (with unit suffix), default, description and constraints.

    Attributes
    ----------
    name : str
    default : bool, int, float, str or list of numbers
        Also fixes the type: a float parameter accepts integers; a list default fixes the
        element type, and ``length`` (if set) the allowed lengths.
    description : str
        Meaning, including the unit in words.
    unit : str
        Unit for descriptors and start-up echo, e.g. ``deg/h``; empty for dimensionless.
    minimum, maximum : float or None
        Inclusive bounds for numbers and for every element of a list.
    choices : tuple of str or None
        Allowed values of a string parameter.
    length : tuple of int or None
        Allowed lengths of a list parameter (e.g. ``(1, 3)``: one value for every axis or
        one per axis).
    """

    name: str
    default: ParamValue
    description: str
    unit: str = ''
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    length: tuple[int, ...] | None = None

    def allowed(self) -> str:
        """Human description of the allowed values, for error messages."""
        if self.choices is not None:
            return 'one of ' + ', '.join(self.choices)
        parts = []
        kind = type(self.default)
        if isinstance(self.default, list):
            element = 'number' if not self.default or not isinstance(self.default[0], str) \
                else 'string'
            lengths = ' or '.join(str(n) for n in self.length) if self.length else 'any'
            parts.append(f'a list of {lengths} {element}s')
        elif kind is bool:
            parts.append('true or false')
        elif kind is int:
            parts.append('an integer')
        elif kind is float:
            parts.append('a number')
        else:
            parts.append('a string')
        if self.minimum is not None:
            parts.append(f'>= {self.minimum:g}')
        if self.maximum is not None:
            parts.append(f'<= {self.maximum:g}')
        return ' '.join(parts) + (f' [{self.unit}]' if self.unit else '')

    def check(self, value: Any, *, prefix: str = '') -> ParamValue:
        """
        Validate (and normalise: int to float, tuple to list) one value.

        Raises
        ------
        ParamError
            ``'<prefix><name> = <value>: allowed: <what>'``.
        """
        def fail() -> ParamError:
            return ParamError(f'{prefix}{self.name} = {value!r}: allowed: {self.allowed()}')

        default = self.default
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise fail()
            return value
        if isinstance(default, int | float):
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise fail()
            if isinstance(default, int) and not isinstance(value, int):
                raise fail()
            self._check_range(value, fail)
            return value if isinstance(default, int) else float(value)
        if isinstance(default, str):
            if not isinstance(value, str):
                raise fail()
            if self.choices is not None and value not in self.choices:
                raise fail()
            return value
        # List parameter.
        if isinstance(value, str) or not isinstance(value, Sequence):
            raise fail()
        items = list(value)
        if self.length is not None and len(items) not in self.length:
            raise fail()
        if default and isinstance(default[0], str):
            if not all(isinstance(v, str) for v in items):
                raise fail()
            return [str(v) for v in items]
        out: list[float] = []
        for v in items:
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise fail()
            self._check_range(v, fail)
            out.append(float(v))
        return out

    def _check_range(self, v: float, fail: Any) -> None:
        if not math.isfinite(v):
            raise fail()
        if self.minimum is not None and v < self.minimum:
            raise fail()
        if self.maximum is not None and v > self.maximum:
            raise fail()


def validate_params(
    specs: Iterable[ParamSpec], values: Mapping[str, Any], *, section: str = '',
    allow_unknown: bool = False,
) -> dict[str, ParamValue]:
    """
    Fill defaults and validate ``values`` against ``specs``.

    Parameters
    ----------
    specs : the node's parameter specs
    values : mapping from parameter name to value (a ``ros__parameters`` section)
    section : str, e.g. ``'imu_sim_node'``, prefixed to names in error messages
    allow_unknown : bool
        Accept names without a spec (they are dropped); by default an unknown name is an
        error, since it is almost always a typo.

    Returns
    -------
    dict with every spec's name, in spec order.
    """
    specs = tuple(specs)
    known = {s.name for s in specs}
    prefix = f'{section}.' if section else ''
    unknown = sorted(set(values) - known)
    if unknown and not allow_unknown:
        raise ParamError(
            f'{prefix}{unknown[0]}: unknown parameter; allowed: ' + ', '.join(sorted(known))
        )
    return {
        s.name: s.check(values[s.name], prefix=prefix) if s.name in values else _copy(s.default)
        for s in specs
    }


def validate_subset(
    specs: Iterable[ParamSpec], values: Mapping[str, Any], *, section: str = '',
    allow_unknown: bool = True,
) -> dict[str, ParamValue]:
    """
    Validate the part of a node's parameters that ``specs`` describe.

    The mapping is usually a whole node's parameters, checked against all its specs by the
    caller, so names outside ``specs`` are ignored unless ``allow_unknown`` is False.
    """
    specs = tuple(specs)
    known = {s.name for s in specs}
    mine = {k: v for k, v in values.items() if k in known} if allow_unknown else values
    return validate_params(specs, mine, section=section)


def _copy(value: ParamValue) -> ParamValue:
    return value[:] if isinstance(value, list) else value


def defaults(specs: Iterable[ParamSpec]) -> dict[str, ParamValue]:
    """The default value of every spec."""
    return {s.name: _copy(s.default) for s in specs}


def per_axis(value: Sequence[float], *, name: str) -> list[float]:
    """
    Expand a per-axis list: one value means the same on every axis, three mean x, y, z.

    Raises
    ------
    ParamError
        For any other length.
    """
    values = [float(v) for v in value]
    if len(values) == 1:
        return values * 3
    if len(values) == 3:
        return values
    raise ParamError(f'{name} = {list(value)!r}: allowed: 1 value (every axis) or 3 (x, y, z)')


def format_params(specs: Iterable[ParamSpec], values: Mapping[str, Any]) -> str:
    """Start-up echo of the effective parameters with their units (one per line)."""
    lines = []
    for s in specs:
        unit = f' [{s.unit}]' if s.unit else ''
        lines.append(f'  {s.name} = {values.get(s.name, s.default)!r}{unit}')
    return '\n'.join(lines)
