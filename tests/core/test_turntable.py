"""Tests of rins_core.turntable: profiles, gimbal kinematics, mounting and encoders."""

import math

import numpy as np
import pytest

from rins_core.rotation import dcm_from_euler, dcm_from_rotvec, rx, rz, skew, vee
from rins_core.schedule import BUILTIN_SCHEMES, Move, Scheme, builtin_scheme, scheme_from_yaml
from rins_core.turntable import (
    BODY_DIAGONAL_C_M_P,
    C_p_b,
    Turntable,
    TurntableError,
    TurntableImperfections,
    compile_scheme,
    gimbal_rates,
    gimbal_state,
    mounting_matrix,
    w_bp_p,
)
from rins_core.units import DEG

# Angles are products and sums of a few doubles of size <= 2 pi: a few ulps of 2 pi.
ROUND_OFF = 1e-12
RATE = 6.0 * DEG
SAMPLE_RATE_HZ = 100

# docs/design.md 2.3, zha16 in gimbal angles (deg): (alpha, beta) at the start and end of each
# step's turn.
ZHA16_START_END = [
    ((0, 0), (180, 0)), ((180, 0), (180, 180)), ((180, 180), (180, 0)), ((180, 0), (0, 0)),
    ((0, 0), (0, -180)), ((0, -180), (180, -180)), ((180, -180), (0, -180)),
    ((0, -180), (0, 0)),
    ((0, 0), (-180, 0)), ((-180, 0), (-180, -180)), ((-180, -180), (-180, 0)),
    ((-180, 0), (0, 0)), ((0, 0), (0, 180)), ((0, 180), (-180, 180)),
    ((-180, 180), (0, 180)), ((0, 180), (0, 0)),
]
# The paper's words: the first eight steps turn about the base's +Z, -X, +X, -Z, -X, +Z, -Z,
# +X, the last eight in the opposite directions.
_FIRST_EIGHT_AXES_B = [(0, 0, 1), (-1, 0, 0), (1, 0, 0), (0, 0, -1), (-1, 0, 0), (0, 0, 1),
                       (0, 0, -1), (1, 0, 0)]
ZHA16_AXES_B = np.array(_FIRST_EIGHT_AXES_B + [tuple(-c for c in a) for a in _FIRST_EIGHT_AXES_B],
                        dtype=np.float64)


def _accelerated_scheme() -> Scheme:
    # A trapezoidal 180-deg turn (3 s ramps), a triangular 8-deg turn (peak 4 deg/s), a
    # reversal of the inner gimbal and an odd angle, with and without rests.
    return scheme_from_yaml(
        'name: accelerated\n'
        'defaults: {rate_deg_per_s: 6, rest_s: 2, acceleration_deg_per_s2: 2}\n'
        'moves:\n'
        '  - {gimbal: outer, angle_deg: 180}\n'
        '  - {gimbal: inner, angle_deg: -8}\n'
        '  - {gimbal: inner, angle_deg: 128, rest_s: 0}\n'
        '  - {gimbal: outer, angle_deg: -37.5, acceleration_deg_per_s2: 0.7}\n'
    )


