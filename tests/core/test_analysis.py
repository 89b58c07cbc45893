"""Tests of rins_core.analysis: the error-modulation tables of docs/design.md section 5.3."""

import math

import numpy as np
import pytest
from scipy.integrate import quad_vec

from rins_core.analysis import (
    ERROR_KINDS,
    AnalysisError,
    analyze_scheme,
    step_attitude_increments,
    unit_error_matrix,
)
from rins_core.rotation import dcm_from_rotvec, rotvec_from_dcm, skew
from rins_core.schedule import BUILTIN_SCHEMES, Scheme, builtin_scheme, scheme_from_yaml
from rins_core.turntable import (
    C_p_b,
    Turntable,
    TurntableError,
    compile_scheme,
    gimbal_state,
    mounting_matrix,
)

PI = math.pi
MOUNTS = ('traditional', 'body_diagonal')
# The quadrature error is ~1e-39 (see analysis._MAX_PANEL_SWEEP); what is left is round-off
# of sums of O(10) terms of size O(pi): a few 1e-15. 1e-12 is the design's reference accuracy.
REF = 1e-12

# The paper's base axes of zha16's first eight turns; the last eight are reversed.
_AXES = [(0, 0, 1), (-1, 0, 0), (1, 0, 0), (0, 0, -1), (-1, 0, 0), (0, 0, 1), (0, 0, -1),
         (1, 0, 0)]
ZHA16_AXES_B = np.array(_AXES + [tuple(-c for c in a) for a in _AXES], dtype=np.float64)


def _odd_scheme() -> Scheme:
    return scheme_from_yaml(
        'name: odd\n'
        'defaults: {rate_deg_per_s: 7.5, rest_s: 11}\n'
        'moves:\n'
        '  - {gimbal: inner, angle_deg: 37}\n'
        '  - {gimbal: outer, angle_deg: -250, rate_deg_per_s: 20}\n'
        '  - {gimbal: inner, angle_deg: 400, rest_s: 0}\n'
        '  - {gimbal: outer, angle_deg: 12.5}\n'
    )


def _accelerated(scheme: Scheme, acceleration_deg_per_s2: float) -> Scheme:
    doc = {
        'name': scheme.name + '_acc',
        'moves': [{'gimbal': m.gimbal, 'angle_deg': math.degrees(m.angle),
                   'rate_deg_per_s': math.degrees(m.rate), 'rest_s': m.rest,
                   'acceleration_deg_per_s2': acceleration_deg_per_s2} for m in scheme.moves],
    }
    return scheme_from_yaml(repr(doc).replace("'", '"'))


# the design document's reference entries ---------------------------------------------

@pytest.mark.parametrize('mount', MOUNTS)
def test_scale_factor_after_step_2(mount: str) -> None:
    table = analyze_scheme(builtin_scheme('zha16'), mount, 'scale_factor')
    np.testing.assert_allclose(table.steps[1].attitude_error_enu, [-PI, 0.0, PI], atol=REF)
    assert table.steps[1].step == 2


def test_installation_body_diagonal_after_step_1() -> None:
    table = analyze_scheme(builtin_scheme('zha16'), 'body_diagonal', 'installation')
    expected = [0.0, 4 * math.sqrt(2) / 3, 5 * PI / 3]
    np.testing.assert_allclose(table.steps[0].attitude_error_enu, expected, atol=REF)


@pytest.mark.parametrize('name', sorted(BUILTIN_SCHEMES))
def test_scale_factor_tables_identical_for_both_mountings(name: str) -> None:
    # C_m_p K C_m_p^T = k I for any rotation C_m_p, so the mounting cannot matter.
    scheme = builtin_scheme(name)
    a, b = (analyze_scheme(scheme, m, 'scale_factor') for m in MOUNTS)
    np.testing.assert_allclose(a.attitude, b.attitude, atol=REF)
    np.testing.assert_allclose(a.velocity, b.velocity, atol=REF)


def test_installation_means() -> None:
    scheme = builtin_scheme('zha16')
    body = analyze_scheme(scheme, 'body_diagonal', 'installation')
    trad = analyze_scheme(scheme, 'traditional', 'installation')
    np.testing.assert_allclose(body.mean_attitude_error_enu, 0.0, atol=REF)
    # Traditional: only North averages out (the means are -1 and +1 rad per unit k).
    assert abs(trad.mean_attitude_error_enu[1]) <= REF
    np.testing.assert_allclose(trad.mean_attitude_error_enu, [-1.0, 0.0, 1.0], atol=REF)


# Closed forms ---------------------------------------------------------------------------------

def test_traditional_scale_factor_steps_are_pi_about_the_papers_axes() -> None:
    # With K = I and C_m_p = I the rate is w_bp_b itself: each step adds pi k about its axis.
    increments = step_attitude_increments(builtin_scheme('zha16'), 'traditional',
                                          error_matrix=np.eye(3))
    np.testing.assert_allclose(increments, PI * ZHA16_AXES_B, atol=REF)


