"""
Tests for rins_core.strapdown: stationary closed forms, the linear error model of a
stationary INS, chunking, an independent pure-Python oracle and error compensation.
"""

import math
import pickle

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest
import scipy.linalg
from strapdown_oracle import (
    C_M_N,
    DT,
    G0,
    LAT0,
    LON0,
    RATE_HZ,
    plain_strapdown,
    turning_swaying_rates,
)

from rins_core import earth, rotation, strapdown
from rins_core.nav_errors import attitude_error
from rins_core.strapdown import Calibration, NavState, Strapdown, StrapdownError
from rins_core.units import ARCSEC, DEG, DEG_PER_H, HOUR, MICRO_G, NAUTICAL_MILE

EPS = np.finfo(np.float64).eps
R_M, R_N = (float(r) for r in earth.radii_of_curvature(LAT0))


def _stationary_increments(
    C_m_n, *, gyro_bias_n=(0.0, 0.0, 0.0), accel_bias_n=(0.0, 0.0, 0.0)
):
    """
    Exact increments of an IMU at rest on the Earth at LAT0, plus biases given in n.

    In a frame fixed to the Earth, w_im_m = C_n_m w_ie_n and f_m = C_n_m [0, 0, g] are both
    constant, so their integrals over an interval are the rates times dt, exactly.
    """
    C_n_m = np.asarray(C_m_n).T
    dtheta_m = C_n_m @ (earth.earth_rate_n(LAT0) + np.asarray(gyro_bias_n)) * DT
    dv_m = C_n_m @ (np.array([0.0, 0.0, G0]) + np.asarray(accel_bias_n)) * DT
    return dtheta_m, dv_m


def _run_stationary(dtheta_m, dv_m, *, hours, output_every, calibration=None):
    """Navigate constant increments for `hours`, in chunks of 86400 samples (864 s)."""
    nav = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0,
                                     longitude=LON0), rate_hz=RATE_HZ, calibration=calibration)
    chunk = 86400
    n_chunks = round(hours * HOUR * RATE_HZ / chunk)
    dtheta = np.tile(dtheta_m, (chunk, 1))
    dv = np.tile(dv_m, (chunk, 1))
    outputs = [nav.run(dtheta, dv, output_every=output_every) for _ in range(n_chunks)]
    return {
        'time': np.concatenate([o.time for o in outputs]),
        'phi': attitude_error(np.concatenate([o.C_m_n for o in outputs]), C_M_N),
        'v_n': np.concatenate([o.v_n for o in outputs]),
        'dlat': np.concatenate([o.latitude for o in outputs]) - LAT0,
        'dlon': np.concatenate([o.longitude for o in outputs]) - LON0,
    }


# ----------------------------------------------------------------- stationary, error-free

# Constant increments repeat the same roundings every update, so round-off grows like
# N eps rather than sqrt(N) eps. The quaternion is rounded to about one ulp (2.2e-16) per
# update, a rotation of up to 2 ulp = 4.4e-16 rad per sample: an equivalent gyro drift of
# 4.4e-14 rad/s on any axis. Over 24 h that is at most 3.8e-9 rad of attitude, and (the
# stationary INS response to a North drift, lambda' = eps / cos L) 3.8e-9 / cos L rad of
# longitude, i.e. 4.4e-9 R = 28 mm = 1.5e-5 nmi; the Schuler velocity that goes with it
# is at most R omega_s 3.8e-9 = 3e-5 m/s. A missing rotation or n-frame term instead gives
# an acceleration error of Omega cos L g dt / 2 = 3e-6 m/s^2: metres of position error.
STATIONARY_ATTITUDE_BOUND = 4e-9  # rad, N ulp-sized rotations (above)
STATIONARY_POSITION_BOUND_NMI = 2e-5  # longitude response to that drift (above)
STATIONARY_VELOCITY_BOUND = 3e-5  # m/s, Schuler velocity of that attitude error (above)