@pytest.mark.parametrize('name', [*sorted(BUILTIN_SCHEMES), 'accelerated'])
def test_compiled_rates_are_the_profile_formula_bit_for_bit(name: str) -> None:
    # The rate of the segment the time falls in, as numpy indexing evaluates it: at every
    # 100 Hz tick of several cycles (each segment start a tick), at the starts themselves, a
    # cycle later, before 0 and at NaN. The batch run's rate steps depend on every bit.
    scheme = _accelerated_scheme() if name == 'accelerated' else builtin_scheme(name)
    profile = compile_scheme(scheme)
    rng = np.random.default_rng(3)
    t = np.concatenate([np.arange(int(3.5 * profile.period * 100) + 1) / 100.0, profile.start,
                        profile.start + 5.0 * profile.period,
                        rng.uniform(-2.0 * profile.period, 40.0 * profile.period, 5000),
                        [-0.0, np.nan]])
    cycle = np.floor(t / profile.period)
    tau = t - cycle * profile.period
    k = np.clip(np.searchsorted(profile.start, tau, side='right') - 1, 0,
                len(profile.start) - 1)
    dt = tau - profile.start[k]
    alpha_rate, beta_rate = gimbal_rates(profile, t)
    assert np.array_equal(alpha_rate, profile.outer_rate0[k] + profile.outer_acc[k] * dt,
                          equal_nan=True)
    assert np.array_equal(beta_rate, profile.inner_rate0[k] + profile.inner_acc[k] * dt,
                          equal_nan=True)
    # Into the columns of one array, as the batch run asks.
    both = np.empty((t.shape[0], 2))
    gimbal_rates(profile, t, out=(both[:, 0], both[:, 1]))
    assert np.array_equal(both, np.stack([alpha_rate, beta_rate], axis=1), equal_nan=True)
    # Any shape, a number for a number.
    assert gimbal_rates(profile, t[:6].reshape(2, 3))[0].shape == (2, 3)
    assert np.ndim(gimbal_rates(profile, 1.5)[1]) == 0


# Kinematics of zha16 ------------------------------------------------------------------------

def test_zha16_gimbal_angles_follow_designs_table() -> None:
    profile = compile_scheme(builtin_scheme('zha16'))
    for index, (start, end) in enumerate(ZHA16_START_END):
        t0 = 60.0 * index
        s = gimbal_state(profile, np.array([t0, t0 + 15.0, t0 + 30.0, t0 + 45.0]))
        assert np.all(s.step == index + 1)
        assert [s.alpha[0], s.beta[0]] == pytest.approx(np.multiply(start, DEG), abs=ROUND_OFF)
        # Half way through the turn the moving gimbal is half way, at 6 deg/s.
        assert [s.alpha[1], s.beta[1]] == pytest.approx(
            np.multiply(np.add(start, end), 0.5 * DEG), abs=ROUND_OFF)
        moving = np.abs([s.alpha_rate[1], s.beta_rate[1]])
        assert sorted(moving) == pytest.approx([0.0, RATE], rel=ROUND_OFF)
        # End of the turn and the rest: at the end angles, standing still.
        for i in (2, 3):
            assert [s.alpha[i], s.beta[i]] == pytest.approx(np.multiply(end, DEG),
                                                            abs=ROUND_OFF)
            assert s.alpha_rate[i] == 0.0 and s.beta_rate[i] == 0.0


def test_zha16_turns_about_the_papers_base_axes() -> None:
    turntable = Turntable(builtin_scheme('zha16'))
    t_mid = 60.0 * np.arange(16) + 15.0
    w_bp_b = np.einsum('nij,nj->ni', turntable.C_p_b(t_mid), turntable.w_bp_p(t_mid))
    np.testing.assert_allclose(w_bp_b / RATE, ZHA16_AXES_B, atol=ROUND_OFF)


def test_step_2_matrix_of_design() -> None:
    turntable = Turntable(builtin_scheme('zha16'))
    # Step 2 turns from t = 60 s to 90 s; wt is the inner angle turned since its start.
    wt = np.array([0.0, 1e-3, 0.7, 7.5, 15.0, 22.25, 29.999]) * RATE
    c, s = np.cos(wt), np.sin(wt)
    zero, one = np.zeros_like(wt), np.ones_like(wt)
    design = np.stack([np.stack([-one, zero, zero], -1), np.stack([zero, -c, s], -1),
                       np.stack([zero, s, c], -1)], -2)
    actual = turntable.C_p_b(60.0 + wt / RATE)
    np.testing.assert_allclose(actual, design, atol=ROUND_OFF)
    # the design document's printed matrix is Rz(pi) @ Rx(+wt); the opposite inner-angle sign would
    # put -sin where docs/design.md has +sin, so the check does pin the convention.
    np.testing.assert_allclose(rz(math.pi) @ rx(wt), design, atol=ROUND_OFF)
    assert not np.allclose(rz(math.pi) @ rx(-wt[1:]), design[1:], atol=1e-6)


