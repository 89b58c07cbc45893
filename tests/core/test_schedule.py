"""Tests of rins_core.schedule: the built-in schemes, YAML parsing and its error messages."""

import math

import pytest

from rins_core.schedule import (
    BUILTIN_SCHEMES,
    Move,
    SchemeError,
    builtin_scheme,
    builtin_scheme_yaml,
    scheme_from_mapping,
    scheme_from_yaml,
)
from rins_core.units import DEG

# docs/design.md section 2: (step, gimbal, start_deg, end_deg); alpha is the outer gimbal, beta the
# inner one.
ZHA16_TABLE = [
    (1, 'alpha', 0, 180), (2, 'beta', 0, 180), (3, 'beta', 180, 0), (4, 'alpha', 180, 0),
    (5, 'beta', 0, -180), (6, 'alpha', 0, 180), (7, 'alpha', 180, 0), (8, 'beta', -180, 0),
    (9, 'alpha', 0, -180), (10, 'beta', 0, -180), (11, 'beta', -180, 0),
    (12, 'alpha', -180, 0), (13, 'beta', 0, 180), (14, 'alpha', 0, -180),
    (15, 'alpha', -180, 0), (16, 'beta', 180, 0),
]
GIMBAL_OF = {'alpha': 'outer', 'beta': 'inner'}

# Angles and durations are converted once between degrees and radians; the round trip
# costs a few ulps, far below anything physical.
ROUND_OFF = 1e-12


def _walk(scheme_name: str) -> list[tuple[str, float, float]]:
    """(gimbal, start_deg, end_deg) of every move, accumulating the scheme's angle changes."""
    angle = {'outer': 0.0, 'inner': 0.0}
    out = []
    for move in builtin_scheme(scheme_name).moves:
        start = angle[move.gimbal]
        angle[move.gimbal] += move.angle / DEG
        out.append((move.gimbal, start, angle[move.gimbal]))
    return out


def test_zha16_is_designs_table() -> None:
    walk = _walk('zha16')
    assert len(walk) == 16
    for (step, gimbal, start, end), (g, s, e) in zip(ZHA16_TABLE, walk, strict=True):
        assert g == GIMBAL_OF[gimbal], f'step {step}'
        assert s == pytest.approx(start, abs=ROUND_OFF), f'step {step}'
        assert e == pytest.approx(end, abs=ROUND_OFF), f'step {step}'


def test_zha16_timing() -> None:
    scheme = builtin_scheme('zha16')
    for move in scheme.moves:
        assert move.rate == pytest.approx(6.0 * DEG, rel=ROUND_OFF)
        assert move.rest == 30.0
        assert move.acceleration is None
        assert move.turn_duration == pytest.approx(30.0, rel=ROUND_OFF)
        assert move.duration == pytest.approx(60.0, rel=ROUND_OFF)
    assert scheme.cycle_duration == pytest.approx(960.0, rel=ROUND_OFF)
    assert scheme.net_angle('outer') == 0.0
    assert scheme.net_angle('inner') == 0.0


def test_zha8_is_first_half_of_zha16() -> None:
    zha8, zha16 = builtin_scheme('zha8'), builtin_scheme('zha16')
    assert zha8.moves == zha16.moves[:8]
    assert zha8.cycle_duration == pytest.approx(480.0, rel=ROUND_OFF)
    # The first half alone also returns both gimbals to zero.
    assert zha8.net_angle('outer') == 0.0
    assert zha8.net_angle('inner') == 0.0


def test_single_axis_continuous() -> None:
    scheme = builtin_scheme('single_axis_continuous')
    (move,) = scheme.moves
    assert move.gimbal == 'outer'
    assert move.angle == pytest.approx(2 * math.pi, rel=ROUND_OFF)
    assert move.rest == 0.0
    assert move.rate == pytest.approx(6.0 * DEG, rel=ROUND_OFF)
    assert scheme.cycle_duration == pytest.approx(60.0, rel=ROUND_OFF)
    assert scheme.net_angle('outer') == pytest.approx(2 * math.pi, rel=ROUND_OFF)


