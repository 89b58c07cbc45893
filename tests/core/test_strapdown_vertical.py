"""The strapdown's integrated vertical channel (free, damped) against closed forms."""

import math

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
    OMEGA_S2,
    RATE_HZ,
    plain_strapdown,
    turning_swaying_rates,
)

from rins_core import earth, rotation
from rins_core.strapdown import (
    NavState,
    Strapdown,
    StrapdownError,
    damped_height_noise_sigma,
    damped_vertical_gains,
)
from rins_core.units import HOUR, MICRO_G

OMEGA_S = math.sqrt(OMEGA_S2)


def _stationary(accel_bias_up=0.0):
    """Exact increments of an IMU at rest at LAT0, height 0, plus an Up accelerometer bias."""
    C_n_m = C_M_N.T
    dtheta_m = C_n_m @ earth.earth_rate_n(LAT0) * DT
    dv_m = C_n_m @ np.array([0.0, 0.0, G0 + accel_bias_up]) * DT
    return dtheta_m, dv_m


def _run(mode, *, seconds, height0=0.0, accel_bias_up=0.0, every=100, tau=100.0,
         reference=None, chunk=60000):
    nav = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0,
                                     longitude=LON0, height=height0), rate_hz=RATE_HZ,
                    vertical_channel=mode, vertical_time_constant_s=tau)
    dtheta_m, dv_m = _stationary(accel_bias_up)
    n = round(seconds * RATE_HZ)
    outs = []
    for k0 in range(0, n, chunk):
        m = min(chunk, n - k0)
        ref = None if reference is None else reference(np.arange(k0 + 1, k0 + m + 1))
        outs.append(nav.run(np.tile(dtheta_m, (m, 1)), np.tile(dv_m, (m, 1)),
                            output_every=every, height_reference=ref))
    return nav, {
        'time': np.concatenate([o.time for o in outs]),
        'height': np.concatenate([o.height for o in outs]),
        'v_n': np.concatenate([o.v_n for o in outs]),
        'dlat': np.concatenate([o.latitude for o in outs]) - LAT0,
    }


def test_gravity_gradient_is_the_derivative_of_normal_gravity():
    # Central difference over +-1 m of a quadratic in h: exact but for round-off of g
    # (1e-15 * 9.8 / 1 m = 1e-14 1/s^2 against 3.1e-6).
    for h in (0.0, 1000.0):
        numeric = -(float(earth.normal_gravity(LAT0, h + 1.0))
                    - float(earth.normal_gravity(LAT0, h - 1.0))) / 2.0
        assert earth.vertical_gravity_gradient(LAT0, h) == pytest.approx(numeric, rel=1e-8)
    # About 2 g / R with R the mean radius; the flattening and centrifugal terms add 0.3 %.
    assert OMEGA_S2 == pytest.approx(2.0 * G0 / 6371000.0, rel=5e-3)
    assert 1.0 / OMEGA_S == pytest.approx(570.0, abs=5.0)


def test_held_is_the_default_and_free_channel_error_free_stays_put():
    dtheta_m, dv_m = _stationary()
    n = 3000
    outs = {}
    for mode in (None, 'held', 'free', 'damped'):
        kw = {} if mode is None else {'vertical_channel': mode}
        nav = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=[0.0, 0.0, 0.3], latitude=LAT0,
                                         longitude=LON0, height=0.0), rate_hz=RATE_HZ, **kw)
        outs[mode] = nav.run(np.tile(dtheta_m, (n, 1)), np.tile(dv_m, (n, 1)),
                             output_every=100)
    for field in ('q_m_n', 'v_n', 'latitude', 'longitude', 'height'):
        assert_array_equal(getattr(outs[None], field), getattr(outs['held'], field))
    assert np.all(outs['held'].v_n[:, 2] == 0.0)
    # The integrated channels take the initial v_U = 0.3 m/s: over 30 s the height rises
    # by 0.3 t (plus omega_s^2 0.3 t^3 / 6 = 4e-3 m), the damped one identically without a
    # reference.
    assert_allclose(outs['free'].height, 0.3 * outs['free'].time
                    * (1.0 + OMEGA_S2 * outs['free'].time ** 2 / 6.0), rtol=1e-4)
    assert_array_equal(outs['free'].height, outs['damped'].height)