# Ideal profiles on sample ticks ---------------------------------------------------------------

@pytest.mark.parametrize('name', sorted(BUILTIN_SCHEMES))
def test_ideal_breakpoints_are_whole_samples(name: str) -> None:
    profile = compile_scheme(builtin_scheme(name))
    samples = profile.start * SAMPLE_RATE_HZ
    # Exact: a breakpoint off a tick by even one ulp lies inside a sample interval.
    assert np.array_equal(samples, np.round(samples))
    assert profile.period * SAMPLE_RATE_HZ == round(profile.period * SAMPLE_RATE_HZ)
    # Ticks computed as k / rate are the doubles nearest k / 100; inside every interval
    # (just after a tick, its middle, just before the next tick) the rate is the tick's.
    k = np.arange(round(profile.period * SAMPLE_RATE_HZ) * 2)  # two cycles
    ticks = k / SAMPLE_RATE_HZ
    at_tick = gimbal_state(profile, ticks)
    for fraction in (1e-9, 0.5, 1 - 1e-9):
        inside = gimbal_state(profile, (k + fraction) / SAMPLE_RATE_HZ)
        assert np.array_equal(inside.alpha_rate, at_tick.alpha_rate), fraction
        assert np.array_equal(inside.beta_rate, at_tick.beta_rate), fraction
        assert np.array_equal(inside.step, at_tick.step), fraction


def test_rate_changes_at_the_tick_itself() -> None:
    # Right-continuous: at t = 30 s exactly zha16's first turn has ended.
    profile = compile_scheme(builtin_scheme('zha16'))
    s = gimbal_state(profile, np.array([3000 / SAMPLE_RATE_HZ, 2999 / SAMPLE_RATE_HZ]))
    assert s.alpha_rate.tolist() == [0.0, RATE]


# Trapezoidal acceleration ---------------------------------------------------------------------

def test_trapezoid_is_continuous_bounded_and_reaches_target() -> None:
    scheme = _accelerated_scheme()
    profile = compile_scheme(scheme)
    dt = 1e-3
    t = np.arange(0.0, profile.period, dt)
    s = gimbal_state(profile, t)
    acc_max = max(m.acceleration or 0.0 for m in scheme.moves)
    for angle, rate in ((s.alpha, s.alpha_rate), (s.beta, s.beta_rate)):
        # Between samples dt apart the angle moves at most rate * dt, the rate at most
        # acc * dt: no jumps (round-off adds a few ulps of 2 pi).
        assert np.max(np.abs(np.diff(angle))) <= RATE * dt + ROUND_OFF
        assert np.max(np.abs(np.diff(rate))) <= acc_max * dt * (1 + 1e-9)
        assert np.max(np.abs(rate)) <= RATE * (1 + 1e-12)
    # Exact continuity at every breakpoint: left limit of segment k equals segment k+1.
    ends = np.append(profile.start[1:], profile.period)
    d = ends - profile.start
    for angle0, rate0, acc in ((profile.outer0, profile.outer_rate0, profile.outer_acc),
                               (profile.inner0, profile.inner_rate0, profile.inner_acc)):
        left_angle = angle0 + d * (rate0 + 0.5 * acc * d)
        left_rate = rate0 + acc * d
        np.testing.assert_allclose(left_angle[:-1], angle0[1:], atol=ROUND_OFF)
        np.testing.assert_allclose(left_rate[:-1], rate0[1:], atol=ROUND_OFF)
        np.testing.assert_allclose(left_rate[-1], 0.0, atol=ROUND_OFF)
    # Each move ends at its target angle, after its turn_duration.
    t_end = np.cumsum([0.0] + [m.duration for m in scheme.moves])[:-1] + [
        m.turn_duration for m in scheme.moves]
    s_end = gimbal_state(profile, t_end)
    targets = {'outer': 0.0, 'inner': 0.0}
    for move, alpha, beta in zip(scheme.moves, s_end.alpha, s_end.beta, strict=True):
        targets[move.gimbal] += move.angle
        assert [alpha, beta] == pytest.approx([targets['outer'], targets['inner']],
                                              abs=ROUND_OFF)