def test_single_axis_4pos() -> None:
    walk = _walk('single_axis_4pos')
    assert all(g == 'outer' for g, _, _ in walk)
    positions = [walk[0][1]] + [e for _, _, e in walk]
    assert positions == pytest.approx([0, 180, 270, 90, 0], abs=ROUND_OFF)
    scheme = builtin_scheme('single_axis_4pos')
    # Alternating pairs of directions, 30 s rests: 2 x (30 + 30) + 2 x (15 + 30) s.
    assert [math.copysign(1, m.angle) for m in scheme.moves] == [1, 1, -1, -1]
    assert scheme.cycle_duration == pytest.approx(210.0, rel=ROUND_OFF)


@pytest.mark.parametrize('name', sorted(BUILTIN_SCHEMES))
def test_builtin_yaml_round_trip(name: str) -> None:
    assert scheme_from_yaml(builtin_scheme_yaml(name), source=name) == builtin_scheme(name)


def test_unknown_builtin_lists_names() -> None:
    with pytest.raises(SchemeError, match=r"scheme = 'zha32'.*allowed: .*zha16"):
        builtin_scheme('zha32')


def test_defaults_and_overrides() -> None:
    scheme = scheme_from_yaml(
        'name: mine\n'
        'defaults: {rate_deg_per_s: 10, rest_s: 5, acceleration_deg_per_s2: 20}\n'
        'moves:\n'
        '  - {gimbal: inner, angle_deg: -90}\n'
        '  - {gimbal: outer, angle_deg: 45, rate_deg_per_s: 3, rest_s: 0,'
        ' acceleration_deg_per_s2: null}\n'
    )
    first, second = scheme.moves
    assert scheme.name == 'mine'
    assert first == Move(gimbal='inner', angle=-90 * DEG, rate=10 * DEG, rest=5.0,
                         acceleration=20 * DEG)
    assert second == Move(gimbal='outer', angle=45 * DEG, rate=3 * DEG, rest=0.0)


def test_trapezoid_and_triangle_durations() -> None:
    # 180 deg at 6 deg/s with 2 deg/s^2: 3 s ramps, 27 s cruise, 33 s turn in all.
    trapezoid = Move(gimbal='outer', angle=180 * DEG, rate=6 * DEG, rest=0.0,
                     acceleration=2 * DEG)
    assert trapezoid.peak_rate == pytest.approx(6 * DEG, rel=ROUND_OFF)
    assert trapezoid.turn_duration == pytest.approx(33.0, rel=ROUND_OFF)
    # 8 deg with 2 deg/s^2 never reaches 6 deg/s: peak sqrt(8 * 2) = 4 deg/s, 2 x 2 s.
    triangle = Move(gimbal='inner', angle=-8 * DEG, rate=6 * DEG, rest=1.0,
                    acceleration=2 * DEG)
    assert triangle.peak_rate == pytest.approx(4 * DEG, rel=ROUND_OFF)
    assert triangle.turn_duration == pytest.approx(4.0, rel=ROUND_OFF)
    assert triangle.duration == pytest.approx(5.0, rel=ROUND_OFF)


MOVE = '{gimbal: outer, angle_deg: 180, rate_deg_per_s: 6, rest_s: 30}'