# State of the linear error model of a stationary INS with the vertical channel free.
PHI_E, PHI_N, PHI_U, DV_E, DV_N, DV_U, D_LAT, D_LON, D_H = range(9)
OMEGA_C = earth.OMEGA_IE * math.cos(LAT0)
# The vertical channel with its Coriolis coupling: v_E' = -2 Omega cos L v_U puts
# 2 Omega cos L v_E = -4 (Omega cos L)^2 (h - h0) back into h'', a 0.5 % smaller rate.
OMEGA_V = math.sqrt(OMEGA_S2 - 4.0 * OMEGA_C ** 2)


def _free_error_model(accel_bias_up):
    """
    F and u of x' = F x + u, the phi-angle error equations (ENU) of a stationary INS with
    the vertical channel integrated: those of test_strapdown._stationary_error_model plus
    dv_U' = 2 Omega cos L dv_E + omega_s^2 dh - (dg/dL) dL + b_U, dh' = dv_U, and the
    -2 Omega cos L dv_U of -2 w_ie_n x dv in the East row.
    """
    R_M, R_N = (float(r) for r in earth.radii_of_curvature(LAT0))
    W, sL, cL = earth.OMEGA_IE, math.sin(LAT0), math.cos(LAT0)
    F = np.zeros((9, 9))
    F[PHI_E, PHI_U], F[PHI_E, PHI_N] = -W * cL, W * sL
    F[PHI_N, PHI_E], F[PHI_U, PHI_E] = -W * sL, W * cL
    F[PHI_E, DV_N] = -1.0 / R_M
    F[PHI_N, D_LAT], F[PHI_N, DV_E] = -W * sL, 1.0 / R_N
    F[PHI_U, D_LAT], F[PHI_U, DV_E] = W * cL, math.tan(LAT0) / R_N
    F[DV_E, PHI_N], F[DV_N, PHI_E] = -G0, G0
    F[DV_E, DV_N], F[DV_N, DV_E] = 2.0 * W * sL, -2.0 * W * sL
    F[DV_E, DV_U], F[DV_U, DV_E] = -2.0 * W * cL, 2.0 * W * cL
    dg_dlat = (float(earth.normal_gravity(LAT0 + 1e-6)) - float(earth.normal_gravity(
        LAT0 - 1e-6))) / 2e-6
    F[DV_U, D_H], F[DV_U, D_LAT] = OMEGA_S2, -dg_dlat
    F[D_LAT, DV_N], F[D_LON, DV_E], F[D_H, DV_U] = 1.0 / R_M, 1.0 / (R_N * cL), 1.0
    u = np.zeros(9)
    u[DV_U] = accel_bias_up
    return F, u


def _linear_solution(F, u, x0, *, step, n_steps):
    """Exact solution of x' = F x + u at step, 2 step, ... (augmented expm)."""
    n = F.shape[0]
    F_aug = np.zeros((n + 1, n + 1))
    F_aug[:n, :n] = F
    F_aug[:n, n] = u
    transition = scipy.linalg.expm(F_aug * step)
    x = np.append(np.asarray(x0, dtype=np.float64), 1.0)
    out = np.empty((n_steps, n))
    for j in range(n_steps):
        x = transition @ x
        out[j] = x[:n]
    return out


