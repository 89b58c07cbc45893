"""
The error-state filter with the vertical channel integrated: its dv_U and dh states.

Layout, the Up rows of the error dynamics against the free strapdown itself, the height
measurement's update against the Kalman closed form, the free channel held by height
references over hours (where the plain free channel runs away as cosh), the covariances of
the outputs, the settings' checks and the simulated measurements.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
from strapdown_oracle import C_M_N, DT, G0, LAT0, LON0, OMEGA_S2, RATE_HZ

from rins_core import earth, rotation
from rins_core._filter_kernels import gravity_latitude_derivative
from rins_core.aiding import AIDING_STREAMS, SimulatedAiding
from rins_core.filter_nav import HEIGHT, Aiding, FilterNavigator, FilterSettings
from rins_core.ins_filter import (
    ACCEL,
    DH,
    DLAT,
    DV_E,
    DV_N,
    DV_U,
    GYRO,
    NAV_SIZE,
    NAV_SIZE_VERTICAL,
    PHI_E,
    PHI_N,
    ErrorStateFilter,
    FilterError,
    IntervalSums,
    ProcessNoise,
    StateLayout,
    bias_block,
    discretise,
    error_dynamics,
    height_measurement,
    interval_sums,
    process_noise,
    sensor_moments,
    vertical_velocity_block,
)
from rins_core.nav_covariance import ros_covariances
from rins_core.rep103 import C_BASELINK_B
from rins_core.strapdown import NavState, Strapdown
from rins_core.trajectory import Scenario
from rins_core.units import DEG, DEG_PER_H, DEG_PER_SQRT_H, HOUR, MICRO_G


def _layout(vertical=True):
    return StateLayout([bias_block(GYRO, 0.001 * DEG_PER_H), bias_block(ACCEL, 10 * MICRO_G)],
                       vertical=vertical)


def _stationary(n, accel_bias_up=0.0):
    """Exact increments of an IMU at rest at LAT0, height 0, plus an Up accelerometer bias."""
    C_n_m = C_M_N.T
    dtheta_m = C_n_m @ earth.earth_rate_n(LAT0) * DT
    dv_m = C_n_m @ np.array([0.0, 0.0, G0 + accel_bias_up]) * DT
    return np.tile(dtheta_m, (n, 1)), np.tile(dv_m, (n, 1))


def _static_sums(T=1.0, f_n=(0.0, 0.0, G0)):
    """Interval sums of an IMU at rest in attitude C_M_N with specific force f_n."""
    f_m = C_M_N.T @ np.asarray(f_n)
    C_dv = np.einsum('ai,j->aij', C_M_N, f_m) * T
    # Constant integrands: each first moment is T / 2 times its sum.
    return IntervalSums(duration=T, C_dt=C_M_N * T, C_dtheta=np.zeros((3, 3, 3)), C_dv=C_dv,
                        C_dt_moment=C_M_N * T * T / 2, C_dtheta_moment=np.zeros((3, 3, 3)),
                        C_dv_moment=C_dv * T / 2, dv_n=np.asarray(f_n) * T)


def test_layout_places_the_vertical_states_after_the_position():
    held, vertical = _layout(False), _layout(True)
    assert held.nav_size == NAV_SIZE and not held.vertical and not held.has('vertical')
    assert held.index('gyro_bias') == slice(7, 10) and held.size == 13
    assert vertical.nav_size == NAV_SIZE_VERTICAL == 9
    assert vertical.labels()[DV_U] == 'dv_U' and vertical.labels()[DH] == 'dh'
    assert vertical.index('vertical') == slice(DV_U, DH + 1)
    assert vertical.index('gyro_bias') == slice(9, 12) and vertical.size == 15
    # The held layout is what it was: the filter settings' default.
    assert FilterSettings().layout().nav_size == NAV_SIZE
    with pytest.raises(FilterError, match="'vertical_velocity'"):
        StateLayout([vertical_velocity_block(0.01, 0.0)], vertical=True)


def test_error_dynamics_up_rows_and_the_held_entries():
    T = 1.0
    f_n = np.array([0.3, -0.2, G0])  # a tilted specific force, so both attitude terms show
    sums = _static_sums(T, f_n)
    v = np.array([3.0, -4.0])
    lat, h = LAT0, 50.0
    A = error_dynamics(_layout(True), sums, latitude=lat, height=h, v_n=v)
    A_held = error_dynamics(_layout(False), sums, latitude=lat, height=h, v_n=v)
    # The held layout's entries are the same numbers, the sensor columns moved by two.
    assert np.array_equal(A[:NAV_SIZE, :NAV_SIZE], A_held[:NAV_SIZE, :NAV_SIZE])
    assert np.array_equal(A[:NAV_SIZE, NAV_SIZE_VERTICAL:], A_held[:NAV_SIZE, NAV_SIZE:])
    R_M, R_N = (float(r) for r in earth.radii_of_curvature(lat))
    rm, rn = R_M + h, R_N + h
    W, s, c = earth.OMEGA_IE, math.sin(lat), math.cos(lat)
    # Closed forms, to round-off of a few operations.
    tol = dict(rtol=1e-12, atol=1e-18)
    assert_allclose(A[DH, DV_U], T, **tol)
    assert_allclose(A[DV_U, DH], earth.vertical_gravity_gradient(lat, h) * T, **tol)
    assert_allclose([A[DV_U, PHI_E], A[DV_U, PHI_N]], [-f_n[1] * T, f_n[0] * T], **tol)
    assert_allclose(A[DV_U, DV_E], (2 * W * c + 2 * v[0] / rn) * T, **tol)
    assert_allclose(A[DV_U, DV_N], 2 * v[1] / rm * T, **tol)
    # Gravity's change with latitude, against a central difference of normal_gravity (its
    # round-off: 2e-16 g / 1e-6 rad = 2e-9 of 0.045 m/s^2 per rad).
    dg_dlat = float(earth.normal_gravity(lat + 1e-6, h) - earth.normal_gravity(lat - 1e-6, h)
                    ) / 2e-6
    assert_allclose(gravity_latitude_derivative(lat, h), dg_dlat, rtol=1e-6)
    assert_allclose(A[DV_U, DLAT], (-2 * W * s * v[0] - dg_dlat) * T, rtol=1e-6)
    assert_allclose(A[DV_E, DV_U], -(2 * W * c + v[0] / rn) * T, **tol)
    assert_allclose(A[DV_N, DV_U], -v[1] / rm * T, **tol)
    # The accelerometer biases act on dv_U through the Up row of C_m_n; the gyros do not.
    ab = _layout(True).index('accel_bias')
    gb = _layout(True).index('gyro_bias')
    assert_allclose(A[DV_U, ab], C_M_N[2] * T, **tol)
    assert np.all(A[DV_U, gb] == 0.0) and np.all(A[DH, NAV_SIZE_VERTICAL:] == 0.0)
    # The accelerometer noise drives dv_U as it drives dv_E and dv_N.
    noise = ProcessNoise(gyro_arw=np.full(3, 1e-6), accel_vrw=np.array([1e-5, 2e-5, 3e-5]))
    Q = process_noise(_layout(True), sums, noise)
    Q_held = process_noise(_layout(False), sums, noise)
    assert np.array_equal(Q[:NAV_SIZE, :NAV_SIZE], Q_held[:NAV_SIZE, :NAV_SIZE])
    vel = [DV_E, DV_N, DV_U]
    expected = C_M_N @ np.diag(noise.accel_vrw**2) @ C_M_N.T
    assert_allclose(Q[np.ix_(vel, vel)], expected, rtol=1e-12, atol=1e-25)
    assert Q[DH, DH] == 0.0


def test_linear_model_follows_the_free_strapdown():
    # From a height error of 1 m and an Up accelerometer bias of 10 micro-g the free channel
    # grows as cosh (to 103 m in 1200 s); the filter's transition, built from the strapdown's
    # own interval sums, follows it. Left over: the change of omega_s^2 with the height
    # (6 h / R: 1e-4 at 103 m) and Phi = I + A + A^2 / 2 (1e-9 a step). Measured with a term
    # removed from A: without the Coriolis coupling of dv_U and dv_E 1.6e-3 off, without
    # the gravity gradient 47 %.
    b = 10.0 * MICRO_G
    seconds = 1200
    nav = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0,
                                     longitude=LON0, height=1.0), rate_hz=RATE_HZ,
                    vertical_channel='free')
    dtheta, dv = _stationary(round(seconds * RATE_HZ), accel_bias_up=b)
    out, epochs = nav.run_with_interval_sums(dtheta, dv, interval=100, full=False,
                                             output_every=100)
    layout = _layout(True)
    x = np.zeros(layout.size)
    x[DH] = 1.0
    x[layout.index('accel_bias')] = C_M_N.T @ np.array([0.0, 0.0, b])
    linear = []
    for e in range(len(epochs)):
        sums = IntervalSums.from_flat(epochs.sums[e], 1.0)
        A = error_dynamics(layout, sums, latitude=float(epochs.latitude[e]), height=0.0,
                           v_n=epochs.v_n[e])
        Phi, _ = discretise(A, np.zeros_like(A), 1.0, B=sensor_moments(layout, sums),
                            nav_size=layout.nav_size)
        x = Phi @ x
        linear.append(x.copy())
    linear = np.array(linear)
    assert out.height[-1] > 100.0
    assert_allclose(out.height, linear[:, DH], rtol=3e-4)
    assert_allclose(out.v_n[:, 2], linear[:, DV_U], rtol=3e-4, atol=1e-9)
    # The East velocity the Coriolis term drives (-2 Omega cos L dv_U): 1.6 mm/s at the end.
    assert_allclose(out.v_n[:, 0], linear[:, DV_E], rtol=2e-3, atol=1e-7)


def test_height_update_is_the_kalman_closed_form():
    # No prior error, white accelerometer noise q = N^2 for t = E T: the vertical pair is the
    # integrated random walk with the gravity gradient, x'' = omega_s^2 x + w:
    # P_vv = q t (1 + omega_s^2 t^2 / 3), P_hv = q t^2 / 2 (1 + omega_s^2 t^2 / 3),
    # P_hh = q t^3 / 3 + q omega_s^2 t^5 / 15, the first-order terms of the sinh / cosh
    # integrals (2.5e-4 and 4.1e-4 of the whole at 20 s), and the trapezoidal Q_d adds
    # q T^3 E / 6 to P_hh (1.2e-3; exact for the other two). A height fix of sigma r then
    # leaves r^2 P_hh / (P_hh + r^2) and P_vv - P_hv^2 / (P_hh + r^2).
    layout = _layout(True)
    N = 1.0 * MICRO_G  # (m/s)/sqrt(s): 1 micro-g/sqrt(Hz)
    noise = ProcessNoise(gyro_arw=np.zeros(3), accel_vrw=np.full(3, N))
    P0 = np.zeros((layout.size, layout.size))
    kalman = ErrorStateFilter(layout, P0)
    T, E = 1.0, 20
    sums = np.tile(_static_sums(T).flat(), (E, 1))
    kalman.time_update(sums, duration=T, latitude=np.full(E, LAT0), v_e=np.zeros(E),
                       v_north=np.zeros(E), height=0.0, noise=noise)
    q, t, w2 = N**2, E * T, OMEGA_S2
    P_vv = q * t * (1 + w2 * t**2 / 3)
    P_hv = q * t**2 / 2 * (1 + w2 * t**2 / 3)
    P_hh = q * T**3 * (E**3 / 3 + E / 6) + q * w2 * t**5 / 15
    # Left over: the second-order terms (omega_s t)^4 (1.5e-6) and the Coriolis coupling
    # with dv_E (0.26 % of the first-order term, 1e-6).
    assert_allclose(kalman.P[DV_U, DV_U], P_vv, rtol=1e-5)
    assert_allclose(kalman.P[DH, DV_U], P_hv, rtol=1e-5)
    assert_allclose(kalman.P[DH, DH], P_hh, rtol=1e-5)
    r = math.sqrt(P_hh)  # a fix as good as the prior: the variance halves
    before = kalman.P.copy()
    kalman.update(np.zeros(1), height_measurement(layout.size), np.array([[r**2]]))
    S = before[DH, DH] + r**2
    assert_allclose(kalman.P[DH, DH], r**2 * before[DH, DH] / S, rtol=1e-12)
    assert_allclose(kalman.P[DV_U, DV_U], before[DV_U, DV_U] - before[DH, DV_U]**2 / S,
                    rtol=1e-12)
    assert_allclose(kalman.P[DH, DH], P_hh / 2, rtol=1e-5)


def _settings(**changes):
    base = dict(start='align', coarse_align_duration_s=60.0, align_duration_s=300.0,
                gyro_arw=0.0003 * DEG_PER_SQRT_H, accel_vrw=1.0 * MICRO_G,
                gyro_bias_sigma=0.001 * DEG_PER_H, accel_bias_sigma=10 * MICRO_G,
                coarse_level_sigma=60 * DEG / 3600, coarse_heading_sigma=1.0 * DEG,
                vertical_channel='free', aiding=(Aiding(HEIGHT, 10.0, 1.0),),
                record_every_s=10.0, covariance_every_s=60.0)
    base.update(changes)
    return FilterSettings(**base)


def _height_source(sigma, seed=3):
    rng = np.random.default_rng(seed)

    def source(kind, k):
        if kind == 'zero_velocity':
            return rng.standard_normal(3) * 0.01
        if kind == 'mooring_position':
            return np.array([LAT0, LON0, rng.standard_normal() * 1.0])
        assert kind == HEIGHT
        return np.array([rng.standard_normal() * sigma])
    return source


def test_free_channel_with_height_aiding_stays_bounded_for_hours():
    # An Up accelerometer bias of 10 micro-g (the filter's prior sigma) drives the plain
    # free channel to 8.7 km in an hour. With the filter (start: align, 5 min at rest, then
    # a 1 m height fix every 10 s) the height error stays within its 3-sigma and below
    # 1.5 m for 3 hours, and the bias is estimated. (Without the dg/dL term in the Up row
    # this failed: the km of latitude error that the poorly aligned heading makes in hours
    # change gravity by a micro-g, and v_U went to 4 sigma.)
    b = 10.0 * MICRO_G
    n = round((300.0 + 3 * HOUR) * RATE_HZ)
    dtheta, dv = _stationary(n, accel_bias_up=b)
    nav = FilterNavigator(settings=_settings(), rate_hz=RATE_HZ, latitude=LAT0,
                          longitude=LON0, height=0.0, calibration=None,
                          aiding_source=_height_source(1.0))
    out = nav.run(dtheta, dv, output_every=1000)
    records = nav.take_records()
    sigma_h = records.sigma[:, DH]
    at = np.searchsorted(records.sample, out.sample)
    assert np.all(records.sample[at] == out.sample)
    dh = out.height  # the truth is at height 0
    assert np.all(np.abs(dh) <= 3.0 * sigma_h[at])
    assert np.max(np.abs(dh)) < 1.5
    # Steady: the filter's sigma after an hour stays put (no cosh growth of the covariance).
    late = records.sample > (300.0 + HOUR) * RATE_HZ
    assert np.max(sigma_h[late]) < 1.0 and np.ptp(sigma_h[late]) < 0.2
    # The Up bias is what the height measurements see: estimated to a few percent (its
    # sigma along Up, C_m_n[U] P C_m_n[U]^T; the horizontal ones stay near their prior).
    estimated = (C_M_N @ nav.calibration.accel_bias)[2]
    ab = nav.layout.index('accel_bias')
    sigma_up = math.sqrt(C_M_N[2] @ nav.kalman.P[ab, ab] @ C_M_N[2])
    assert abs(estimated - b) < 3.0 * sigma_up and sigma_up < 0.1 * b
    # Without the filter the same increments run away.
    plain = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0,
                                       longitude=LON0, height=0.0), rate_hz=RATE_HZ,
                      vertical_channel='free')
    assert plain.run(dtheta[:round(HOUR * RATE_HZ)], dv[:round(HOUR * RATE_HZ)],
                     output_every=round(HOUR * RATE_HZ)).height[-1] > 8000.0


def test_output_covariances_take_the_vertical_states():
    layout = _layout(True)
    rng = np.random.default_rng(5)
    B = rng.standard_normal((layout.size, layout.size)) * 1e-3
    P = B @ B.T
    C_b_n = rotation.dcm_from_euler(40.0 * DEG, 1.0 * DEG, -2.0 * DEG)
    kw = dict(latitude=LAT0, height=0.0, origin=(LAT0, LON0, 0.0), C_b_n=C_b_n,
              v_n=np.array([1.0, 2.0, 0.1]), C_m_b=np.eye(3), w_im_m=np.zeros(3),
              gyro_arw=np.zeros(3), dt=0.01, height_sigma=7.0, vertical_velocity_sigma=7.0)
    pose, twist, fix = ros_covariances(P, layout, **kw)
    # z and U are dh (the held sigmas unused), correlated with the horizontal position.
    assert pose[2, 2] == pytest.approx(P[DH, DH], rel=1e-14)
    assert fix[2, 2] == pytest.approx(P[DH, DH], rel=1e-14)
    R_M, _ = (float(r) for r in earth.radii_of_curvature(LAT0))
    assert fix[1, 2] == pytest.approx(R_M * P[DLAT, DH], rel=1e-12)
    # The linear twist: C_n_b dv (with dv_U) - C_n_b [v x] phi, in base_link.
    only_up = np.zeros_like(P)
    only_up[DV_U, DV_U] = 0.04
    _, twist_up, _ = ros_covariances(only_up, layout, **kw)
    u = C_BASELINK_B.T @ C_b_n.T[:, 2]
    assert_allclose(twist_up[:3, :3], 0.04 * np.outer(u, u), rtol=1e-12, atol=1e-18)
    # The held layout keeps adding its configured sigmas.
    held = _layout(False)
    keep = [i for i in range(layout.size) if i not in (DV_U, DH)]
    pose_h, _, fix_h = ros_covariances(P[np.ix_(keep, keep)], held, **kw)
    assert pose_h[2, 2] == pytest.approx(49.0) and fix_h[2, 2] == pytest.approx(49.0)


def test_settings_checks_name_the_parameter():
    with pytest.raises(FilterError, match="vertical_channel = 'damped': allowed with the "
                       'Kalman filter: held, free'):
        FilterSettings(vertical_channel='damped')
    with pytest.raises(FilterError, match="height aiding: allowed only with vertical_channel "
                       "'free'"):
        FilterSettings(aiding=(Aiding(HEIGHT, 1.0, 1.0),))
    with pytest.raises(FilterError, match='vertical_measurement = True'):
        FilterSettings(vertical_channel='free', vertical_measurement=True)
    nav = FilterNavigator(settings=_settings(vertical_channel='held', aiding=()),
                          rate_hz=RATE_HZ, latitude=LAT0, longitude=LON0, height=0.0,
                          calibration=None, aiding_source=_height_source(1.0))
    with pytest.raises(FilterError, match="measurement 'height': allowed only"):
        nav.add_measurement(HEIGHT, 100000, [0.0], [1.0])


def test_simulated_aiding_of_the_vertical_channel():
    # The free channel's mooring measurements have the Up velocity and the height; the
    # height reference draws from its own stream (spawn key 107), the truth plus noise.
    scenario = Scenario()
    lat, lon, h = (float(x) for x in scenario.position(0.0))
    free = SimulatedAiding(scenario, _settings(), RATE_HZ, 7)
    held = SimulatedAiding(scenario, _settings(vertical_channel='held', aiding=()), RATE_HZ, 7)
    assert free('zero_velocity', 100).shape == (3,)
    assert held('zero_velocity', 100).shape == (2,)
    mooring = free('mooring_position', 100)
    assert mooring.shape == (3,) and abs(mooring[2] - h) < 6.0  # 6 sigma of 1 m
    assert held('mooring_position', 100).shape == (2,)
    rng = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(AIDING_STREAMS[HEIGHT],)))
    expected = h + rng.standard_normal(2)  # sigma 1 m
    assert_allclose([free(HEIGHT, 1000)[0], free(HEIGHT, 2000)[0]], expected, rtol=0.0,
                    atol=1e-12)
    assert len(set(AIDING_STREAMS.values())) == len(AIDING_STREAMS)


def test_compiled_time_updates_equal_the_dense_recursion():
    # The structured kernels (navigation rows 9 instead of 7) against P <- Phi P Phi^T + Q_d
    # with the dense A of error_dynamics, epoch by epoch and grouped; turning, tilted sums
    # so that every Up-row term is non-zero.
    layout = StateLayout([bias_block(GYRO, 1e-8), bias_block(ACCEL, 1e-4)], vertical=True)
    rng = np.random.default_rng(13)
    E = 23
    rows = []
    for _ in range(E):
        q = rotation.quat_from_rotvec(np.cumsum(rng.standard_normal((101, 3)) * 1e-3, axis=0)
                                      + rng.standard_normal(3))
        dv = rng.standard_normal((100, 3)) * 1e-3 + [0.0, 0.0, G0 * DT]
        rows.append(interval_sums(q, rng.standard_normal((100, 3)) * 1e-3, dv, DT).flat())
    rows = np.array(rows)
    lat = np.full(E, 0.53)
    v = rng.standard_normal((E, 2))
    noise = ProcessNoise(gyro_arw=np.array([1e-7, 2e-7, 1.5e-7]),
                         accel_vrw=np.array([1e-5, 2e-5, 3e-5]))
    B = rng.standard_normal((layout.size, layout.size))
    P0 = (B @ B.T + np.eye(layout.size)) * 1e-8
    dense = P0.copy()
    for e in range(E):
        sums = IntervalSums.from_flat(rows[e], 1.0)
        A = error_dynamics(layout, sums, latitude=float(lat[e]), height=5.0, v_n=v[e])
        Phi, Qd = discretise(A, process_noise(layout, sums, noise), 1.0,
                             B=sensor_moments(layout, sums), nav_size=layout.nav_size)
        dense = Phi @ dense @ Phi.T + Qd
    each = ErrorStateFilter(layout, P0)
    each.time_update(rows, duration=1.0, latitude=lat, v_e=v[:, 0], v_north=v[:, 1],
                     height=5.0, noise=noise)
    grouped = ErrorStateFilter(layout, P0)
    apply = np.zeros(E, dtype=bool)
    apply[[6, 7, 22]] = True
    grouped.time_update(rows, duration=1.0, latitude=lat, v_e=v[:, 0], v_north=v[:, 1],
                        height=5.0, noise=noise, apply=apply)
    # Round-off of 23 steps of O(n) sums in another order.
    scale = float(np.max(np.abs(dense)))
    assert_allclose(each.P, dense, rtol=0.0, atol=1e-12 * scale)
    assert_allclose(grouped.P, dense, rtol=0.0, atol=1e-12 * scale)
    # The vertical pair moved: not a test of untouched entries.
    assert abs(dense[DH, DH] - P0[DH, DH]) > 1e-3 * P0[DH, DH]