def test_stationary_error_free_24h():
    dtheta_m, dv_m = _stationary_increments(C_M_N)
    r = _run_stationary(dtheta_m, dv_m, hours=24.0, output_every=6000)
    assert r['time'][-1] == 24.0 * HOUR
    assert np.max(np.abs(r['phi'])) < STATIONARY_ATTITUDE_BOUND
    assert np.max(np.abs(r['v_n'])) < STATIONARY_VELOCITY_BOUND
    north_nmi = r['dlat'] * R_M / NAUTICAL_MILE
    east_nmi = r['dlon'] * R_N * math.cos(LAT0) / NAUTICAL_MILE
    assert np.max(np.abs(north_nmi)) < STATIONARY_POSITION_BOUND_NMI
    assert np.max(np.abs(east_nmi)) < STATIONARY_POSITION_BOUND_NMI
    # The vertical channel is not integrated: v_U stays exactly 0.
    assert np.all(r['v_n'][:, 2] == 0.0)


def test_stationary_state_property_and_height_held():
    dtheta_m, dv_m = _stationary_increments(C_M_N)
    nav = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=[0.0, 0.0, 0.3], latitude=LAT0,
                                     longitude=LON0, height=12.5), rate_hz=RATE_HZ)
    assert nav.sample == 0
    out = nav.run(np.tile(dtheta_m, (1000, 1)), np.tile(dv_m, (1000, 1)), output_every=250)
    assert_array_equal(out.sample, [250, 500, 750, 1000])
    assert_array_equal(out.time, out.sample / RATE_HZ)
    assert_array_equal(out.height, 12.5)
    s = nav.state
    assert nav.sample == 1000
    assert s.height == 12.5
    # An initial v_U is ignored (height held): v_U is 0 from the first sample on.
    assert s.v_n[2] == 0.0
    # 1000 updates of ulp-sized round-off (see the 24 h bounds): 1000 * 4.4e-16 rad.
    assert np.max(np.abs(attitude_error(s.C_m_n, C_M_N))) < 1000 * 4.4e-16
    assert_allclose(rotation.dcm_from_quat(nav.q_m_n), s.C_m_n, rtol=0, atol=4 * EPS)


# ------------------------------------------------- stationary with biases: linear error model

# State of the 7-state phi-angle error model of a stationary INS with the height held.
PHI_E, PHI_N, PHI_U, DV_E, DV_N, D_LAT, D_LON = range(7)


def _stationary_error_model(gyro_bias_n, accel_bias_n):
    """
    F and u of x' = F x + u, the linear error equations of a stationary INS (ENU).

    Phi-angle form (Titterton & Weston ch. 12, Groves ch. 14, written for ENU; Yan 2008),
    with C_m_n_nav = (I - [phi x]) C_m_n, v = 0, h fixed, dv_U = 0, f_n = [0, 0, g]:

        phi'    = -w_ie_n x phi + dw_ie_n + dw_en_n - eps_n
        dv'     = f_n x phi - 2 w_ie_n x dv + nabla_n         (E and N rows)
        dL'     = dv_N / R_M
        dlambda' = dv_E / (R_N cos L)

    with dw_ie_n = [0, -Omega sin L dL, Omega cos L dL] (the Earth rate at the computed
    latitude), dw_en_n = [-dv_N / R_M, dv_E / R_N, dv_E tan L / R_N] (the transport rate of
    the velocity error), eps_n = C_m_n b_g and nabla_n = C_m_n b_a (the biases in n). Terms
    with the true velocity vanish (v = 0); gravity errors are vertical only.
    """
    W, sL, cL = earth.OMEGA_IE, math.sin(LAT0), math.cos(LAT0)
    F = np.zeros((7, 7))
    u = np.zeros(7)
    # -w_ie_n x phi with w_ie_n = [0, W cL, W sL]:
    #   = -[W cL phi_U - W sL phi_N, W sL phi_E, -W cL phi_E]
    F[PHI_E, PHI_U] = -W * cL
    F[PHI_E, PHI_N] = W * sL
    F[PHI_N, PHI_E] = -W * sL
    F[PHI_U, PHI_E] = W * cL
    # dw_ie_n and dw_en_n.
    F[PHI_E, DV_N] = -1.0 / R_M
    F[PHI_N, D_LAT] = -W * sL
    F[PHI_N, DV_E] = 1.0 / R_N
    F[PHI_U, D_LAT] = W * cL
    F[PHI_U, DV_E] = math.tan(LAT0) / R_N
    u[PHI_E:PHI_U + 1] = -np.asarray(gyro_bias_n)
    # f_n x phi with f_n = [0, 0, g]: [-g phi_N, g phi_E, 0].
    F[DV_E, PHI_N] = -G0
    F[DV_N, PHI_E] = G0
    # -2 w_ie_n x dv with dv = [dv_E, dv_N, 0]: [2 W sL dv_N, -2 W sL dv_E, ...].
    F[DV_E, DV_N] = 2.0 * W * sL
    F[DV_N, DV_E] = -2.0 * W * sL
    u[DV_E] = accel_bias_n[0]
    u[DV_N] = accel_bias_n[1]
    F[D_LAT, DV_N] = 1.0 / R_M
    F[D_LON, DV_E] = 1.0 / (R_N * cL)
    return F, u