def test_short_move_is_triangular() -> None:
    move = Move(gimbal='inner', angle=-8 * DEG, rate=RATE, rest=1.0, acceleration=2 * DEG)
    profile = compile_scheme(Scheme(name='short', moves=(move,)))
    # Two ramps and the rest, no cruise segment.
    assert len(profile.start) == 3
    np.testing.assert_allclose(profile.start, [0.0, 2.0, 4.0], atol=ROUND_OFF)
    t = np.linspace(0.0, 4.0, 4001)
    s = gimbal_state(profile, t)
    # Peak sqrt(8 * 2) = 4 deg/s at the half-way time 2 s, below the 6 deg/s cruise rate.
    assert np.min(s.beta_rate) == pytest.approx(-4 * DEG, rel=1e-12)
    assert t[np.argmin(s.beta_rate)] == pytest.approx(2.0, abs=1e-12)
    assert s.beta[-1] == pytest.approx(-8 * DEG, abs=ROUND_OFF)
    assert np.all(s.alpha == 0.0)


@pytest.mark.parametrize('name', ['zha16', 'single_axis_continuous', 'single_axis_4pos'])
def test_periodic_with_net_angle(name: str) -> None:
    scheme = builtin_scheme(name)
    profile = compile_scheme(scheme)
    t = np.linspace(0.0, profile.period, 997, endpoint=False)
    base = gimbal_state(profile, t)
    for cycle in (1, 5, 4320):  # 4320 cycles of single_axis_continuous = 72 h
        later = gimbal_state(profile, t + cycle * profile.period)
        # The time into the cycle is good to a few ulps of the absolute time (times the
        # rate), the angle to a few ulps of the net angle added.
        t_abs = (cycle + 1) * profile.period
        tol = (4 * math.ulp(t_abs) * RATE + 4 * math.ulp(cycle * 2 * math.pi)) + ROUND_OFF
        np.testing.assert_allclose(later.alpha - cycle * scheme.net_angle('outer'),
                                   base.alpha, atol=tol)
        np.testing.assert_allclose(later.beta - cycle * scheme.net_angle('inner'),
                                   base.beta, atol=tol)
        assert np.array_equal(later.step, base.step)
        assert np.all(later.cycle == cycle)
    if name == 'single_axis_continuous':
        assert scheme.net_angle('outer') == pytest.approx(2 * math.pi, rel=ROUND_OFF)
        end = gimbal_state(profile, np.array([profile.period, 3 * profile.period]))
        assert end.alpha.tolist() == pytest.approx([2 * math.pi, 6 * math.pi], rel=ROUND_OFF)


# Gimbal kinematics --------------------------------------------------------------------------

def _smooth_angles(t: np.ndarray) -> tuple[np.ndarray, ...]:
    alpha = 0.4 + 1.3 * np.sin(0.7 * t) + 0.2 * t
    beta = -0.9 + 2.1 * np.cos(0.45 * t)
    alpha_rate = 1.3 * 0.7 * np.cos(0.7 * t) + 0.2
    beta_rate = -2.1 * 0.45 * np.sin(0.45 * t)
    return alpha, beta, alpha_rate, beta_rate


