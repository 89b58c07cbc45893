"""
Tests for rins_core.ins_filter and its kernels: the linear error model against the strapdown
itself (with the turntable turning and the ship swaying), the structured time update against
the dense formula, the Kalman update against closed forms, the measurement Jacobians
against finite differences, and the state layout.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from rins_core import rotation
from rins_core._filter_kernels import (
    NAV_STATES,
    SUM_MOMENT,
    SUMS_SIZE,
    dcm_of,
    interval_sums_kernel,
    pair_increments,
    propagate_kernel,
    sample_increments,
)
from rins_core.compensation import initial_state_from_truth
from rins_core.earth import OMEGA_IE
from rins_core.imu_truth import TruthGenerator
from rins_core.ins_filter import (
    ACCEL,
    DLAT,
    DLON,
    DV,
    DV_E,
    DV_N,
    GYRO,
    INSTALLATION_TERMS,
    PHI,
    ErrorStateFilter,
    FilterError,
    ProcessNoise,
    StateBlock,
    StateLayout,
    bias_block,
    discretise,
    error_dynamics,
    installation_block,
    interval_sums,
    nonorthogonality_block,
    process_noise,
    scale_factor_block,
    sensor_moments,
    velocity_b_measurement,
)
from rins_core.nav_errors import attitude_error
from rins_core.schedule import builtin_scheme
from rins_core.strapdown import (
    Strapdown,
    error_matrix,
    perturbed_state,
    specific_force_increment,
    specific_force_n,
)
from rins_core.trajectory import Scenario
from rins_core.turntable import BODY_DIAGONAL_C_M_P, Turntable
from rins_core.units import ARCSEC, DEG_PER_H, MICRO_G, PPM

RATE_HZ = 100.0
DT = 1.0 / RATE_HZ
INTERVAL = 100  # samples per filter interval (1 s)


def _full_layout():
    return StateLayout([
        bias_block(GYRO, 0.001 * DEG_PER_H), bias_block(ACCEL, 10 * MICRO_G),
        scale_factor_block(GYRO, 5 * PPM), scale_factor_block(ACCEL, 10 * PPM),
        installation_block(GYRO, 5 * ARCSEC), nonorthogonality_block(ACCEL, 10 * ARCSEC)])


def _propagate_linear_and_nonlinear(seconds, x0, *, layout, gyro_E=None, accel_E=None):
    """
    Run the strapdown from a perturbed state with sensor errors in the increments, and the
    linear model x_{j+1} = Phi_j x_j over 1 s intervals from the same errors; return both
    navigation errors (against an error-free strapdown from the truth) every 10 s.
    """
    scenario = Scenario()
    turntable = Turntable(builtin_scheme('zha16'))
    truth = TruthGenerator(scenario, turntable, BODY_DIAGONAL_C_M_P, RATE_HZ)
    n = int(seconds * RATE_HZ)
    inc = truth.increments(0, n)
    true0 = initial_state_from_truth(scenario, C_p_b=turntable.C_p_b(0.0),
                                     C_m_p=BODY_DIAGONAL_C_M_P)
    start = perturbed_state(true0, attitude_error_n=x0[PHI],
                            velocity_error_n=[x0[DV_E], x0[DV_N], 0.0],
                            latitude_error=x0[DLAT], longitude_error=x0[DLON])
    # Sensor errors of the layout's states, applied to the true increments.
    M_g = np.eye(3) + (np.zeros((3, 3)) if gyro_E is None else gyro_E)
    M_a = np.eye(3) + (np.zeros((3, 3)) if accel_E is None else accel_E)
    gyro_bias = x0[layout.index('gyro_bias')]
    accel_bias = x0[layout.index('accel_bias')]
    dtheta = inc.dtheta_m @ M_g.T + gyro_bias * DT
    dv = inc.dv_m @ M_a.T + accel_bias * DT
    nav = Strapdown(initial=start, rate_hz=RATE_HZ)
    ref = Strapdown(initial=true0, rate_hz=RATE_HZ)
    x = np.array(x0)
    q_last = nav.q_m_n
    linear, actual = [], []
    for j in range(n // INTERVAL):
        s = slice(j * INTERVAL, (j + 1) * INTERVAL)
        before = nav.state
        out = nav.run(dtheta[s], dv[s], output_every=1)
        ref.run(inc.dtheta_m[s], inc.dv_m[s], output_every=INTERVAL)
        sums = interval_sums(np.concatenate([q_last[None], out.q_m_n]), dtheta[s], dv[s], DT)
        q_last = out.q_m_n[-1]
        A = error_dynamics(layout, sums, latitude=before.latitude, height=0.0,
                           v_n=before.v_n)
        Phi, _ = discretise(A, np.zeros_like(A), 1.0, B=sensor_moments(layout, sums),
                            nav_size=layout.nav_size)
        x = Phi @ x
        if (j + 1) % 10 == 0:
            a, r = nav.state, ref.state
            actual.append(np.concatenate([attitude_error(a.C_m_n, r.C_m_n),
                                          a.v_n[:2] - r.v_n[:2],
                                          [a.latitude - r.latitude, a.longitude - r.longitude]]))
            linear.append(x[:NAV_STATES].copy())
    return np.array(linear), np.array(actual)


def test_linear_model_follows_the_strapdown_on_the_turning_swaying_imu():
    # Navigation errors and biases, body-diagonal mounting on zha16 with the Table 4 sway:
    # the IMU turns at 6 deg/s, so the transition must follow C_m_n inside each interval.
    layout = StateLayout([bias_block(GYRO, 1.0), bias_block(ACCEL, 1.0)])
    x0 = np.zeros(layout.size)
    x0[PHI] = np.array([20.0, -30.0, 200.0]) * ARCSEC
    x0[DV] = [0.01, -0.02]
    x0[DLAT], x0[DLON] = 3e-7, -2e-7
    x0[layout.index('gyro_bias')] = np.array([0.01, -0.02, 0.03]) * DEG_PER_H
    x0[layout.index('accel_bias')] = np.array([30.0, -20.0, 40.0]) * MICRO_G
    linear, actual = _propagate_linear_and_nonlinear(200.0, x0, layout=layout)
    # The dropped terms are second order in the errors: |phi| ~ 1e-3 rad (200 arcsec)
    # times the first-order change, plus the midpoint sums' O(dt^2) error: 1 % of each
    # component's largest value bounds them; a wrong sign or frame gives O(1) differences.
    scale = np.max(np.abs(actual), axis=0)
    assert np.all(np.abs(linear - actual) <= 0.01 * scale), np.max(
        np.abs(linear - actual) / scale, axis=0)


def test_linear_model_of_scale_factor_and_installation_states():
    layout = _full_layout()
    x0 = np.zeros(layout.size)
    E_g = (error_matrix([20 * PPM, -10 * PPM, 15 * PPM], np.array([5, -3, 4, 2, -6, 1])
                        * 10 * ARCSEC) - np.eye(3))
    # The accelerometer non-orthogonality is symmetric (the states k_ij = k_ji).
    k = np.array([8.0, -5.0, 6.0]) * 10 * ARCSEC
    E_a = np.diag([30 * PPM, -20 * PPM, 25 * PPM])
    for value, (i, j) in zip(k, ((0, 1), (0, 2), (1, 2)), strict=True):
        E_a[i, j] = E_a[j, i] = value
    x0[layout.index('gyro_scale')] = np.diagonal(E_g)
    x0[layout.index('gyro_installation')] = [E_g[i, j] for ((i, j),) in INSTALLATION_TERMS]
    x0[layout.index('accel_scale')] = np.diagonal(E_a)
    x0[layout.index('accel_nonorthogonality')] = k
    linear, actual = _propagate_linear_and_nonlinear(120.0, x0, layout=layout,
                                                     gyro_E=E_g, accel_E=E_a)
    # Errors grow from zero through the sensor terms only; the second-order part is the
    # product of those ~1e-4 errors with the first-order change: 1 % as above.
    scale = np.max(np.abs(actual), axis=0)
    assert np.all(scale > 0)
    assert np.all(np.abs(linear - actual) <= 0.01 * scale), np.max(
        np.abs(linear - actual) / scale, axis=0)


@pytest.mark.parametrize('layout', [StateLayout([bias_block(GYRO, 1.0), bias_block(ACCEL, 1.0)]),
                                    _full_layout()], ids=['13 states', '28 states'])
def test_structured_time_update_equals_the_dense_formula(layout):
    rng = np.random.default_rng(7)
    n = layout.size
    A = np.zeros((n, n))
    A[:NAV_STATES] = rng.standard_normal((NAV_STATES, n)) * 0.1
    Q = np.zeros((n, n))
    B = rng.standard_normal((NAV_STATES, NAV_STATES))
    Q[:NAV_STATES, :NAV_STATES] = B @ B.T
    Q[NAV_STATES:, NAV_STATES:] = np.diag(rng.random(n - NAV_STATES))
    L = rng.standard_normal((n, n))
    P = L @ L.T
    # The first moments' columns: any numbers (the kernel reads their sensor columns).
    W = np.zeros((n, n))
    W[:NAV_STATES] = rng.standard_normal((NAV_STATES, n)) * 0.05
    Phi, Qd = discretise(A, Q, 1.0, B=W, nav_size=NAV_STATES)
    expected = Phi @ P @ Phi.T + Qd
    got = P.copy()
    propagate_kernel(got, A.copy(), W, Q, 1.0, np.empty((NAV_STATES, n)))
    # Same sums in another order: round-off of O(n) operations on O(1) numbers.
    assert_allclose(got, expected, rtol=0.0, atol=1e-13 * np.max(np.abs(expected)))
    assert np.array_equal(got, got.T)


def test_time_update_matches_single_steps():
    layout = _full_layout()
    rng = np.random.default_rng(3)
    q = rotation.quat_from_rotvec(np.cumsum(rng.standard_normal((101, 3)) * 1e-3, axis=0)
                                  + [0.3, -0.2, 1.0])
    dtheta = rng.standard_normal((100, 3)) * 1e-3
    dv = rng.standard_normal((100, 3)) * 1e-3 + [0.0, 0.0, 0.098]
    sums = interval_sums(q, dtheta, dv, DT)
    noise = ProcessNoise(gyro_arw=np.full(3, 1e-7), accel_vrw=np.full(3, 1e-5))
    P0 = np.diag(np.linspace(1.0, 2.0, layout.size) * 1e-8)
    f = ErrorStateFilter(layout, P0)
    sigma = f.time_update(sums.flat()[None], duration=1.0, latitude=[0.5], v_e=[1.0],
                          v_north=[-2.0], height=10.0, noise=noise)
    A = error_dynamics(layout, sums, latitude=0.5, height=10.0, v_n=[1.0, -2.0])
    Phi, Qd = discretise(A, process_noise(layout, sums, noise), 1.0,
                         B=sensor_moments(layout, sums), nav_size=layout.nav_size)
    expected = Phi @ P0 @ Phi.T + Qd
    assert_allclose(f.P, expected, rtol=0.0, atol=1e-13 * np.max(np.abs(expected)))
    assert_allclose(sigma[0], np.sqrt(np.diagonal(f.P)), rtol=1e-15)


def test_process_noise_of_isotropic_imu_is_rotation_free():
    # With the same noise on every axis C diag(N^2) C^T = N^2 I for any attitude.
    layout = StateLayout([bias_block(GYRO, 1.0, 2e-9)])
    q = rotation.quat_from_rotvec(np.array([[0.0, 0.0, 0.001 * k] for k in range(101)])
                                  + [0.4, 0.1, 0.0])
    sums = interval_sums(q, np.zeros((100, 3)), np.zeros((100, 3)), DT)
    Q = process_noise(layout, sums, ProcessNoise(gyro_arw=np.full(3, 1e-7),
                                                 accel_vrw=np.full(3, 1e-5)))
    # Exact: the isotropic part does not go through the interval mean (which the 0.1 rad
    # turn shrinks by 0.2 %): round-off only.
    assert_allclose(Q[PHI, PHI], 1e-14 * np.eye(3), rtol=1e-14, atol=1e-29)
    assert_allclose(Q[DV, DV], 1e-10 * np.eye(2), rtol=1e-14, atol=1e-25)
    assert_allclose(np.diagonal(Q)[NAV_STATES:], 4e-18, rtol=1e-15)


def test_kalman_update_scalar_closed_form_and_joseph_form():
    layout = StateLayout([])
    P0 = np.diag([4.0, 1.0, 9.0, 2.0, 3.0, 5.0, 6.0])
    f = ErrorStateFilter(layout, P0)
    H = np.zeros((1, layout.size))
    H[0, DV_E] = 1.0
    result = f.update([1.5], H, [[2.0]])
    # Scalar measurement of a scalar state: K = P / (P + R), P+ = P R / (P + R).
    assert result.innovation_covariance[0, 0] == pytest.approx(4.0)
    assert f.x[DV_E] == pytest.approx(1.5 * 2.0 / 4.0, rel=1e-15)
    assert f.P[DV_E, DV_E] == pytest.approx(2.0 * 2.0 / 4.0, rel=1e-15)
    assert result.nis == pytest.approx(1.5**2 / 4.0, rel=1e-15)
    others = [i for i in range(layout.size) if i != DV_E]
    assert np.array_equal(f.P[np.ix_(others, others)], P0[np.ix_(others, others)])
    f.reset()
    assert not np.any(f.x)


def test_kalman_update_matches_the_joseph_form_of_the_textbook_with_dense_h_and_r():
    # A dense H and a correlated R exercise every product of the kernel's factored form;
    # the reference is the Joseph form written out with a general solve.
    layout = _full_layout()
    n = layout.size
    rng = np.random.default_rng(7)
    G = rng.standard_normal((n, n))
    P0 = G @ G.T + n * np.eye(n)
    H = rng.standard_normal((5, n))
    W = rng.standard_normal((5, 5))
    R = W @ W.T + np.eye(5)
    x0 = 1e-3 * rng.standard_normal(n)
    residual = rng.standard_normal(5)
    f = ErrorStateFilter(layout, P0)
    f.x[:] = x0
    result = f.update(residual, H, R, block_stops=np.array([2, 5]))
    innovation = residual - H @ x0
    S = H @ P0 @ H.T + R
    K = np.linalg.solve(S, H @ P0).T
    IKH = np.eye(n) - K @ H
    P1 = IKH @ P0 @ IKH.T + K @ R @ K.T
    # Round-off of sums of n terms around |P| ~ n: 1e-12 of the largest entry is 100 ulp.
    scale = np.max(np.abs(P0))
    assert_allclose(result.innovation, innovation, rtol=0, atol=1e-14 * np.max(np.abs(innovation)))
    assert_allclose(result.innovation_covariance, S, rtol=0, atol=1e-12 * np.max(np.abs(S)))
    assert_allclose(f.x, x0 + K @ innovation, rtol=0, atol=1e-12)
    assert_allclose(f.P, P1, rtol=0, atol=1e-12 * scale)
    assert np.array_equal(f.P, f.P.T)
    # Each block's NIS from its own part of S; the whole one from all of S.
    for b, (a, c) in enumerate(((0, 2), (2, 5))):
        expected = innovation[a:c] @ np.linalg.solve(S[a:c, a:c], innovation[a:c])
        assert result.block_nis[b] == pytest.approx(expected, rel=1e-12)
    assert result.nis == pytest.approx(innovation @ np.linalg.solve(S, innovation), rel=1e-12)


def test_kalman_update_with_a_broken_covariance_fails_and_changes_nothing():
    layout = StateLayout([])
    P0 = np.diag([4.0, 1.0, 9.0, 2.0, 3.0, 5.0, 6.0])
    H = np.zeros((1, layout.size))
    H[0, DV_E] = 1.0
    for R in ([[-5.0]], [[np.nan]]):
        f = ErrorStateFilter(layout, P0)
        with pytest.raises(FilterError, match='not positive definite'):
            f.update([1.5], H, R)
        assert np.array_equal(f.P, P0) and not np.any(f.x)


def test_velocity_b_jacobian_matches_finite_differences():
    layout = StateLayout([])
    C_b_n = rotation.dcm_from_euler(0.7, 0.05, -0.03)
    v_n = np.array([3.0, -4.0, 0.0])
    H = velocity_b_measurement(layout.size, C_b_n, v_n)

    def v_b(x):
        # The navigation solution with errors x: C_nav = exp(-[phi x]) C_true.
        C_nav = rotation.dcm_from_rotvec(-x[PHI]) @ C_b_n
        return C_nav.T @ (v_n + np.array([x[DV_E], x[DV_N], 0.0]))

    step = 1e-6
    for k in range(5):
        e = np.zeros(layout.size)
        e[k] = step
        numeric = (v_b(e) - v_b(-e)) / (2 * step)
        # Central differences: O(step^2 |v|) = 5e-12 m/s truncation, round-off 1e-10.
        assert_allclose(H[:, k], numeric, atol=1e-9)


def test_layout_indices_labels_and_validation():
    layout = _full_layout()
    assert layout.size == 28
    assert layout.index('gyro_bias') == slice(7, 10)
    assert layout.index('accel_nonorthogonality') == slice(25, 28)
    assert layout.labels()[:7] == ['phi_E', 'phi_N', 'phi_U', 'dv_E', 'dv_N', 'dlat', 'dlon']
    assert layout.needs_full_sums
    assert not StateLayout([bias_block(GYRO, 1.0)]).needs_full_sums
    with pytest.raises(FilterError, match='not in this layout'):
        layout.index('gyro_misalignment')
    with pytest.raises(FilterError, match='unique'):
        StateLayout([bias_block(GYRO, 1.0), bias_block(GYRO, 1.0)])
    with pytest.raises(FilterError, match='triad'):
        StateBlock('x', 'magnetometer', (((0, None),),), np.ones(1), np.zeros(1))
    with pytest.raises(FilterError, match='sigma'):
        bias_block(GYRO, [1.0, 2.0])
    with pytest.raises(FilterError, match='pairs'):
        StateBlock('x', GYRO, (((3, None),),), np.ones(1), np.zeros(1))
    with pytest.raises(FilterError, match='P0'):
        ErrorStateFilter(layout, np.eye(3))
    assert math.isclose(nonorthogonality_block(ACCEL, 10.0).sigma[0], 10.0 / math.sqrt(2.0))


def test_time_update_refuses_an_error_state_not_fed_back():
    layout = StateLayout([])
    f = ErrorStateFilter(layout, np.eye(layout.size))
    f.x[0] = 1.0
    with pytest.raises(FilterError, match='not zero'):
        f.time_update(np.zeros((1, SUMS_SIZE)), duration=1.0, latitude=[0.5], v_e=[0.0],
                      v_north=[0.0], height=0.0,
                      noise=ProcessNoise(gyro_arw=np.zeros(3), accel_vrw=np.zeros(3)))


def test_interval_sums_of_a_fixed_attitude():
    C = rotation.dcm_from_euler(0.3, 0.1, -0.2)
    q = np.repeat(rotation.quat_from_dcm(C)[None], 51, axis=0)
    dtheta = np.tile([1e-4, 2e-4, -3e-4], (50, 1))
    dv = np.tile([0.01, -0.02, 0.098], (50, 1))
    sums = interval_sums(q, dtheta, dv, DT)
    # Exact sums of constant terms: 50 equal additions, round-off only.
    assert_allclose(sums.C_dt, C * 0.5, rtol=1e-14)
    # The specific-force sums' third-order terms follow the rotation dtheta says (which the
    # fixed attitude contradicts): without rotation they are exact too.
    still = interval_sums(q, np.zeros((50, 3)), dv, DT)
    assert_allclose(still.dv_n, C @ dv.sum(axis=0), rtol=1e-13)
    assert_allclose(sums.C_dtheta, np.einsum('ai,j->aij', C, dtheta.sum(axis=0)),
                    rtol=1e-13, atol=1e-18)
    assert sums.duration == pytest.approx(0.5)
    # First moments of a constant: integral t dt = T^2 / 2 times it, i.e. T / 2 times the
    # sum (the midpoints k + 1/2 sum to N^2 / 2 exactly), round-off only.
    assert_allclose(sums.C_dt_moment, sums.C_dt * 0.25, rtol=1e-14)
    assert_allclose(still.C_dv_moment, still.C_dv * 0.25, rtol=1e-13)


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _turning_about_up_sums(w, t0, n, g=9.79):
    """Interval sums of ``n`` samples from ``t0`` of an IMU turning at ``w`` about Up."""
    ts = t0 + DT * np.arange(n + 1)
    q = np.array([rotation.quat_from_dcm(_rot_z(w * t)) for t in ts])
    dtheta = np.tile([0.0, 0.0, w * DT], (n, 1))
    dv = np.array([_rot_z(w * (t + DT / 2)).T @ [0.0, 0.0, g * DT] for t in ts[:-1]])
    return interval_sums(q, dtheta, dv, DT)


@pytest.mark.parametrize('w_deg', [90.0, 6.0])
def test_transition_of_a_turning_imu_equals_the_fine_step_product(w_deg):
    # An IMU at rest turning about Up at w (calib90's 90 deg/s, zha16's 6 deg/s), 1 s filter
    # interval: the one-interval transition against the product of its 100 one-sample
    # transitions, the sensor columns of the attitude and velocity rows.
    layout = StateLayout([bias_block(GYRO, 1.0), scale_factor_block(GYRO, 1.0),
                          bias_block(ACCEL, 1.0)])
    eye = np.eye(layout.size)
    w = w_deg * math.pi / 180.0

    def transition(sums, *, mean_attitude=False):
        A = error_dynamics(layout, sums, latitude=0.5, height=0.0, v_n=[0.0, 0.0])
        # The transition before the first moments: the IMU taken at its mean attitude.
        B = A * sums.duration / 2.0 if mean_attitude else sensor_moments(layout, sums)
        return discretise(A, np.zeros_like(A), sums.duration, B=B,
                          nav_size=layout.nav_size)[0]

    fine = eye
    for k in range(INTERVAL):
        fine = transition(_turning_about_up_sums(w, k * DT, 1)) @ fine
    sums = _turning_about_up_sums(w, 0.0, INTERVAL)
    block = (slice(0, 5), slice(NAV_STATES, None))
    scale = np.max(np.abs(fine[block]), axis=1, keepdims=True)

    def relative(Phi):
        return float(np.max(np.abs(Phi[block] - fine[block]) / scale))

    # Left out of a second-order transition: the third-order terms, of relative size
    # Omega T / 2 = 3.6e-5 (the Earth rate in A_nn). And the sums' midpoint rule over pairs
    # of samples misses, in the first moments, the Euler-Maclaurin end term (2 dt)^2 / 12
    # (C(T) - C(0)), at most (2 / 3) (dt / T)^2 w T of a moment: 1.05e-4 at 90 deg/s, 7e-6
    # at 6. Measured 1.35e-4 and 4.0e-5, the two terms added; their sum, plus a quarter,
    # bounds them. Taken at its mean
    # attitude the IMU is off by about a sixth of its turn per interval (0.21 at 90 deg,
    # 0.017 at 6 deg): it fails.
    T_interval = INTERVAL * DT
    bound = 1.25 * (OMEGA_IE * T_interval / 2.0 + 2.0 / 3.0 * (DT / T_interval) ** 2
                    * w * T_interval)
    assert relative(transition(sums)) < bound
    assert relative(transition(sums, mean_attitude=True)) > 0.01
    # The closed form of the gyro-bias columns' velocity rows: dv_E' = -g phi_N,
    # dv_N' = g phi_E and phi' = -C_m_n b, so Phi_v,b = g integral (T - s) C(s) ds rows N,
    # -E, with integral (T - s) cos(w s) ds = (1 - cos wT) / w^2, the sine (wT - sin wT)
    # / w^2.
    T, g = INTERVAL * DT, 9.79
    c, s_ = (1.0 - math.cos(w * T)) / w**2, (w * T - math.sin(w * T)) / w**2
    W = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, T * T / 2.0]])
    gyro = layout.index('gyro_bias')
    # The midpoint sums' quadrature, (w dt)^2 / 24 = 1e-5 at 90 deg/s and 100 Hz, and the
    # Earth-rate terms as above (measured 3.3e-5 at 90 deg/s): 1e-4 of g T^2 / 2.
    exact = np.vstack([g * W[1], -g * W[0]])
    assert_allclose(transition(sums)[DV, gyro], exact, rtol=0.0, atol=1e-4 * g * T * T / 2)


def _turning_imu(t):
    """``C_m_n``, ``w_m`` and ``f_m`` of an IMU turning at 18 deg/s about its horizontal x axis
    on a base that sways about Up, in a specific force with a swaying horizontal part."""
    W = math.radians(18.0)
    a, da = 0.3 + 0.1 * np.sin(0.9 * t), 0.09 * np.cos(0.9 * t)
    b, db = 0.2 + W * t + 0.05 * np.sin(1.3 * t), W + 0.065 * np.cos(1.3 * t)
    zero, one = np.zeros_like(t), np.ones_like(t)
    Rz = np.array([[np.cos(a), -np.sin(a), zero], [np.sin(a), np.cos(a), zero],
                   [zero, zero, one]])
    Rx = np.array([[one, zero, zero], [zero, np.cos(b), -np.sin(b)],
                   [zero, np.sin(b), np.cos(b)]])
    C = np.einsum('ijt,jkt->tik', Rz, Rx)
    w_m = np.stack([db, np.sin(b) * da, np.cos(b) * da], axis=-1)  # Rx^T [0 0 a'] + [b' 0 0]
    f_n = np.stack([0.05 * np.sin(0.5 * t), zero, 9.79 * one], axis=-1)
    return C, w_m, np.einsum('tji,tj->ti', C, f_n)


def test_specific_force_of_a_turning_imu_third_order_and_its_sums_second_order():
    # Against the integrals by Gauss-Legendre quadrature (8 nodes a sample: round-off for
    # these smooth motions), one interval that has a sample before it.
    nodes, weights = np.polynomial.legendre.leggauss(8)
    t0, n = 3.0, 100
    dtheta, dv = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    exact = np.zeros((3, 3, 3))
    for k in range(n + 1):
        t = t0 + (k - 1) * DT + 0.5 * DT * (nodes + 1.0)
        C, w_m, f_m = _turning_imu(t)
        dtheta[k] = 0.5 * DT * weights @ w_m
        dv[k] = 0.5 * DT * weights @ f_m
        if k > 0:
            exact += 0.5 * DT * np.einsum('q,qai,qj->aij', weights, C, f_m)
    exact_f_n = np.einsum('aii->a', exact)
    C_ticks = _turning_imu(t0 + DT * np.arange(n + 1))[0]
    q = rotation.quat_from_dcm(C_ticks)
    g_T = 9.79 * n * DT
    # The specific force the filter takes, integral f_n dt, is the strapdown's: its stages
    # (rotation compensation and sculling, then C_m_n at the sample's start; no frame turn
    # here) leave fourth order, about (W dt)^3 / 12 = 2.6e-9 of g T at W = 18 deg/s and
    # 100 Hz (measured 2.0e-9 on North and Up, 1.3e-10 on East).
    w_dt = math.radians(18.0) * DT
    f_n = sum(np.array(specific_force_n.py_func(
        tuple(q[k]), specific_force_increment.py_func(
            tuple(dtheta[k + 1]), tuple(dv[k + 1]), tuple(dtheta[k]), tuple(dv[k])),
        (0.0, 0.0, 0.0))) for k in range(n))
    assert np.max(np.abs(f_n - exact_f_n)) < 1.2 * w_dt**3 / 12.0 * g_T
    # The sums are the midpoint rule's over pairs of samples (the sums' stage, against the
    # formula: the attitude at the tick between the two times their summed increments):
    # second order. Turning at W about an axis across gravity, the pair's increment
    # under-reads the specific force across the axis by (2 W dt)^2 / 24 = (W dt)^2 / 6 =
    # 1.64e-6 of g T on Up (measured 1.56e-6: the sway turns the axis a little), a relative
    # error of the scale-factor and misalignment states' effect. A single entry, without the
    # trace's cancellation, misses 2 dt^3 / 3 (C' f'^T + C'' f^T / 2) a pair: with |C'| = W,
    # |C''| = W^2 and |f'| = W g, at most (W dt)^2 / 2 = 4.9e-6 of g T (measured 2.6e-6).
    sums = interval_sums(q, dtheta[1:], dv[1:], DT)
    midpoint = np.einsum('kai,kj->aij', C_ticks[1:-1:2], dv[1::2] + dv[2::2])
    assert_allclose(sums.C_dv, midpoint, rtol=0.0, atol=1e-14 * g_T)
    second_order = w_dt**2 / 6.0
    up_error = (sums.dv_n[2] - exact_f_n[2]) / g_T
    assert -1.1 * second_order < up_error < -0.9 * second_order
    assert np.max(np.abs(sums.C_dv - exact)) < w_dt**2 / 2.0 * g_T
    # The bias-only sums (integral C dt and its moments) are the same numbers; the rest of
    # them, which bias-only states do not read, zero.
    partial = np.zeros(SUMS_SIZE)
    interval_sums_kernel(q[0], q[1:], dtheta[1:], dv[1:], DT, 0, n + 1, partial,
                         np.zeros((1, SUMS_SIZE)), False)
    bias_only = np.zeros(SUMS_SIZE, dtype=bool)
    bias_only[:9] = bias_only[SUM_MOMENT:SUM_MOMENT + 9] = True
    assert np.array_equal(partial[bias_only], sums.flat()[bias_only])
    assert not np.any(partial[~bias_only])


def _random_interval_rows(rng: np.random.Generator, epochs: int) -> np.ndarray:
    """The sums of ``epochs`` intervals of 100 samples, tumbling attitude, random increments."""
    rows = []
    for _ in range(epochs):
        q = rotation.quat_from_rotvec(np.cumsum(rng.standard_normal((101, 3)) * 1e-3, axis=0)
                                      + rng.standard_normal(3))
        rows.append(interval_sums(q, rng.standard_normal((100, 3)) * 1e-3,
                                  rng.standard_normal((100, 3)) * 1e-3 + [0, 0, 0.098],
                                  DT).flat())
    return np.array(rows)


def _time_update_inputs(rng: np.random.Generator, epochs: int, layout: StateLayout
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, ProcessNoise, np.ndarray]:
    """Interval sums, latitude, velocity, noise and a diagonal P0 for time-update tests."""
    rows = _random_interval_rows(rng, epochs)
    v = rng.standard_normal((epochs, 2))
    noise = ProcessNoise(gyro_arw=np.array([1e-7, 2e-7, 1.5e-7]), accel_vrw=np.full(3, 1e-5))
    return (rows, np.full(epochs, 0.53), v, noise,
            np.diag(np.linspace(1.0, 3.0, layout.size) * 1e-9))


def test_grouped_time_updates_equal_the_epoch_by_epoch_ones():
    layout = _full_layout()
    E = 37
    rows, lat, v, noise, P0 = _time_update_inputs(np.random.default_rng(11), E, layout)
    each = ErrorStateFilter(layout, P0)
    sigma_each = each.time_update(rows, duration=1.0, latitude=lat, v_e=v[:, 0],
                                  v_north=v[:, 1], height=5.0, noise=noise)
    grouped = ErrorStateFilter(layout, P0)
    apply = np.zeros(E, dtype=bool)
    apply[[9, 19, 20, 36]] = True
    # Split over two calls, the group running across them.
    s1 = grouped.time_update(rows[:15], duration=1.0, latitude=lat[:15], v_e=v[:15, 0],
                             v_north=v[:15, 1], height=5.0, noise=noise, apply=apply[:15])
    s2 = grouped.time_update(rows[15:], duration=1.0, latitude=lat[15:], v_e=v[15:, 0],
                             v_north=v[15:, 1], height=5.0, noise=noise, apply=apply[15:])
    sigma = np.concatenate([s1, s2])
    # The same products regrouped: round-off of 37 steps of O(n) sums.
    assert_allclose(grouped.P, each.P, rtol=0.0, atol=1e-12 * np.max(np.abs(each.P)))
    assert_allclose(sigma[apply], sigma_each[apply], rtol=1e-10)
    assert np.all(np.isnan(sigma[~apply]))
    with pytest.raises(FilterError, match='pending'):
        pending = ErrorStateFilter(layout, P0)
        pending.time_update(rows[:3], duration=1.0, latitude=lat[:3], v_e=v[:3, 0],
                            v_north=v[:3, 1], height=5.0, noise=noise,
                            apply=np.zeros(3, dtype=bool))
        pending.update([0.0, 0.0], np.eye(2, layout.size, 3), np.eye(2))


@pytest.mark.parametrize('random_walk', [0.0, 1e-9], ids=['grouped', 'epoch by epoch'])
def test_time_update_keeping_is_the_time_updates_split_at_the_kept_epochs(random_walk):
    # The navigator keeps P at some epochs in one call; before, it made one time_update per
    # run of epochs up to each kept one and copied P after it. The same arithmetic in the
    # same order, so the same bits (no tolerance), for both kernels (a random walk makes the
    # filter propagate epoch by epoch).
    layout = StateLayout([bias_block(GYRO, 0.001 * DEG_PER_H, random_walk),
                          bias_block(ACCEL, 10 * MICRO_G), scale_factor_block(GYRO, 5 * PPM),
                          installation_block(GYRO, 5 * ARCSEC)])
    E = 41
    rows, lat, v, noise, P0 = _time_update_inputs(np.random.default_rng(12), E, layout)
    apply = np.zeros(E, dtype=bool)
    apply[[4, 9, 19, 20, 30, 40]] = True
    keep = np.zeros(E, dtype=bool)
    keep[[9, 20, 40]] = True
    split = ErrorStateFilter(layout, P0)
    sigma_parts, kept_split = [], []
    for start, stop in [(0, 10), (10, 21), (21, 41)]:
        sigma_parts.append(split.time_update(
            rows[start:stop], duration=1.0, latitude=lat[start:stop], v_e=v[start:stop, 0],
            v_north=v[start:stop, 1], height=5.0, noise=noise, apply=apply[start:stop]))
        kept_split.append(split.P.copy())
    one = ErrorStateFilter(layout, P0)
    sigma, kept = one.time_update_keeping(rows, duration=1.0, latitude=lat, v_e=v[:, 0],
                                          v_north=v[:, 1], height=5.0, noise=noise,
                                          apply=apply, keep=keep)
    assert kept.shape == (3, layout.size, layout.size)
    assert np.concatenate(sigma_parts).tobytes() == sigma.tobytes()
    assert np.array(kept_split).tobytes() == kept.tobytes()
    assert one.P.tobytes() == split.P.tobytes()
    with pytest.raises(FilterError, match='apply does not'):
        ErrorStateFilter(layout, P0).time_update_keeping(
            rows[:3], duration=1.0, latitude=lat[:3], v_e=v[:3, 0], v_north=v[:3, 1],
            height=5.0, noise=noise, apply=[False, False, True], keep=[False, True, True])


def _dot(x, y):
    """A dot product summed in order from +0 in Python floats (IEEE, no fused multiply-add)."""
    acc = 0.0
    for a, b in zip(x, y, strict=True):
        acc += float(a) * float(b)
    return acc


def test_kernel_products_are_the_in_order_sums_to_the_bit():
    # The kernels form their products row by row and skip zero factors (faster); each entry
    # must still be the plain in-order sum of its terms, the bits of the per-entry loops
    # they replaced: checked against Python floats, no tolerance.
    from rins_core._filter_kernels import _apply_transition, _transition_rows

    layout = _full_layout()
    rng = np.random.default_rng(13)
    q = rotation.quat_from_rotvec(np.cumsum(rng.standard_normal((101, 3)) * 1e-3, axis=0)
                                  + rng.standard_normal(3))
    sums = interval_sums(q, rng.standard_normal((100, 3)) * 1e-3,
                         rng.standard_normal((100, 3)) * 1e-3 + [0, 0, 0.098], DT)
    A = error_dynamics(layout, sums, latitude=0.53, height=5.0, v_n=[0.3, -0.2])
    B = sensor_moments(layout, sums)
    n, r = layout.size, NAV_STATES
    T = sums.duration
    Phi = np.empty((r, n))
    _transition_rows(A, B, T, Phi, np.empty((r, n)), np.empty(n))
    for i in range(r):
        for j in range(n):
            if j < r:
                want = A[i, j] + 0.5 * _dot(A[i, :r], A[:r, j])
            else:
                want = A[i, j] + _dot(A[i, :r], B[:r, j]) / T
            want += 1.0 if i == j else 0.0
            assert Phi[i, j] == want, (i, j)
    assert np.count_nonzero(A[:r, :r]) < r * r // 2  # the zeros skipped are there
    M = np.concatenate([Phi[:, :r] @ Phi[:, :r], Phi[:, r:] * 3.0], axis=1)
    M[:, 6] = np.eye(r)[6]  # the longitude column stays a unit column (zeros skipped)
    L = rng.standard_normal((n, n)) * 1e-4
    P = L @ L.T
    Q_acc = np.diag(rng.random(r)) * 1e-9
    out = P.copy()
    _apply_transition(out, M, Q_acc)
    PM = np.array([[_dot(M[i], P[:, j]) for j in range(n)] for i in range(r)])
    for i in range(r):
        for j in range(i, r):
            want = 0.5 * (_dot(PM[i], M[j]) + _dot(PM[j], M[i])) + Q_acc[i, j]
            assert out[i, j] == want and out[j, i] == want, (i, j)
        assert np.array_equal(out[i, r:], PM[i, r:]) and np.array_equal(out[r:, i], PM[i, r:])
    assert np.array_equal(out[r:, r:], P[r:, r:])


@pytest.mark.parametrize('full', [True, False])
@pytest.mark.parametrize(('interval', 'position', 'intervals'), [(100, 37, 3), (33, 8, 10)])
def test_the_sums_of_increments_added_a_block_at_a_time_equal_them_added_pair_by_pair(
        full: bool, interval: int, position: int, intervals: int) -> None:
    # The kernel takes the samples SUMS_ROWS at a time and at every interval's end, in pairs
    # from the even places of each interval (a sample at an odd place with no partner
    # before it, or the last of an odd interval, alone); the additions into each sum and
    # moment must be those of one pair after another (bit for bit), whatever the block
    # boundaries: 350 samples entered at an odd place (37 of 100) or an even one (8 of an
    # odd 33) cross every kind of boundary.
    rng = np.random.default_rng(5)
    n = 350
    q = rotation.quat_from_rotvec(np.cumsum(rng.standard_normal((n + 1, 3)) * 1e-2, axis=0))
    dtheta = rng.standard_normal((n, 3)) * 1e-2
    dv = rng.standard_normal((n, 3)) * 1e-2 + [0.0, 0.0, 0.098]
    start = rng.standard_normal(SUMS_SIZE)
    acc, out = start.copy(), np.zeros((intervals + 1, SUMS_SIZE))
    written = interval_sums_kernel(q[0], q[1:], dtheta, dv, DT, position, interval, acc, out,
                                   full)
    expected_acc, expected_out = start.copy(), []
    row = np.zeros((1, SUM_MOMENT))
    k = 0
    lone = 0
    while k < n:
        if position % 2 == 0 and k + 1 < n and position + 1 < interval:
            pair_increments.py_func(row, 0, tuple(q[k + 1]), tuple(dtheta[k] + dtheta[k + 1]),
                                    tuple(dv[k] + dv[k + 1]), DT, full)
            t_mid, step = (position + 1.0) * DT, 2
        else:
            sample_increments.py_func(row, 0, dcm_of(tuple(q[k])), tuple(q[k + 1]),
                                      tuple(dtheta[k]), tuple(dv[k]), DT, full)
            t_mid, step = (position + 0.5) * DT, 1
            lone += 1
        for m in range(SUM_MOMENT):
            expected_acc[m] += row[0, m]
            expected_acc[SUM_MOMENT + m] += t_mid * row[0, m]
        k += step
        position += step
        if position == interval:
            expected_out.append(expected_acc.copy())
            expected_acc[:] = 0.0
            position = 0
    assert written == len(expected_out) == intervals
    # Alone: the first (odd place) and the last; or the last of each odd interval.
    assert lone == (2 if interval == 100 else intervals)
    assert np.array_equal(out[:written], np.array(expected_out))
    assert np.array_equal(acc, expected_acc)