def _integrate_linear(F, u, *, step, n_steps):
    """Exact solution of x' = F x + u, x(0) = 0, at step, 2 step, ... (augmented expm)."""
    F_aug = np.zeros((8, 8))
    F_aug[:7, :7] = F
    F_aug[:7, 7] = u
    transition = scipy.linalg.expm(F_aug * step)
    x = np.zeros(8)
    x[7] = 1.0
    out = np.empty((n_steps, 7))
    for j in range(n_steps):
        x = transition @ x
        out[j] = x[:7]
    return out


def test_stationary_biases_follow_linear_error_model_24h():
    # 0.002 deg/h and 10 micro-g: the errors (tilts 3e-5 rad, heading 3e-4 rad, 0.25 m/s,
    # 1 nmi of longitude) are 1e5 times the round-off of the error-free run above, and the
    # heading error, which sets the size of the neglected second-order terms, stays small.
    gyro_bias_n = np.array([1.0, 1.0, 1.0]) * 0.002 * DEG_PER_H
    accel_bias_n = np.array([10.0, -10.0, 6.0]) * MICRO_G
    dtheta_m, dv_m = _stationary_increments(C_M_N, gyro_bias_n=gyro_bias_n,
                                            accel_bias_n=accel_bias_n)
    every = 3000
    r = _run_stationary(dtheta_m, dv_m, hours=24.0, output_every=every)
    nav = np.column_stack([r['phi'], r['v_n'][:, :2], r['dlat'], r['dlon']])
    F, u = _stationary_error_model(gyro_bias_n, accel_bias_n)
    linear = _integrate_linear(F, u, step=every * DT, n_steps=len(r['time']))
    # Relative to the largest value of each component: the neglected terms are second
    # order in the errors, relative size a few times |phi_U| (3e-4): 1e-3 measured here,
    # halving with the biases. A missing or wrong-signed term of the model costs > 1e-2.
    scale = np.max(np.abs(linear), axis=0)
    worst = np.max(np.abs(nav - linear), axis=0) / scale
    assert np.all(worst < 3e-3), dict(zip(['phiE', 'phiN', 'phiU', 'vE', 'vN', 'L', 'lon'],
                                          worst, strict=True))
    # The run contains what the test is about. The velocity error oscillates at the Schuler
    # period 2 pi sqrt(R / g) = 84 min: the spectral peak of v_E, detrended, lies within
    # the 1/24 h resolution of the spectrum (3 percent at 17 cycles a day).
    schuler = 2.0 * math.pi * math.sqrt(R_M / G0)
    assert 84.0 * 60 < schuler < 85.0 * 60
    t = r['time']
    v_e = r['v_n'][:, 0] - np.polyval(np.polyfit(t, r['v_n'][:, 0], 3), t)
    spectrum = np.abs(np.fft.rfft(v_e))
    frequency = np.fft.rfftfreq(len(v_e), every * DT)
    peak = frequency[1 + np.argmax(spectrum[1:])]
    assert abs(1.0 / peak / schuler - 1.0) < 0.03
    # The longitude error grows linearly with the drift along the Earth's axis,
    # eps_N cos L + eps_U sin L: in the quasi-static solution of the model (tilts settled)
    # dL oscillates at the Earth rate about -(eps_N sin L - eps_U cos L) / Omega, and
    # dlambda' = (Omega sin L dL + eps_N) / cos L averages to that. A least-squares line
    # plus the Earth-rate harmonic gives the rate to the Schuler and Foucault residue, under
    # 1 percent (0.1 percent here).
    W = earth.OMEGA_IE
    basis = np.column_stack([np.ones_like(t), t, np.cos(W * t), np.sin(W * t)])
    lon_rate = np.linalg.lstsq(basis, r['dlon'], rcond=None)[0][1]
    polar_drift = gyro_bias_n[1] * math.cos(LAT0) + gyro_bias_n[2] * math.sin(LAT0)
    assert abs(lon_rate / polar_drift - 1.0) < 0.01