@pytest.mark.parametrize('delta', [0.0, 2e-4, 0.3])
def test_w_bp_p_matches_finite_differences(delta: float) -> None:
    t = np.linspace(0.0, 20.0, 41)
    h = 1e-5
    alpha, beta, alpha_rate, beta_rate = _smooth_angles(t)
    C = C_p_b(alpha, beta, nonorthogonality=delta)
    C_plus = C_p_b(*_smooth_angles(t + h)[:2], nonorthogonality=delta)
    C_minus = C_p_b(*_smooth_angles(t - h)[:2], nonorthogonality=delta)
    # dC_p_b/dt = C_p_b [w_bp_p x], so w_bp_p = vee(C_p_b^T dC_p_b/dt).
    dC = (C_plus - C_minus) / (2 * h)
    w_fd = vee(np.swapaxes(C, -1, -2) @ dC)
    w = w_bp_p(beta, alpha_rate, beta_rate, nonorthogonality=delta)
    # Central differences: truncation h^2 |C'''| / 6 ~ 1e-10, round-off 1e-16 / h ~ 1e-11.
    np.testing.assert_allclose(w_fd, w, atol=1e-8)
    np.testing.assert_allclose(C @ skew(w), dC, atol=1e-8)


def test_nonorthogonality_tilts_the_inner_axis_towards_z() -> None:
    delta = 1e-3
    # The inner axis in b is C_p_b's first column; at alpha = 0 it is Ry(-delta) x.
    axis_b = C_p_b(0.0, 0.7, nonorthogonality=delta)[:, 0]
    np.testing.assert_allclose(axis_b, [math.cos(delta), 0.0, math.sin(delta)], atol=ROUND_OFF)


def test_turntable_w_bp_p_on_accelerated_profile() -> None:
    turntable = Turntable(_accelerated_scheme(),
                          TurntableImperfections(nonorthogonality=5e-4))
    # Inside segments (away from breakpoints, where the rate has kinks).
    t = np.array([0.7, 1.9, 15.0, 31.4, 36.1, 37.5, 60.0, 80.2])
    h = 1e-5
    C = turntable.C_p_b(t)
    dC = (turntable.C_p_b(t + h) - turntable.C_p_b(t - h)) / (2 * h)
    # Same finite-difference accuracy as above.
    np.testing.assert_allclose(C @ skew(turntable.w_bp_p(t)), dC, atol=1e-8)


# Mounting -------------------------------------------------------------------------------------

def test_traditional_mounting_is_identity() -> None:
    assert np.array_equal(mounting_matrix('traditional'), np.eye(3))


def test_body_diagonal_mounting() -> None:
    C = mounting_matrix('body_diagonal')
    np.testing.assert_allclose(C, BODY_DIAGONAL_C_M_P, atol=0.0)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=ROUND_OFF)
    assert np.linalg.det(C) == pytest.approx(1.0, abs=ROUND_OFF)
    # Row 0 is p's x axis (the inner gimbal axis) in m: the body diagonal [1, 1, -1]/sqrt(3),
    # whose line makes arccos(1/sqrt(3)) = 54.7356 deg with every sensitive axis.
    np.testing.assert_allclose(C[0], np.array([1.0, 1.0, -1.0]) / math.sqrt(3), atol=ROUND_OFF)
    angles_deg = np.degrees(np.arccos(np.abs(C[0])))
    np.testing.assert_allclose(angles_deg, 54.7356, atol=5e-5)  # 4 decimals given


def test_user_mounting_matrix_and_euler_triple() -> None:
    R = dcm_from_rotvec([0.1, -0.2, 0.3])
    np.testing.assert_array_equal(mounting_matrix(R.tolist()), R)
    np.testing.assert_array_equal(mounting_matrix(R.ravel()), R)
    euler = mounting_matrix([30.0, 10.0, -5.0])
    np.testing.assert_allclose(euler, dcm_from_euler(30 * DEG, 10 * DEG, -5 * DEG),
                               atol=0.0)


