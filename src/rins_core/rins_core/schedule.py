"""
Rotation schemes as data: a list of gimbal moves, each a turn then a rest.

Each move turns one gimbal by a signed angle at a rate, then rests.

A scheme comes from a YAML document (or the equivalent mapping)::

    name: zha16
    defaults: {rate_deg_per_s: 6.0, rest_s: 30.0}
    moves:
      - {gimbal: outer, angle_deg: 180}
      - {gimbal: inner, angle_deg: 180, rest_s: 30.0}

Per move: ``gimbal`` (``outer`` | ``inner``), ``angle_deg`` (signed, non-zero),
``rate_deg_per_s`` (> 0), ``rest_s`` (>= 0) and optionally ``acceleration_deg_per_s2``
(> 0; absent means the ideal profile, which jumps to the rate). Keys in ``defaults`` apply
to every move that does not set them. Reading a file is the caller's business: this module
parses text and mappings only.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
import math
from typing import Any, Literal

import yaml

from rins_core.params import ConfigError, check_number
from rins_core.units import DEG
from rins_core.yaml_text import load_yaml

Gimbal = Literal['outer', 'inner']
GIMBALS: tuple[Gimbal, ...] = ('outer', 'inner')

_MOVE_KEYS = ('gimbal', 'angle_deg', 'rate_deg_per_s', 'rest_s', 'acceleration_deg_per_s2')
_DEFAULT_KEYS = ('rate_deg_per_s', 'rest_s', 'acceleration_deg_per_s2')


class SchemeError(ConfigError):
    """A rotation scheme document is malformed; the message names the field and value."""


@dataclass(frozen=True)
class Move:
    """
    One step of a scheme: turn ``gimbal`` by ``angle`` at ``rate``, then rest.

    Attributes
    ----------
    gimbal : 'outer' or 'inner'
    angle : float, rad, signed change of the gimbal angle
    rate : float, rad/s, magnitude of the cruise rate
    rest : float, s, dwell after the turn
    acceleration : float or None, rad/s^2; None is the ideal (instant) rate change
    """

    gimbal: Gimbal
    angle: float
    rate: float
    rest: float
    acceleration: float | None = None

    @property
    def turn_duration(self) -> float:
        """Time (s) the gimbal is moving: trapezoidal (or triangular) when accelerating."""
        if self.acceleration is None:
            return abs(self.angle) / self.rate
        peak = self.peak_rate
        return abs(self.angle) / peak + peak / self.acceleration

    @property
    def peak_rate(self) -> float:
        """Largest rate reached (rad/s): the cruise rate, or less for a triangular profile."""
        if self.acceleration is None:
            return self.rate
        return min(self.rate, math.sqrt(abs(self.angle) * self.acceleration))

    @property
    def duration(self) -> float:
        """Turn plus rest (s)."""
        return self.turn_duration + self.rest


@dataclass(frozen=True)
class Scheme:
    """A named, validated sequence of moves, repeated cyclically."""

    name: str
    moves: tuple[Move, ...]

    @property
    def cycle_duration(self) -> float:
        """Duration of one pass through all moves (s)."""
        return math.fsum(m.duration for m in self.moves)

    def net_angle(self, gimbal: Gimbal) -> float:
        """Change of a gimbal angle over one cycle (rad): 0 for a returning scheme."""
        return math.fsum(m.angle for m in self.moves if m.gimbal == gimbal)


MIN_SAMPLES_PER_PHASE = 2
"""Fewest samples a turn or a rest may last: the navigator tells a gimbal rate step from
a ramp by the rate holding over two samples on either side (rins_core.compensation), and a
phase shorter than a sample would put several breakpoints into one sample interval."""


def check_sample_rate(scheme: Scheme, rate_hz: float, *, name: str = 'scheme') -> None:
    """
    Check that every turn and every rest of ``scheme`` lasts at least two samples.

    Raises
    ------
    SchemeError
        Naming the move, its duration and the shortest allowed at ``rate_hz``.
    """
    shortest = MIN_SAMPLES_PER_PHASE / rate_hz
    for i, move in enumerate(scheme.moves):
        for what, duration in (('turn', move.turn_duration), ('rest', move.rest)):
            if what == 'rest' and duration == 0.0:
                continue
            if duration < shortest:
                raise SchemeError(
                    f'{name}: moves[{i}] {what} lasts {duration:.3g} s: allowed: at least '
                    f'{MIN_SAMPLES_PER_PHASE} samples ({shortest:g} s at {rate_hz:g} Hz); '
                    'make the move slower or larger, the rest longer (or 0), or the rate '
                    'higher')


def _number(value: Any, field: str, unit: str, *, positive: bool, zero_ok: bool) -> float:
    if not positive:
        return check_number(field, value, unit=unit, error=SchemeError)
    if zero_ok:
        return check_number(field, value, minimum=0.0, unit=unit, error=SchemeError)
    return check_number(field, value, above=0.0, unit=unit, error=SchemeError)


def scheme_from_mapping(doc: Any, *, source: str = 'scheme') -> Scheme:
    """
    Validate a scheme mapping (the parsed YAML document) and build a :class:`Scheme`.

    Parameters
    ----------
    doc : mapping with ``name`` (optional), ``defaults`` (optional) and ``moves``
    source : str, used in error messages (a file name or a built-in name)

    Raises
    ------
    SchemeError
        Naming the offending field (e.g. ``moves[3].rate_deg_per_s``), its value and what is
        allowed.
    """
    if not isinstance(doc, Mapping):
        raise SchemeError(f'{source}: expected a mapping with a "moves" list, got {doc!r}')
    unknown = set(doc) - {'name', 'description', 'defaults', 'moves'}
    if unknown:
        raise SchemeError(
            f'{source}: unknown key(s) {sorted(unknown)}; allowed: name, description, '
            'defaults, moves'
        )
    name = doc.get('name', source)
    if not isinstance(name, str) or not name:
        raise SchemeError(f'{source}: name = {name!r}: expected a non-empty string')
    defaults = doc.get('defaults', {}) or {}
    if not isinstance(defaults, Mapping):
        raise SchemeError(f'{source}: defaults = {defaults!r}: expected a mapping')
    bad_defaults = set(defaults) - set(_DEFAULT_KEYS)
    if bad_defaults:
        raise SchemeError(
            f'{source}: defaults has unknown key(s) {sorted(bad_defaults)}; allowed: '
            + ', '.join(_DEFAULT_KEYS)
        )
    moves_doc = doc.get('moves')
    if not isinstance(moves_doc, Sequence) or isinstance(moves_doc, str) or not moves_doc:
        raise SchemeError(f'{source}: moves = {moves_doc!r}: expected a non-empty list')
    moves = []
    for index, raw in enumerate(moves_doc):
        where = f'{source}: moves[{index}]'
        if not isinstance(raw, Mapping):
            raise SchemeError(f'{where} = {raw!r}: expected a mapping')
        bad = set(raw) - set(_MOVE_KEYS)
        if bad:
            raise SchemeError(
                f'{where} has unknown key(s) {sorted(bad)}; allowed: ' + ', '.join(_MOVE_KEYS)
            )
        entry = {**defaults, **raw}
        gimbal = entry.get('gimbal')
        if gimbal not in GIMBALS:
            raise SchemeError(f'{where}.gimbal = {gimbal!r}: allowed: outer, inner')
        for key in ('angle_deg', 'rate_deg_per_s', 'rest_s'):
            if key not in entry:
                raise SchemeError(f'{where}.{key} is missing (set it here or in defaults)')
        angle = _number(entry['angle_deg'], f'{where}.angle_deg', 'deg',
                        positive=False, zero_ok=False)
        if angle == 0.0:
            raise SchemeError(f'{where}.angle_deg = 0: allowed: a non-zero angle in degrees')
        rate = _number(entry['rate_deg_per_s'], f'{where}.rate_deg_per_s', 'deg/s',
                       positive=True, zero_ok=False)
        rest = _number(entry['rest_s'], f'{where}.rest_s', 's', positive=True, zero_ok=True)
        acceleration = None
        if entry.get('acceleration_deg_per_s2') is not None:
            acceleration = _number(
                entry['acceleration_deg_per_s2'], f'{where}.acceleration_deg_per_s2',
                'deg/s^2; omit the key for the ideal profile', positive=True, zero_ok=False,
            ) * DEG
        moves.append(Move(gimbal=gimbal, angle=angle * DEG, rate=rate * DEG, rest=rest,
                          acceleration=acceleration))
    return Scheme(name=name, moves=tuple(moves))


def scheme_from_yaml(text: str, *, source: str = 'scheme') -> Scheme:
    """Parse and validate a scheme YAML document; see :func:`scheme_from_mapping`."""
    try:
        doc = load_yaml(text)
    except yaml.YAMLError as exc:
        raise SchemeError(f'{source}: not valid YAML: {exc}') from exc
    return scheme_from_mapping(doc, source=source)


def _zha16_moves() -> list[dict[str, Any]]:
    # docs/design.md section 2 table, in gimbal angle changes (deg).
    first_half = [('outer', 180), ('inner', 180), ('inner', -180), ('outer', -180),
                  ('inner', -180), ('outer', 180), ('outer', -180), ('inner', 180)]
    second_half = [(g, -a) for g, a in first_half]
    return [{'gimbal': g, 'angle_deg': a} for g, a in first_half + second_half]


def _calib6_moves(outer_deg: float = 5400.0) -> list[dict[str, Any]]:
    # Fifteen turns (outer_deg) of the outer gimbal about the vertical one way and as many
    # back, then the inner gimbal on by three turns and an eighth (the vertical through the
    # IMU in 45 deg steps), and the same with the inner gimbal back by three turns less an
    # eighth: docs/design.md 9.2.
    def stage(inner_deg: float) -> list[dict[str, Any]]:
        return [{'gimbal': 'outer', 'angle_deg': outer_deg},
                {'gimbal': 'outer', 'angle_deg': -outer_deg},
                {'gimbal': 'inner', 'angle_deg': inner_deg}]

    return stage(1125.0) + stage(-1035.0)


BUILTIN_SCHEMES: dict[str, dict[str, Any]] = {
    'calib90': {
        'name': 'calib90',
        'description': 'Faster calibration scheme of rins calibrate: calib6 five '
                       'times as fast, 75 outer turns about the vertical one way and 75 back, '
                       'the inner gimbal on by 1125 deg; the same with the inner gimbal back '
                       'by 1035 deg; 90 deg/s, 30 s rests, 1404 s cycle.',
        'defaults': {'rate_deg_per_s': 90.0, 'rest_s': 30.0},
        'moves': _calib6_moves(27000.0),
    },
    'calib6': {
        'name': 'calib6',
        'description': 'Calibration scheme of rins calibrate: 15 outer turns about the '
                       'vertical one way and 15 back, the inner gimbal on by 1125 deg; the '
                       'same with the inner gimbal back by 1035 deg; 18 deg/s, 30 s rests, '
                       '1500 s cycle.',
        'defaults': {'rate_deg_per_s': 18.0, 'rest_s': 30.0},
        'moves': _calib6_moves(),
    },
    'zha16': {
        'name': 'zha16',
        'description': '16-step dual-axis scheme of Zha, Chang & He 2020: 180 deg turns at '
                       '6 deg/s, 30 s rests, 960 s cycle.',
        'defaults': {'rate_deg_per_s': 6.0, 'rest_s': 30.0},
        'moves': _zha16_moves(),
    },
    'zha8': {
        'name': 'zha8',
        'description': 'The first eight steps of zha16 (480 s cycle).',
        'defaults': {'rate_deg_per_s': 6.0, 'rest_s': 30.0},
        'moves': _zha16_moves()[:8],
    },
    'single_axis_continuous': {
        'name': 'single_axis_continuous',
        'description': 'Continuous rotation of the outer (vertical) gimbal at 6 deg/s.',
        'defaults': {'rate_deg_per_s': 6.0, 'rest_s': 0.0},
        'moves': [{'gimbal': 'outer', 'angle_deg': 360.0}],
    },
    'single_axis_4pos': {
        'name': 'single_axis_4pos',
        'description': 'Four-position single-axis scheme about the vertical: 0 -> 180 -> 270 '
                       '-> 90 -> 0 deg, alternating direction, 6 deg/s, 30 s rests.',
        'defaults': {'rate_deg_per_s': 6.0, 'rest_s': 30.0},
        'moves': [{'gimbal': 'outer', 'angle_deg': a} for a in (180.0, 90.0, -180.0, -90.0)],
    },
}


def builtin_scheme(name: str) -> Scheme:
    """
    A built-in scheme by name.

    Raises
    ------
    SchemeError
        For an unknown name, listing the built-in names.
    """
    if name not in BUILTIN_SCHEMES:
        raise SchemeError(
            f'scheme = {name!r}: not a built-in scheme; allowed: '
            + ', '.join(sorted(BUILTIN_SCHEMES)) + ', or a path to a scheme YAML file'
        )
    return scheme_from_mapping(BUILTIN_SCHEMES[name], source=name)


def builtin_scheme_yaml(name: str) -> str:
    """The YAML text of a built-in scheme, a starting point for writing one's own."""
    builtin_scheme(name)
    return yaml.safe_dump(BUILTIN_SCHEMES[name], sort_keys=False)