def test_calibration_removes_known_errors():
    rng = np.random.default_rng(5)
    dtheta_true, dv_true = _stationary_increments(C_M_N)
    gyro_sf, accel_sf = rng.uniform(-20, 20, 3) * 1e-6, rng.uniform(-50, 50, 3) * 1e-6
    gyro_inst, accel_inst = rng.uniform(-20, 20, 6) * ARCSEC, rng.uniform(-20, 20, 6) * ARCSEC
    gyro_bias = rng.uniform(-0.01, 0.01, 3) * DEG_PER_H
    accel_bias = rng.uniform(-100, 100, 3) * MICRO_G
    gyro_matrix = strapdown.error_matrix(gyro_sf, gyro_inst)
    accel_matrix = strapdown.error_matrix(accel_sf, accel_inst)
    # The A layout: A[0,1] = k12, A[0,2] = k13, A[1,0] = k21, A[1,2] = k23, A[2,0] = k31,
    # A[2,1] = k32.
    assert gyro_matrix[0, 1] == gyro_inst[0] and gyro_matrix[2, 1] == gyro_inst[5]
    assert gyro_matrix[1, 0] == gyro_inst[2] and gyro_matrix[0, 0] == 1.0 + gyro_sf[0]
    measured_dtheta = gyro_matrix @ dtheta_true + gyro_bias * DT
    measured_dv = accel_matrix @ dv_true + accel_bias * DT
    calibration = Calibration(
        gyro_bias=gyro_bias, gyro_scale_factor=gyro_sf, gyro_installation=gyro_inst,
        accel_bias=accel_bias, accel_scale_factor=accel_sf, accel_installation=accel_inst)
    compensated = _run_stationary(measured_dtheta, measured_dv, hours=2.4, output_every=6000,
                                  calibration=calibration)
    raw = _run_stationary(measured_dtheta, measured_dv, hours=2.4, output_every=6000)
    # The compensated increments equal the true ones to a few ulps, so the error-free
    # bounds hold (scaled from 24 h to 2.4 h they would be ten times tighter still).
    assert np.max(np.abs(compensated['phi'])) < STATIONARY_ATTITUDE_BOUND / 10
    assert np.max(np.abs(compensated['v_n'])) < STATIONARY_VELOCITY_BOUND / 10
    assert np.max(np.abs(compensated['dlat'])) * R_M / NAUTICAL_MILE < 2e-6
    # Without the calibration the same increments give errors of arcseconds and metres.
    assert np.max(np.abs(raw['phi'])) > 1.0 * ARCSEC
    assert np.max(np.abs(raw['dlat'])) * R_M > 10.0


# ------------------------------------------------------------ a uniformly spinning IMU


def _spin_increments(C_m_n0, axis_n, rate, k0, k1):
    """
    Exact increments of an IMU at rest on the Earth, spinning at `rate` about `axis_n`.

    C_m_n(t) = R(rate t) C_m_n0 with R(a) = I + sin a K + (1 - cos a) K^2, K = [axis_n x].
    Then w_nm_m = rate C_m_n0^T axis_n is constant, and C_n_m(t) = C_m_n0^T R(-rate t), so

        dtheta_m = C_m_n0^T (J w_ie_n + rate dt axis_n),  dv_m = C_m_n0^T J [0, 0, g]

    with J = int R(-rate t) dt = dt I - S K + (dt - Cc) K^2 over (t_{k-1}, t_k], S and Cc
    the integrals of sin and cos, in product form (no cancellation).
    """
    k = np.arange(k0 + 1, k1 + 1)
    mid = rate * (k - 0.5) * DT
    half = 0.5 * rate * DT
    S = 2.0 * np.sin(mid) * math.sin(half) / rate
    Cc = 2.0 * np.cos(mid) * math.sin(half) / rate
    K = rotation.skew(axis_n)
    J = DT * np.eye(3) - S[:, None, None] * K + (DT - Cc)[:, None, None] * (K @ K)
    dtheta_m = (J @ earth.earth_rate_n(LAT0)) @ C_m_n0 + rate * DT * (C_m_n0.T @ axis_n)
    dv_m = (J @ np.array([0.0, 0.0, G0])) @ C_m_n0
    return dtheta_m, dv_m