def _closed_form_increments(scheme: Scheme, C_m_p: np.ndarray, E: np.ndarray,
                            bias_m: np.ndarray) -> np.ndarray:
    """
    Per-step increments of an ideal scheme by Rodrigues' formula, independent of quadrature.

    A move turns p about a fixed unit axis u (in b) by theta at the constant rate w, so
    C_p_b(s) = R(u, s) C0 and the integral of R(u, s) over s in [0, theta] is
    G = sin(theta) I + (1 - cos(theta)) [u x] + (theta - sin(theta)) u u^T. The error rate
    C_p_b M_p w_bp_p = R(u, s) (C0 M_p C0^T) u w integrates to G N u; a bias gives
    G C0 b_p / w during the turn and C_end b_p times the rest.
    """
    M_p = C_m_p @ E @ C_m_p.T
    b_p = C_m_p @ bias_m
    alpha = beta = 0.0
    out = []
    for move in scheme.moves:
        C0 = C_p_b(alpha, beta)
        u = np.array([0.0, 0.0, 1.0]) if move.gimbal == 'outer' else C0[:, 0]
        theta = move.angle
        G = (math.sin(theta) * np.eye(3) + (1 - math.cos(theta)) * skew(u)
             + (theta - math.sin(theta)) * np.outer(u, u))
        w = math.copysign(move.rate, theta)
        increment = G @ (C0 @ M_p @ C0.T) @ u + G @ C0 @ b_p / w
        if move.gimbal == 'outer':
            alpha += theta
        else:
            beta += theta
        increment += move.rest * C_p_b(alpha, beta) @ b_p
        out.append(increment)
    return np.array(out)


@pytest.mark.parametrize('name', ['zha16', 'single_axis_continuous', 'single_axis_4pos', 'odd'])
@pytest.mark.parametrize('mount', MOUNTS)
def test_increments_match_closed_form(name: str, mount: str) -> None:
    scheme = _odd_scheme() if name == 'odd' else builtin_scheme(name)
    C = mounting_matrix(mount)
    rng = np.random.default_rng(3)
    E = rng.normal(size=(3, 3))
    bias = rng.normal(size=3)
    actual = step_attitude_increments(scheme, C, error_matrix=E, bias_m=bias)
    expected = _closed_form_increments(scheme, C, E, bias)
    # Bias increments reach ~1e2 (seconds of rest): relative round-off of a few 1e-15.
    np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=REF)