def test_free_channel_initial_height_error_grows_as_cosh():
    # dh'' = omega_s^2 dh: about dh0 cosh(omega_s t), 276 m from 1 m after an hour.
    _, r = _run('free', seconds=HOUR, height0=1.0)
    t = r['time']
    # The linear error model: what is left is second order, the change of omega_s^2 with
    # the height (6 h / A relative: 2.6e-4 at 276 m, 1e-4 weighted over the growth), and
    # the integration error (O((omega_s dt)^2) = 3e-10). A missing gravity-gradient or
    # Coriolis term costs 5e-3 (below).
    x0 = np.zeros(9)
    x0[D_H] = 1.0
    F, u = _free_error_model(0.0)
    linear = _linear_solution(F, u, x0, step=1.0, n_steps=len(t))
    assert_allclose(r['height'], linear[:, D_H], rtol=3e-4)
    assert_allclose(r['v_n'][:, 2], linear[:, DV_U], rtol=3e-4, atol=1e-9)
    # The closed form of the coupled pair h, v_E: (h0 - p) cosh(omega_v t) + p with the
    # constant p = -4 (Omega cos L)^2 h0 / omega_v^2; the Schuler loop, left out, holds v_E
    # back: 3e-3 at the end (measured 2.5e-3).
    p = -4.0 * OMEGA_C ** 2 / OMEGA_V ** 2
    assert_allclose(r['height'], (1.0 - p) * np.cosh(OMEGA_V * t) + p, rtol=3e-3)
    # Against plain cosh(omega_s t) it is 0.85 % low after an hour: the coupling matters.
    assert r['height'][-1] / math.cosh(OMEGA_S * HOUR) == pytest.approx(0.9915, abs=1e-3)


def test_free_channel_accelerometer_bias_response():
    # dh'' = omega_s^2 dh + b: about b / omega_s^2 (cosh(omega_s t) - 1), 8.7 km after an
    # hour for 10 micro-g.
    b = 10.0 * MICRO_G
    _, r = _run('free', seconds=HOUR, accel_bias_up=b)
    t = r['time']
    F, u = _free_error_model(b)
    linear = _linear_solution(F, u, np.zeros(9), step=1.0, n_steps=len(t))
    # The height reaches 8.7 km: the change of omega_s^2 with it (6 h / A = 8e-3 at the end,
    # about 3e-3 weighted over the growth) is what the linear model misses; 10 minutes in,
    # at 19 m, only 2e-5 of it.
    assert_allclose(r['height'], linear[:, D_H], rtol=5e-3, atol=1e-9)
    early = t <= 600.0
    assert_allclose(r['height'][early], linear[early, D_H], rtol=5e-5, atol=1e-9)
    closed = b / OMEGA_V ** 2 * (np.cosh(OMEGA_V * t) - 1.0)
    assert_allclose(r['height'], closed, rtol=5e-3, atol=1e-9)


def test_damped_channel_removes_a_constant_accelerometer_bias():
    # With a true reference the height error obeys (s + 1/tau)^3 dh = b (a step), so
    # dh(t) = b t^2 exp(-t / tau) / 2 and the loop's a_c -> b: no steady height error.
    b = 10.0 * MICRO_G
    tau = 100.0
    nav, r = _run('damped', seconds=3000.0, accel_bias_up=b, tau=tau,
                  reference=lambda k: np.where(k % 100 == 0, 0.0, np.nan))
    t = r['time']
    expected = b * t ** 2 * np.exp(-t / tau) / 2.0
    # Euler steps of the loop terms (O(dt / tau) = 1e-4 relative) and the Coriolis coupling
    # with v_E (below): 3.1e-4 of the 0.27 m peak at t = 2 tau measured.
    assert np.max(np.abs(r['height'] - expected)) < 1e-3 * np.max(expected)
    assert np.max(expected) == pytest.approx(b * 2.0 * tau ** 2 * math.exp(-2.0), rel=1e-3)
    # Steady state, 30 time constants on (b t^2 exp(-30) / 2 = 4e-8 m): what is left is the
    # loop following the Coriolis term 2 Omega cos L v_E of the East velocity the transient
    # left (4e-8 m/s^2, turning at the Schuler rate): at most its rate over k3, 5e-5 m.
    assert abs(r['height'][-1]) < 1e-4
    # a_c has taken the whole Up specific-force error, the bias and that Coriolis term
    # (their sum to 1e-6 measured, the Coriolis part 4.5e-4 of b).
    coriolis = 2.0 * OMEGA_C * r['v_n'][-1, 0]
    assert nav.vertical_accel_correction == pytest.approx(b + coriolis, rel=1e-5)