def test_spinning_imu_1h():
    # 6 deg/s about an axis 45 deg from the vertical: the specific force has a large part
    # perpendicular to the spin, with a horizontal component, for the whole hour.
    axis_n = np.array([1.0, 1.0, math.sqrt(2.0)]) / 2.0
    rate = 6.0 * DEG
    nav = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0,
                                     longitude=LON0), rate_hz=RATE_HZ)
    chunk, outputs = 36000, []
    for c in range(10):
        dtheta_m, dv_m = _spin_increments(C_M_N, axis_n, rate, c * chunk, (c + 1) * chunk)
        outputs.append(nav.run(dtheta_m, dv_m, output_every=100))
    t = np.concatenate([o.time for o in outputs])
    C_true = rotation.dcm_from_rotvec(rate * t[:, None] * axis_n) @ C_M_N
    phi = attitude_error(np.concatenate([o.C_m_n for o in outputs]), C_true)
    north_nmi = (np.concatenate([o.latitude for o in outputs]) - LAT0) * R_M / NAUTICAL_MILE
    east_nmi = ((np.concatenate([o.longitude for o in outputs]) - LON0) * R_N * math.cos(LAT0)
                / NAUTICAL_MILE)
    # The rotation compensation 1/2 dtheta x dv alone leaves w^2 f_perp dt^3 / 6 of velocity
    # a sample, 1.3e-6 m/s^2 here: 1.2e-7 rad of tilt and 4e-4 nmi within the hour. With the
    # third-order term 1/6 dtheta x (dtheta x dv) the residual is of fourth order (it falls
    # as dt^3 with the rate): measured 5e-11 rad, 1.6e-7 nmi.
    assert np.max(np.abs(phi)) < 2e-10
    assert np.max(np.abs(north_nmi)) < 1e-6
    assert np.max(np.abs(east_nmi)) < 1e-6


# ------------------------------------------------------------------ the coning forms


def _quadratic_rate_run(coning):
    """
    One second of a body rate quadratic in time, w(t) = a + b t + c t^2 (rad/s), nothing
    else (no specific force, so the navigator stays at rest and n turns at the Earth
    rate). Returns the attitude error at the end, rad, and the two-sample form's
    predicted error (see the test).
    """
    from scipy.integrate import solve_ivp

    a = np.array([0.3, -0.2, 0.5])
    b = np.array([0.02, 0.03, -0.01])
    c = np.array([-0.8, 0.6, 0.4])
    t = np.arange(RATE_HZ + 1) * DT

    def rate(time):
        return a + np.multiply.outer(time, b) + np.multiply.outer(time * time, c)

    def q_dot(time, q):  # q = [x, y, z, w] of C_b(t), dC_b/dt = C_b [w x]
        x, y, z, w = q
        wx, wy, wz = rate(time)
        return 0.5 * np.array([w * wx + y * wz - z * wy, w * wy + z * wx - x * wz,
                               w * wz + x * wy - y * wx, -x * wx - y * wy - z * wz])

    body = solve_ivp(q_dot, (0.0, t[-1]), [0.0, 0.0, 0.0, 1.0], method='DOP853',
                     rtol=1e-13, atol=1e-15, dense_output=True)
    C_true = (rotation.dcm_from_rotvec(-np.multiply.outer(t[1:], earth.earth_rate_n(LAT0)))
              @ C_M_N @ rotation.dcm_from_quat(body.sol(t[1:]).T))
    # The exact increments of the polynomial.
    dtheta = (a * DT + np.multiply.outer((t[1:] ** 2 - t[:-1] ** 2) / 2, b)
              + np.multiply.outer((t[1:] ** 3 - t[:-1] ** 3) / 3, c))
    nav = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0,
                                     longitude=LON0), rate_hz=RATE_HZ, coning=coning)
    out = nav.run(dtheta, np.zeros_like(dtheta))
    # What the two-sample form misses, 1/12 w(t_{k-1}) x c dt^4 per sample, in m(k),
    # summed in n.
    missed = np.cross(rate(t[:-1]), c) * DT ** 4 / 12.0
    predicted = np.einsum('kij,kj->i', C_true, missed)
    return attitude_error(out.C_m_n[-1], C_true[-1]), predicted