def test_accelerated_profile_matches_adaptive_quadrature() -> None:
    # Trapezoidal and triangular moves (quadratic angles), checked against scipy's adaptive
    # quad_vec on the Turntable's own kinematics, split at the profile's breakpoints.
    scheme = _accelerated(_odd_scheme(), 1.5)
    C = mounting_matrix('body_diagonal')
    E = unit_error_matrix('installation') + 0.3 * np.eye(3)
    bias = np.array([0.2, -0.1, 0.05])
    turntable = Turntable(scheme)
    profile = turntable.profile
    ends = np.append(profile.start[1:], profile.period)

    def rate_n(t: float) -> np.ndarray:
        w = turntable.w_bp_p(np.array(t))
        result: np.ndarray = turntable.C_p_b(np.array(t)) @ (C @ E @ C.T @ w + C @ bias)
        return result

    expected = np.zeros((len(scheme.moves), 3))
    for k, (a, b) in enumerate(zip(profile.start, ends, strict=True)):
        value, _ = quad_vec(rate_n, a, b, epsabs=1e-14, epsrel=1e-13)
        expected[profile.step[k] - 1] += value
    actual = step_attitude_increments(scheme, C, error_matrix=E, bias_m=bias)
    # quad_vec's requested accuracy, summed over a few segments per step.
    np.testing.assert_allclose(actual, expected, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize('error', ['scale_factor', 'installation'])
@pytest.mark.parametrize('mount', MOUNTS)
def test_rate_proportional_errors_ignore_the_rate_profile(error: str, mount: str) -> None:
    # For a turn about a fixed axis the integral depends only on the angle turned, not on
    # how fast: accelerating changes nothing but the bias table.
    scheme = builtin_scheme('zha16')
    ideal = analyze_scheme(scheme, mount, error)  # type: ignore[arg-type]
    smooth = analyze_scheme(_accelerated(scheme, 0.8), mount, error)  # type: ignore[arg-type]
    np.testing.assert_allclose(smooth.attitude, ideal.attitude, atol=REF)


# Sign convention, from the definition --------------------------------------------------------

@pytest.mark.parametrize('error', ERROR_KINDS)
@pytest.mark.parametrize('mount', MOUNTS)
def test_sign_follows_computed_equals_one_plus_phi_times_true(error: str, mount: str) -> None:
    """
    Integrate the computed attitude with the erroneous gyro output exactly, step by step.

    During a move at constant rate w_im_m is constant in m, so the computed attitude advances
    by exp([(I + E) w_m T x]) (or exp([(w_m + b) T x]) for a bias); the truth by
    exp([w_m T x]). With C_computed = (I + [phi x]) C_true, phi = rotvec(C_comp C_true^T)
    to first order in k.
    """
    scheme = builtin_scheme('zha16')
    C_m_p = mounting_matrix(mount)
    k = 1e-7 if error != 'bias' else 1e-8  # rad or rad/s
    E = k * unit_error_matrix(error)  # type: ignore[arg-type]
    b_m = k * np.ones(3) if error == 'bias' else np.zeros(3)
    table = analyze_scheme(scheme, C_m_p, error)  # type: ignore[arg-type]
    turntable = Turntable(scheme)
    # Per unit k: the neglected second order is ~ k |phi|^2, the round-off of 16 products of
    # rotations ~ 1e-14 rad / k; a sign error would be off by 2 |phi| ~ 1 to 300.
    tol = 10 * (k * float(np.max(np.abs(table.attitude))) ** 2 + 1e-14 / k)
    C_true = C_comp = C_m_p  # C_m_n at t = 0, with C_b_n = I and C_p_b = I
    t = 0.0
    for j, move in enumerate(scheme.moves):
        T = move.turn_duration
        w_m = C_m_p.T @ turntable.w_bp_p(np.array(t + 0.5 * T))
        C_true = C_true @ dcm_from_rotvec(w_m * T)
        C_comp = C_comp @ dcm_from_rotvec(((np.eye(3) + E) @ w_m + b_m) * T)
        C_comp = C_comp @ dcm_from_rotvec(b_m * move.rest)
        t += move.duration
        np.testing.assert_allclose(C_true, turntable.C_p_b(np.array(t - 1.0)) @ C_m_p,
                                   atol=REF)
        phi = rotvec_from_dcm(C_comp @ C_true.T) / k
        np.testing.assert_allclose(phi, table.steps[j].attitude_error_enu, atol=tol,
                                   err_msg=f'step {j + 1}')


# Velocity and means ---------------------------------------------------------------------------

@pytest.mark.parametrize('error', ERROR_KINDS)
def test_velocity_and_means(error: str) -> None:
    table = analyze_scheme(builtin_scheme('zha16'), 'body_diagonal', error)  # type: ignore[arg-type]
    phi = table.attitude
    assert phi.shape == (16, 3) and table.velocity.shape == (16, 2)
    assert [s.step for s in table.steps] == list(range(1, 17))
    running_e = running_n = 0.0
    for j, step in enumerate(table.steps):
        running_e -= phi[j, 1]
        running_n += phi[j, 0]
        np.testing.assert_allclose(step.velocity_error_en, [running_e, running_n], atol=REF)
    np.testing.assert_allclose(table.mean_attitude_error_enu, phi.mean(axis=0), atol=REF)
    np.testing.assert_allclose(table.mean_velocity_error_en, table.velocity.mean(axis=0),
                               atol=REF)
    assert table.scheme == 'zha16' and table.error == error


def test_full_cycle_returns_rate_errors_to_zero() -> None:
    # zha16 returns every gimbal to zero, and rate-proportional errors cancel over a cycle.
    for mount in MOUNTS:
        for error in ('scale_factor', 'installation'):
            table = analyze_scheme(builtin_scheme('zha16'), mount, error)  # type: ignore[arg-type]
            np.testing.assert_allclose(table.steps[-1].attitude_error_enu, 0.0, atol=REF)


def test_bias_step_1_traditional_closed_form() -> None:
    # Turn 0 -> pi about z in 30 s, then 30 s at pi: [-60/pi - 30, 60/pi - 30, 60] s.
    table = analyze_scheme(builtin_scheme('zha16'), 'traditional', 'bias')
    np.testing.assert_allclose(table.steps[0].attitude_error_enu,
                               [-60 / PI - 30, 60 / PI - 30, 60.0], atol=REF * 100)


# Input validation ---------------------------------------------------------------------------

def test_bad_error_kind() -> None:
    with pytest.raises(AnalysisError, match=r"error = 'drift'.*scale_factor, installation, bias"):
        analyze_scheme(builtin_scheme('zha16'), 'traditional', 'drift')  # type: ignore[arg-type]


def test_bad_mounting() -> None:
    with pytest.raises(TurntableError, match='reflection'):
        analyze_scheme(builtin_scheme('zha16'), np.diag([1.0, 1.0, -1.0]), 'bias')


def test_bad_error_matrix_and_bias() -> None:
    scheme = builtin_scheme('zha8')
    with pytest.raises(AnalysisError, match='error_matrix'):
        step_attitude_increments(scheme, 'traditional', error_matrix=np.eye(2))
    with pytest.raises(AnalysisError, match='bias_m'):
        step_attitude_increments(scheme, 'traditional', bias_m=[1.0, float('inf'), 0.0])


def test_profile_segments_cover_each_step_once() -> None:
    # Sanity of the split at breakpoints: per step, the segments tile the step's duration.
    scheme = _accelerated(builtin_scheme('zha16'), 2.0)
    profile = compile_scheme(scheme)
    ends = np.append(profile.start[1:], profile.period)
    for j, move in enumerate(scheme.moves, start=1):
        mask = profile.step == j
        assert np.sum(ends[mask] - profile.start[mask]) == pytest.approx(move.duration,
                                                                         rel=1e-12)
    s = gimbal_state(profile, profile.start)
    assert np.array_equal(s.step, profile.step)