def test_damped_gains_place_a_triple_pole():
    tau = 80.0
    k1, k2, k3 = damped_vertical_gains(tau, latitude=LAT0, height=0.0)
    # Characteristic polynomial s^3 + k1 s^2 + (k2 - omega_s^2) s + k3 of the error loop.
    roots = np.roots([1.0, k1, k2 - OMEGA_S2, k3])
    assert_allclose(roots, -1.0 / tau, rtol=1e-4)  # a triple root is found to ~eps^(1/3)


def test_damped_channel_is_free_before_the_first_reference():
    # Without references the damped channel is the free one, bit for bit.
    _, free = _run('free', seconds=60.0, height0=1.0)
    _, damped = _run('damped', seconds=60.0, height0=1.0)
    assert_array_equal(free['height'], damped['height'])


def test_correct_and_validation():
    nav = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0,
                                     longitude=LON0), rate_hz=RATE_HZ,
                    vertical_channel='free')
    nav.correct(velocity_error_n=[0.0, 0.0, 0.5], height_error=2.0)
    assert nav.height == -2.0
    assert nav.v_n[2] == -0.5
    held = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0,
                                      longitude=LON0), rate_hz=RATE_HZ)
    with pytest.raises(StrapdownError, match='height_error'):
        held.correct(height_error=1.0)
    with pytest.raises(StrapdownError, match="vertical_channel = 'baro'.*'held', 'free'"):
        Strapdown(initial=held.state, rate_hz=RATE_HZ, vertical_channel='baro')
    with pytest.raises(StrapdownError, match='vertical_time_constant_s = 0.0'):
        Strapdown(initial=held.state, rate_hz=RATE_HZ, vertical_channel='damped',
                  vertical_time_constant_s=0.0)
    with pytest.raises(StrapdownError, match='height_reference: expected shape'):
        nav.run(np.zeros((2, 3)), np.zeros((2, 3)), height_reference=np.zeros(3))


def _motion(n):
    """Increments of a turning, swaying IMU with a varying specific force."""
    _, w, f = turning_swaying_rates(n, DT)
    return w * DT, f * DT


def _references(n, rng):
    # A reference every 50 samples, 2 m of noise about 25 m: the loop works hard.
    ref = np.full(n, np.nan)
    ref[49::50] = 25.0 + 2.0 * rng.standard_normal(len(ref[49::50]))
    return ref


@pytest.mark.parametrize('mode', ['free', 'damped'])
def test_vertical_kernel_matches_pure_python_oracle(mode):
    n = 2000
    dtheta_m, dv_m = _motion(n)
    initial = NavState(C_m_n=rotation.dcm_from_euler(0.4, 0.05, -0.03),
                       v_n=np.array([8.0, -5.0, 0.7]), latitude=LAT0, longitude=LON0,
                       height=30.0)
    reference = _references(n, np.random.default_rng(5))
    tau = 5.0  # a fast loop, so that 20 s exercise it
    nav = Strapdown(initial=initial, rate_hz=RATE_HZ, vertical_channel=mode,
                    vertical_time_constant_s=tau)
    out = nav.run(dtheta_m, dv_m, height_reference=reference)
    rows = plain_strapdown(initial, dtheta_m, dv_m, DT, vertical=mode, gains=nav.vertical_gains,
                           reference=reference)
    v = np.array([r[1] for r in rows])
    h = np.array([r[4] for r in rows])
    # As test_strapdown's oracle test: attitude round-off tilting g (8.6e-11 m/s) and 2000
    # roundings of ~10 m/s (3.6e-12 m/s); the height integrates that velocity difference
    # over 20 s (2e-9 m) and rounds 2000 times at an ulp of 30 m (7e-15 m).
    assert_allclose(out.v_n, v, rtol=0, atol=1e-10)
    assert_allclose(out.height, h, rtol=0, atol=2e-9)
    assert_allclose(out.latitude, [r[2] for r in rows], rtol=0, atol=2.2e-13)
    assert_allclose(out.longitude, [r[3] for r in rows], rtol=0, atol=2.2e-13)
    # Not trivial: the channel moved, and the damped one differs from the free one.
    assert abs(h[-1] - 30.0) > 5.0
    if mode == 'damped':
        free = Strapdown(initial=initial, rate_hz=RATE_HZ, vertical_channel='free')
        assert abs(free.run(dtheta_m, dv_m).height[-1] - h[-1]) > 1.0