@pytest.mark.parametrize(
    ('text', 'fragments'),
    [
        pytest.param('moves: [{gimbal: middle, angle_deg: 180, rate_deg_per_s: 6, rest_s: 30}]',
                     ['moves[0].gimbal', "'middle'", 'outer, inner'], id='bad gimbal'),
        pytest.param(f'moves: [{MOVE}, {{gimbal: inner, angle_deg: 0, rate_deg_per_s: 6,'
                     ' rest_s: 30}]',
                     ['moves[1].angle_deg', '= 0', 'non-zero'], id='zero angle'),
        pytest.param('moves: [{gimbal: outer, angle_deg: 180, rate_deg_per_s: -6, rest_s: 30}]',
                     ['moves[0].rate_deg_per_s', '-6', '> 0 [deg/s]'], id='negative rate'),
        pytest.param('moves: [{gimbal: outer, angle_deg: 180, rate_deg_per_s: 0, rest_s: 30}]',
                     ['moves[0].rate_deg_per_s', '0', '> 0 [deg/s]'], id='zero rate'),
        pytest.param('moves: [{gimbal: outer, angle_deg: 180, rate_deg_per_s: 6, rest_s: -1}]',
                     ['moves[0].rest_s', '-1', '>= 0 [s]'], id='negative rest'),
        pytest.param('moves: [{gimbal: outer, angle_deg: 180, rate_deg_per_s: 6, rest_s: 30,'
                     ' acceleration_deg_per_s2: 0}]',
                     ['moves[0].acceleration_deg_per_s2', '0', '> 0 [deg/s^2'],
                     id='zero acceleration'),
        pytest.param('moves: [{gimbal: outer, angle_deg: 180, speed: 6, rest_s: 30}]',
                     ['moves[0]', "'speed'", 'allowed', 'rate_deg_per_s'],
                     id='unknown move key'),
        pytest.param(f'moves: [{MOVE}]\nrepeat: 3',
                     ["'repeat'", 'allowed', 'moves'], id='unknown top-level key'),
        pytest.param(f'defaults: {{gimbal: outer}}\nmoves: [{MOVE}]',
                     ['defaults', "'gimbal'", 'allowed', 'rest_s'], id='unknown default key'),
        pytest.param('moves: [{gimbal: outer, angle_deg: half, rate_deg_per_s: 6, rest_s: 30}]',
                     ['moves[0].angle_deg', "'half'", 'allowed: a finite number'],
                     id='non-numeric'),
        pytest.param('moves: [{gimbal: outer, angle_deg: 180, rate_deg_per_s: 6, rest_s: true}]',
                     ['moves[0].rest_s', 'True', 'allowed: a finite number'], id='boolean'),
        pytest.param('moves: [{gimbal: outer, angle_deg: .nan, rate_deg_per_s: 6, rest_s: 30}]',
                     ['moves[0].angle_deg', 'nan', 'finite'], id='not finite'),
        pytest.param('moves: [{gimbal: outer, angle_deg: 180, rest_s: 30}]',
                     ['moves[0].rate_deg_per_s', 'missing', 'defaults'], id='missing key'),
        pytest.param('moves: []', ['moves', '[]', 'non-empty list'], id='no moves'),
        pytest.param('moves: {gimbal: outer}', ['moves', 'non-empty list'],
                     id='moves not a list'),
        pytest.param('moves: [outer]', ['moves[0]', "'outer'", 'expected a mapping'],
                     id='move not a mapping'),
        pytest.param('- outer\n- inner', ['expected a mapping', "['outer', 'inner']"],
                     id='document not a mapping'),
        pytest.param('name: 7\nmoves: []', ['name = 7', 'non-empty string'], id='bad name'),
        pytest.param('moves: [{gimbal: outer', ['not valid YAML'], id='bad YAML'),
    ],
)
def test_validation_messages(text: str, fragments: list[str]) -> None:
    with pytest.raises(SchemeError) as info:
        scheme_from_yaml(text, source='my.yaml')
    message = str(info.value)
    assert message.startswith('my.yaml'), message
    for fragment in fragments:
        assert fragment in message, f'{fragment!r} not in {message!r}'


def test_mapping_accepts_what_yaml_gives() -> None:
    doc = {'moves': [{'gimbal': 'inner', 'angle_deg': 90, 'rate_deg_per_s': 9, 'rest_s': 1}]}
    scheme = scheme_from_mapping(doc, source='inline')
    assert scheme.name == 'inline'
    assert scheme.moves[0].turn_duration == pytest.approx(10.0, rel=ROUND_OFF)