def test_two_sample_coning_misses_the_rate_curvature_three_sample_does_not():
    # For w = a + b t + c t^2 the coning part of one update is 1/12 a x b dt^3 +
    # 1/12 a x c dt^4 + O(dt^5) (a, b, c: the rate, its slope and half its curvature at
    # the interval start). The two-sample form has only the first term: its error after
    # one second is the sum of the second, 5.2e-8 rad here, to the O(dt^5) and third-order
    # Bortz terms (measured 4 percent). The three-sample form has both: measured 4 percent
    # of the two-sample error, what those other terms leave.
    two, predicted = _quadratic_rate_run('two_sample')
    three, _ = _quadratic_rate_run('three_sample')
    assert np.linalg.norm(predicted) > 4e-8
    assert np.linalg.norm(two - predicted) < 0.1 * np.linalg.norm(predicted)
    assert np.linalg.norm(three) < 0.1 * np.linalg.norm(two)


# --------------------------------------------------------------- chunking and the oracle


def _motion_increments(n, rng):
    """
    Increments of a rotating, swaying, accelerating IMU (not a consistent trajectory: both
    implementations only have to agree on the same input).
    """
    _, w, f = turning_swaying_rates(n, DT)
    # A fast spin over 100 samples (0.08 rad a sample) exercises the large-angle branch.
    w[n // 2:n // 2 + 100] += np.array([4.0, -6.0, 2.0])
    noise = rng.standard_normal((2, n, 3))
    return w * DT + 1e-6 * noise[0], f * DT + 1e-4 * noise[1]


@pytest.fixture(scope='module')
def motion():
    rng = np.random.default_rng(20240611)
    dtheta_m, dv_m = _motion_increments(2000, rng)
    initial = NavState(C_m_n=rotation.dcm_from_euler(0.4, 0.05, -0.03),
                       v_n=np.array([8.0, -5.0, 0.0]), latitude=LAT0, longitude=LON0,
                       height=30.0)
    calibration = Calibration(
        gyro_bias=rng.uniform(-1, 1, 3) * 0.01 * DEG_PER_H,
        gyro_scale_factor=rng.uniform(-20, 20, 3) * 1e-6,
        gyro_installation=rng.uniform(-20, 20, 6) * ARCSEC,
        accel_bias=rng.uniform(-100, 100, 3) * MICRO_G,
        accel_scale_factor=rng.uniform(-50, 50, 3) * 1e-6,
        accel_installation=rng.uniform(-20, 20, 6) * ARCSEC)
    return initial, dtheta_m, dv_m, calibration


def _some_rate_steps(n):
    """Gimbal rate changes (6 deg/s, in varied directions) at a few samples."""
    changes = np.zeros((n, 3))
    rows = [0, 5, 6, 500, 999, 1000, 1500]
    directions = np.random.default_rng(8).standard_normal((len(rows), 3))
    changes[rows] = 6.0 * DEG * DT * directions / np.linalg.norm(directions, axis=1)[:, None]
    return changes


@pytest.mark.parametrize('coning', ['two_sample', 'three_sample'])
@pytest.mark.parametrize('with_steps', [False, True])
def test_kernel_matches_pure_python_oracle(motion, with_steps, coning):
    initial, dtheta_m, dv_m, calibration = motion
    steps = _some_rate_steps(dtheta_m.shape[0]) if with_steps else None
    nav = Strapdown(initial=initial, rate_hz=RATE_HZ, calibration=calibration, coning=coning)
    out = nav.run(dtheta_m, dv_m, gimbal_rate_change=steps)
    rows = plain_strapdown(initial, dtheta_m, dv_m, DT, calibration=calibration,
                           gimbal_rate_change=steps,
                           coning=strapdown.CONING_SAMPLES[coning])
    C_oracle = np.array([r[0] for r in rows])
    v_oracle = np.array([r[1] for r in rows])
    lat_oracle = np.array([r[2] for r in rows])
    lon_oracle = np.array([r[3] for r in rows])
    # 2000 updates, each rounding attitude (quaternion vs DCM) at ~2 ulp = 4.4e-16 rad.
    assert np.max(np.abs(attitude_error(out.C_m_n, C_oracle))) < 2000 * 4.4e-16
    # Velocity: the attitude difference (growing to the bound above, 8.8e-13 rad) tilts
    # g for T = 20 s: g T 8.8e-13 / 2 = 8.6e-11 m/s, plus 2000 roundings of ~10 m/s at
    # 1.8e-15 each (3.6e-12 m/s).
    assert_allclose(out.v_n, v_oracle, rtol=0, atol=1e-10)
    # Latitude and longitude: the oracle's plain sums round at half an ulp of L (5.6e-17)
    # or lambda (1.1e-16) per update, the kernel's compensated sums do not: 2000 * 1.1e-16.
    assert_allclose(out.latitude, lat_oracle, rtol=0, atol=2.2e-13)
    assert_allclose(out.longitude, lon_oracle, rtol=0, atol=2.2e-13)
    # The motion moved the vehicle and turned the IMU: the comparison is not trivial.
    assert abs(lat_oracle[-1] - LAT0) * R_M > 50.0
    assert np.max(np.abs(attitude_error(C_oracle[-1], initial.C_m_n))) > 1.0


@pytest.mark.parametrize('chunks', [[2000], [1] * 37 + [1963], [999, 1, 1000], [7] * 285 + [5]])
def test_chunked_runs_equal_one_run_bit_for_bit(motion, chunks):
    initial, dtheta_m, dv_m, calibration = motion
    # Rate steps on chunk boundaries (sample index 999, 1000) and inside chunks.
    steps = _some_rate_steps(dtheta_m.shape[0])
    single = Strapdown(initial=initial, rate_hz=RATE_HZ, calibration=calibration)
    reference = single.run(dtheta_m, dv_m, output_every=3, gimbal_rate_change=steps)
    chunked = Strapdown(initial=initial, rate_hz=RATE_HZ, calibration=calibration)
    outputs, start = [], 0
    for size in chunks:
        part = slice(start, start + size)
        outputs.append(chunked.run(dtheta_m[part], dv_m[part], output_every=3,
                                   gimbal_rate_change=steps[part]))
        start += size
    assert start == dtheta_m.shape[0]
    for name in ('sample', 'time', 'q_m_n', 'v_n', 'latitude', 'longitude'):
        assert_array_equal(np.concatenate([getattr(o, name) for o in outputs]),
                           getattr(reference, name), err_msg=name)
    assert_array_equal(reference.sample, np.arange(3, 2001, 3))
    assert_array_equal(chunked.q_m_n, single.q_m_n)
    assert chunked.sample == single.sample == 2000


def test_empty_run_changes_nothing(motion):
    initial, dtheta_m, dv_m, _ = motion
    nav = Strapdown(initial=initial, rate_hz=RATE_HZ)
    nav.run(dtheta_m[:10], dv_m[:10])
    before = nav.q_m_n
    out = nav.run(np.empty((0, 3)), np.empty((0, 3)))
    assert len(out) == 0 and out.q_m_n.shape == (0, 4)
    assert_array_equal(nav.q_m_n, before)
    assert nav.sample == 10


# ------------------------------------------------------------------ initial errors, checks


def test_perturbed_state_errors():
    true = NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0, longitude=LON0)
    phi = np.array([10.0, -20.0, 30.0]) * ARCSEC
    p = strapdown.perturbed_state(true, attitude_error_n=phi, velocity_error_n=[0.1, -0.2, 0],
                                  latitude_error=1e-6, longitude_error=-2e-6)
    # The attitude error follows nav_errors' convention, to round-off of 3x3 products.
    assert_allclose(attitude_error(p.C_m_n, true.C_m_n), phi, rtol=0, atol=10 * EPS)
    assert_array_equal(p.v_n, [0.1, -0.2, 0.0])
    assert p.latitude == LAT0 + 1e-6 and p.longitude == LON0 - 2e-6