@pytest.mark.parametrize(
    ('spec', 'fragments'),
    [
        ('diagonal', ["mount = 'diagonal'", 'traditional, body_diagonal']),
        ([[1, 0, 0], [0, 1, 0], [0, 0, 1.001]], ['not orthonormal', 'allowed <=']),
        ([[1, 0, 0], [0, 1, 0], [0, 0, -1]], ['determinant -1', 'reflection', 'rotation']),
        ([1, 2], ['expected a name, 3 Euler angles']),
        ([['a', 'b', 'c']] * 3, ['not numeric']),
        ([0, float('nan'), 0], ['finite']),
    ],
)
def test_bad_mounting_rejected(spec: object, fragments: list[str]) -> None:
    with pytest.raises(TurntableError) as info:
        mounting_matrix(spec, name='mount')  # type: ignore[arg-type]
    for fragment in fragments:
        assert fragment in str(info.value), str(info.value)


# Encoders -------------------------------------------------------------------------------------

def test_encoder_quantisation() -> None:
    resolution = 2 * math.pi / 2**20
    turntable = Turntable(builtin_scheme('zha16'),
                          TurntableImperfections(encoder_resolution=resolution))
    s = turntable.state(np.linspace(0.0, 960.0, 20001))
    a, b = turntable.encoder_readings(s.alpha, s.beta)
    for reading, true in ((a, s.alpha), (b, s.beta)):
        # Readings are whole counts, within half a count of the truth (plus round-off).
        np.testing.assert_allclose(reading / resolution, np.round(reading / resolution),
                                   atol=1e-9)
        assert np.max(np.abs(reading - true)) <= resolution / 2 * (1 + 1e-9)
    # Exact readings without imperfections.
    ideal = Turntable(builtin_scheme('zha16'))
    a0, b0 = ideal.encoder_readings(s.alpha, s.beta)
    assert np.array_equal(a0, s.alpha) and np.array_equal(b0, s.beta)


def test_encoder_noise_statistics_and_chunking() -> None:
    sigma = 1e-5
    turntable = Turntable(builtin_scheme('zha16'), TurntableImperfections(encoder_noise=sigma))
    n = 200_000
    s = turntable.state(np.linspace(0.0, 1920.0, n))
    a, b = turntable.encoder_readings(s.alpha, s.beta, np.random.default_rng(7))
    for err in (a - s.alpha, b - s.beta):
        # Sample std and mean of n normal draws: relative std error 1/sqrt(2n) = 0.16 %,
        # mean std error sigma/sqrt(n); allow 5 standard errors.
        assert np.std(err) == pytest.approx(sigma, rel=5 / math.sqrt(2 * n))
        assert abs(np.mean(err)) <= 5 * sigma / math.sqrt(n)
    # Outer and inner noise are independent.
    assert abs(np.corrcoef(a - s.alpha, b - s.beta)[0, 1]) <= 5 / math.sqrt(n)
    # Chunked draws from the same seed reproduce one long draw, bit for bit.
    rng = np.random.default_rng(7)
    chunks = [turntable.encoder_readings(s.alpha[i:j], s.beta[i:j], rng)
              for i, j in ((0, 1), (1, 777), (777, 150_000), (150_000, n))]
    assert np.array_equal(np.concatenate([c[0] for c in chunks]), a)
    assert np.array_equal(np.concatenate([c[1] for c in chunks]), b)


def test_encoder_noise_needs_a_generator() -> None:
    turntable = Turntable(builtin_scheme('zha16'), TurntableImperfections(encoder_noise=1e-6))
    with pytest.raises(TurntableError, match='Generator'):
        turntable.encoder_readings(np.zeros(3), np.zeros(3))


@pytest.mark.parametrize('key', ['encoder_resolution', 'encoder_noise', 'nonorthogonality'])
def test_imperfection_validation(key: str) -> None:
    bad = float('nan') if key == 'nonorthogonality' else -1e-6
    with pytest.raises(TurntableError, match=key):
        TurntableImperfections(**{key: bad})