@pytest.mark.parametrize('chunks', [[2000], [1] * 37 + [1963], [999, 1, 1000]])
def test_damped_chunked_runs_equal_one_run_bit_for_bit(chunks):
    n = 2000
    dtheta_m, dv_m = _motion(n)
    initial = NavState(C_m_n=rotation.dcm_from_euler(0.4, 0.05, -0.03), v_n=np.zeros(3),
                       latitude=LAT0, longitude=LON0, height=10.0)
    reference = _references(n, np.random.default_rng(6))

    def make():
        return Strapdown(initial=initial, rate_hz=RATE_HZ, vertical_channel='damped',
                         vertical_time_constant_s=5.0)
    single = make()
    expected = single.run(dtheta_m, dv_m, output_every=3, height_reference=reference)
    chunked = make()
    outputs, start = [], 0
    for size in chunks:
        part = slice(start, start + size)
        outputs.append(chunked.run(dtheta_m[part], dv_m[part], output_every=3,
                                   height_reference=reference[part]))
        start += size
    for name in ('q_m_n', 'v_n', 'latitude', 'longitude', 'height'):
        assert_array_equal(np.concatenate([getattr(o, name) for o in outputs]),
                           getattr(expected, name), err_msg=name)
    assert chunked.vertical_accel_correction == single.vertical_accel_correction != 0.0


def test_damped_height_error_from_reference_noise_matches_its_lyapunov_sigma():
    # Exact increments at rest, references of 1 m noise every second: the height error is
    # the loop's response to that noise alone. tau = 20 s keeps the error's correlation
    # time short, so 30 min hold some 50 independent stretches per seed.
    tau, sigma, period_s = 20.0, 1.0, 1.0
    predicted = damped_height_noise_sigma(tau, reference_sigma_m=sigma,
                                          reference_period_s=period_s, latitude=LAT0,
                                          height=0.0)
    variances = []
    for seed in range(8):
        rng = np.random.default_rng(seed)

        def reference(k, rng=rng):
            out = np.full(k.shape, np.nan)
            on = k % 100 == 0
            out[on] = sigma * rng.standard_normal(int(np.count_nonzero(on)))
            return out
        _, r = _run('damped', seconds=2100.0, tau=tau, reference=reference)
        settled = r['time'] > 300.0  # 15 time constants
        variances.append(np.mean(r['height'][settled] ** 2))
    ratio = np.array(variances) / predicted ** 2
    # The mean over the seeds within 4 standard errors of the seeds' own spread (measured
    # 0.998 +- 0.025; the zero-order hold of the references and the Euler steps of the loop
    # do not show at this size). A time constant off by 20 % moves it by 17 %.
    standard_error = np.std(ratio, ddof=1) / np.sqrt(len(ratio))
    assert abs(np.mean(ratio) - 1.0) < 4.0 * standard_error, (ratio, predicted)


@pytest.mark.parametrize('mode', ['held', 'free'])
def test_references_are_ignored_unless_damped(mode):
    dtheta_m, dv_m = _motion(500)
    initial = NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0, longitude=LON0)
    reference = np.where(np.arange(500) % 50 == 49, 40.0, np.nan)
    a = Strapdown(initial=initial, rate_hz=RATE_HZ, vertical_channel=mode).run(
        dtheta_m, dv_m, height_reference=reference)
    b = Strapdown(initial=initial, rate_hz=RATE_HZ, vertical_channel=mode).run(dtheta_m, dv_m)
    for field in ('q_m_n', 'v_n', 'latitude', 'longitude', 'height'):
        assert_array_equal(getattr(a, field), getattr(b, field))