def test_validation():
    good = NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0, longitude=LON0)
    with pytest.raises(StrapdownError, match='rate_hz'):
        Strapdown(initial=good, rate_hz=0.0)
    with pytest.raises(StrapdownError, match='latitude'):
        NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=math.pi / 2, longitude=0.0)
    with pytest.raises(StrapdownError, match='v_n'):
        NavState(C_m_n=C_M_N, v_n=np.zeros(2), latitude=0.0, longitude=0.0)
    with pytest.raises(StrapdownError, match='not orthonormal'):
        Strapdown(initial=NavState(C_m_n=2 * C_M_N, v_n=np.zeros(3), latitude=0.0,
                                   longitude=0.0), rate_hz=RATE_HZ)
    with pytest.raises(StrapdownError, match='reflection'):
        Strapdown(initial=NavState(C_m_n=-C_M_N, v_n=np.zeros(3), latitude=0.0,
                                   longitude=0.0), rate_hz=RATE_HZ)
    with pytest.raises(StrapdownError, match='gyro_bias'):
        Calibration(gyro_bias=[1.0, 2.0])
    nav = Strapdown(initial=good, rate_hz=RATE_HZ)
    with pytest.raises(StrapdownError, match='dtheta_m'):
        nav.run(np.zeros((5, 2)), np.zeros((5, 3)))
    with pytest.raises(StrapdownError, match='same number'):
        nav.run(np.zeros((5, 3)), np.zeros((4, 3)))
    with pytest.raises(StrapdownError, match='non-finite'):
        nav.run(np.full((1, 3), np.nan), np.zeros((1, 3)))
    with pytest.raises(StrapdownError, match='output_every'):
        nav.run(np.zeros((1, 3)), np.zeros((1, 3)), output_every=0)
    with pytest.raises(StrapdownError, match='gimbal_rate_change'):
        nav.run(np.zeros((2, 3)), np.zeros((2, 3)), gimbal_rate_change=np.zeros(2))
    with pytest.raises(StrapdownError, match='gimbal_rate_change'):
        nav.run(np.zeros((2, 3)), np.zeros((2, 3)), gimbal_rate_change=np.zeros((3, 3)))
    with pytest.raises(StrapdownError, match="coning = 'four_sample'"):
        Strapdown(initial=nav.state, rate_hz=RATE_HZ, coning='four_sample')
    # Scalars broadcast to all axes.
    assert_array_equal(Calibration(accel_scale_factor=1e-5).accel_scale_factor, [1e-5] * 3)


@pytest.mark.parametrize('scale_factor, installation, singular', [
    (1e-5, 3e-5, False),
    # Frobenius norm of K + A above the 0.5 of the cheap bound, yet I + K + A = 1.6 I is
    # perfectly conditioned: the SVD must decide, and accept it.
    (0.6, 0.0, False),
    # Near singular (cond about 2e4), far beyond the bound: refused.
    ([-0.99995, 0.0, 0.0], 0.0, True),
    # Singular through the installation angles: rows (1, 1, 0), (1, 1, 0), (0, 0, 1).
    (0.0, [1.0, 0.0, 1.0, 0.0, 0.0, 0.0], True),
])
def test_inverse_matrices_refuse_exactly_the_ill_conditioned(scale_factor, installation,
                                                            singular):
    for triad in ('gyro', 'accel'):
        cal = Calibration(**{f'{triad}_scale_factor': scale_factor,
                             f'{triad}_installation': installation})
        M = dict(zip(('gyro', 'accel'), cal.error_matrices(), strict=True))[triad]
        assert np.array_equal(M, strapdown.error_matrix(getattr(cal, f'{triad}_scale_factor'),
                                                        getattr(cal, f'{triad}_installation')))
        assert (np.linalg.cond(M) > 1e3) == singular
        if singular:
            with pytest.raises(StrapdownError, match=f'{triad} scale factor / installation'):
                cal.inverse_matrices()
        else:
            gyro_inv, accel_inv = cal.inverse_matrices()
            inv = gyro_inv if triad == 'gyro' else accel_inv
            # An inverse to round-off: a few units in the last place, times the condition.
            bound = 8 * np.finfo(float).eps * np.linalg.cond(M)
            assert_allclose(inv @ M, np.eye(3), rtol=0, atol=bound)
            assert_allclose(inv, np.linalg.inv(M), rtol=0, atol=bound * np.max(np.abs(inv)))


def test_calibration_cache_is_read_only_and_left_out_of_pickles():
    cal = Calibration(gyro_scale_factor=[1e-5, 2e-5, 3e-5], accel_installation=1e-5)
    gyro, accel = cal.error_matrices()
    assert cal.error_matrices()[0] is gyro
    assert not gyro.flags.writeable and not accel.flags.writeable
    inverses = cal.inverse_matrices()
    assert cal.inverse_matrices()[1] is inverses[1] and not inverses[1].flags.writeable
    again = pickle.loads(pickle.dumps(cal))
    assert '_error_matrices' not in vars(again) and '_inverse_matrices' not in vars(again)
    assert np.array_equal(again.inverse_matrices()[0], inverses[0])
    assert np.array_equal(again.error_matrices()[1], accel)
    assert not again.error_matrices()[1].flags.writeable
