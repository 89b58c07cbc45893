"""
Allan curve fits on closed-form curves, the Gauss-Markov closed form, the static record.
"""

from decimal import Decimal, getcontext
import math

import numpy as np
import pytest
from scipy import integrate

from rins_core.allan import (
    FLICKER_FLOOR,
    GAUSS_MARKOV_PEAK,
    MIN_EDF,
    AllanCurve,
    AllanError,
    averaging_factors,
    fit_noise_terms,
    gauss_markov_adev,
    local_slopes,
    noise_exponents,
    static_error_record,
    static_scenario,
)
from rins_core.imu_model import ImuErrorModel, TriadErrors, default_error_model
from rins_core.trajectory import default_scenario
from rins_core.units import DEG_PER_H, DEG_PER_SQRT_H

RATE_HZ = 100.0
N_SAMPLES = 1_080_000  # 3 h at 100 Hz


def curve_of(adev_of_tau: object, *, n: int = N_SAMPLES) -> AllanCurve:
    """A closed-form curve on the grid the command uses, white-noise EDF ~ 3 N / (2 m)."""
    m = averaging_factors(n)
    tau = m / RATE_HZ
    adev = np.asarray(adev_of_tau(tau))  # type: ignore[operator]
    return AllanCurve(tau=tau, adev=adev, edf=1.5 * n / m)


def test_averaging_factors_span_one_to_a_quarter_of_the_record() -> None:
    m = averaging_factors(N_SAMPLES)
    assert m[0] == 1 and m[-1] == N_SAMPLES // 4
    assert np.all(np.diff(m) > 0)
    # ~10 per decade over log10(270000) = 5.4 decades (rounding merges a few at m < 10).
    assert 45 <= m.shape[0] <= 56
    with pytest.raises(AllanError, match='n_samples = 7'):
        averaging_factors(7)


def test_local_slope_of_a_power_law_is_its_exponent() -> None:
    for slope in (-1.0, -0.5, 0.0, 0.5):
        curve = curve_of(lambda tau, s=slope: 3.0 * tau**s)
        # Exact power law: least squares in log-log returns the exponent to round-off.
        np.testing.assert_allclose(local_slopes(curve), slope, atol=1e-12)


def test_noise_exponents_map_slopes_to_psd_exponents() -> None:
    np.testing.assert_array_equal(noise_exponents([-1.0, -0.75, -0.5, 0.02, 0.5, 0.9]),
                                  [1, 0, 0, -1, -2, -2])


def test_gauss_markov_closed_form_matches_the_autocovariance_integrals() -> None:
    sigma, T = 2.0, 5.0
    for tau in (1.0, 9.45, 50.0):
        # Var of a tau-average less the covariance of two adjacent ones, from
        # R(u) = sigma^2 exp(-|u| / T), by quadrature (independent of the closed form).
        var, _ = integrate.quad(lambda u, t=tau: 2.0 * (t - u) * sigma**2 * math.exp(-u / T),
                                0.0, tau, epsabs=0.0, epsrel=1e-12)
        cov, _ = integrate.dblquad(lambda t2, t1: sigma**2 * math.exp(-(t2 - t1) / T),
                                   0.0, tau, tau, 2.0 * tau, epsabs=0.0, epsrel=1e-12)
        expected = math.sqrt((var - cov) / tau**2)
        # Quadrature to 1e-12 relative, var - cov cancels ~1 / x^2 of it (x = tau / T >= 0.2).
        assert gauss_markov_adev(tau, sigma=sigma, correlation_time=T) == \
            pytest.approx(expected, rel=1e-9)


def test_gauss_markov_peak_and_asymptotes() -> None:
    sigma, T = 1.0, 1.0
    x = np.logspace(-4, 4, 80001)
    adev = gauss_markov_adev(x, sigma=sigma, correlation_time=T)
    peak = int(np.argmax(adev))
    # Grid step 1e-4 decade: the peak position is known to 0.05 %, its value far better.
    assert x[peak] == pytest.approx(1.8926, rel=5e-4)
    assert adev[peak] == pytest.approx(GAUSS_MARKOV_PEAK, abs=5e-5)
    # tau << T: random walk K = sigma sqrt(2 / T) (next term -3 x / 8 relative: 4e-5 here).
    assert adev[0] == pytest.approx(sigma * math.sqrt(2.0 * x[0] / (3.0 * T)), rel=1e-4)
    # tau >> T: white noise N = sigma sqrt(2 T) (next term -3 / (4 x): 7.5e-5 here).
    assert adev[-1] == pytest.approx(sigma * math.sqrt(2.0 * T / x[-1]), rel=1e-4)


def test_gauss_markov_is_accurate_to_round_off_at_every_tau() -> None:
    getcontext().prec = 60
    for text in ('1e-8', '0.002', '0.3', '0.4999999', '0.5', '0.7', '1.89', '10', '1000'):
        x = Decimal(text)
        # The closed form in 60-digit decimals: no cancellation left at double precision.
        exact = (2 / x * (1 - (3 - 4 * (-x).exp() + (-2 * x).exp()) / (2 * x))).sqrt()
        value = gauss_markov_adev(float(x) * 5.0, sigma=1.0, correlation_time=5.0)
        # A few ulp: the series below x = 0.5 and the closed form above it (which in
        # doubles would lose eps / x^2, 1e-13 at x = 0.05).
        assert float((Decimal(float(value)) - exact) / exact) == pytest.approx(0.0, abs=1e-15)


def test_pure_white_noise_is_read_exactly_and_the_rest_are_bounds() -> None:
    N = 0.0003 * DEG_PER_SQRT_H
    curve = curve_of(lambda tau: N / np.sqrt(tau))
    terms = fit_noise_terms(curve)
    # One exact power law: the fit returns its coefficient to round-off.
    assert terms.white_noise.value == pytest.approx(N, rel=1e-12)
    assert not terms.white_noise.bound
    assert terms.white_noise.tau_range[0] == pytest.approx(0.01)
    assert terms.bias_instability.bound and terms.random_walk.bound
    # The bounds are tangents at the longest usable tau: the flat line and the +1/2 line
    # through the curve there.
    usable = curve.edf >= MIN_EDF
    last = int(np.flatnonzero(usable)[-1])
    assert terms.bias_instability.value == pytest.approx(curve.adev[last] / FLICKER_FLOOR,
                                                         rel=1e-12)
    assert terms.random_walk.value == pytest.approx(
        curve.adev[last] * math.sqrt(3.0 / curve.tau[last]), rel=1e-12)


def test_white_flicker_and_random_walk_each_read_on_their_own_stretch() -> None:
    N, B, K = 1e-3, 1e-4, 1e-6
    # The floor meets the white line at tau = (N / 0.664 B)^2 = 227 s and the random walk
    # at 3 (0.664 B / K)^2 = 1.3e5 s: decades apart, as in a real gyro.
    def adev(tau: np.ndarray) -> np.ndarray:
        return np.sqrt(N**2 / tau + (FLICKER_FLOOR * B) ** 2 + K**2 * tau / 3.0)

    curve = curve_of(adev, n=100_000_000)  # 11.6 days: the random walk shows up
    terms = fit_noise_terms(curve)
    assert not (terms.white_noise.bound or terms.bias_instability.bound
                or terms.random_walk.bound)
    # On the white stretch the slope is <= -0.4, so white noise is >= 80 % of the variance
    # (the worst case being a flat neighbour: -0.5 w = -0.4), and the other terms only add:
    # N lies in [1, 1 / sqrt(0.8)] = [1, 1.118] of the truth, likewise K. A wrong factor
    # (sqrt 3, 0.664, the read tau) falls far outside.
    assert 1.0 <= terms.white_noise.value / N <= 1.118
    assert 1.0 <= terms.random_walk.value / K <= 1.118
    # The floor is read at the curve's minimum (tau = N sqrt(3) / K = 1732 s), where the
    # falling and rising lines still add 26 % of the variance: the usual, conservative
    # Allan reading, B * 1.12 here. Its level is that of the stretch around the minimum
    # where |slope| <= 0.1, so within 10^(0.1 width) of the minimum, and never below B.
    floor = terms.bias_instability
    width = math.log10(floor.tau_range[1] / floor.tau_range[0])
    ratio = floor.value * FLICKER_FLOOR / np.min(curve.adev)
    assert 1.0 <= ratio <= 10.0 ** (0.1 * width)
    assert floor.tau_range[0] <= math.sqrt(3.0) * N / K <= floor.tau_range[1]
    assert floor.value >= B


def test_floor_between_white_noise_and_random_walk_is_the_minimum() -> None:
    N, K = 1e-3, 1e-4  # minimum at tau = N sqrt(3) / K = 17 s, EDF ~ 1e3 there
    curve = curve_of(lambda tau: np.sqrt(N**2 / tau + K**2 * tau / 3.0))
    terms = fit_noise_terms(curve)
    assert not terms.bias_instability.bound
    # The V is flat (slope within 0.1) only within ~0.09 decade of its bottom, where the
    # curve is within 1 % of the minimum: the reading is the minimum / 0.664 to 1 %.
    assert terms.bias_instability.value * FLICKER_FLOOR == pytest.approx(np.min(curve.adev),
                                                                         rel=0.01)
    # ... at the grid point nearest the minimum (10 per decade).
    lo, hi = terms.bias_instability.tau_range
    assert abs(math.log10(math.sqrt(lo * hi) / (math.sqrt(3.0) * N / K))) <= 0.1
    assert 1.0 <= terms.random_walk.value / K <= 1.118


def test_gauss_markov_hump_is_the_floor_not_the_trough_before_it() -> None:
    N, sigma, T = 0.0003 * DEG_PER_SQRT_H, 0.1 * DEG_PER_H, 10.0

    def adev(tau: np.ndarray) -> np.ndarray:
        return np.sqrt(N**2 / tau + gauss_markov_adev(tau, sigma=sigma,
                                                      correlation_time=T) ** 2)

    curve = curve_of(adev)
    terms = fit_noise_terms(curve)
    floor = terms.bias_instability
    assert not floor.bound
    assert floor.tau_range[0] <= 1.89 * T <= floor.tau_range[1]
    # Within slope 0.1 of the top the hump stays within 1.5 % of its peak (0.27 decade at
    # slope <= 0.1); the white noise adds 0.2 % there.
    top = np.max(curve.adev[curve.tau >= T])
    assert 0.985 <= floor.value * FLICKER_FLOOR / top <= 1.0
    # Hence the Gauss-Markov reading: 0.6174 / 0.664 = 0.93 sigma.
    assert floor.value / sigma == pytest.approx(GAUSS_MARKOV_PEAK / FLICKER_FLOOR, rel=0.02)
    # The white line is read on the short taus before the hump's rise contaminates it.
    assert floor.tau_range[0] > terms.white_noise.tau_range[1]
    assert terms.white_noise.value / N == pytest.approx(1.0, abs=0.01)


def test_allan_curve_and_fit_reject_bad_input() -> None:
    with pytest.raises(AllanError, match='AllanCurve.adev'):
        AllanCurve(tau=np.array([1.0, 2.0]), adev=np.array([1.0, -1.0]),
                   edf=np.array([1.0, 1.0]))
    with pytest.raises(AllanError, match='tau'):
        AllanCurve(tau=np.array([2.0, 1.0]), adev=np.ones(2), edf=np.ones(2))
    with pytest.raises(AllanError, match='tolerance = 0.3'):
        fit_noise_terms(curve_of(lambda tau: 1.0 / np.sqrt(tau)), tolerance=0.3)


def test_static_record_is_the_errors_alone() -> None:
    scenario = default_scenario()
    still = static_scenario(scenario)
    assert still.roll.amplitude == 0.0 and still.latitude == scenario.latitude
    off = ImuErrorModel()
    gyro, accel = static_error_record(off, scenario=scenario, C_m_p=np.eye(3),
                                      rate_hz=RATE_HZ, n_samples=1000)
    # No errors: measured equals true bit for bit, the difference is exactly zero.
    assert not np.any(gyro) and not np.any(accel)
    bias = ImuErrorModel(gyro=TriadErrors(bias=[1e-7, 2e-7, 3e-7]), accel=TriadErrors(bias=1e-5))
    gyro, accel = static_error_record(bias, scenario=scenario, C_m_p=np.eye(3),
                                      rate_hz=RATE_HZ, n_samples=1000)
    # (true + b dt - true) / dt: round-off of the true increments (Earth rate 7e-5 rad/s,
    # gravity 9.8 m/s^2, times dt) is ~1e-22 rad and 1e-17 m/s per sample, over dt.
    np.testing.assert_allclose(gyro, np.broadcast_to([1e-7, 2e-7, 3e-7], (1000, 3)),
                               rtol=0, atol=1e-18)
    np.testing.assert_allclose(accel, 1e-5, rtol=0, atol=1e-14)


def test_static_record_does_not_depend_on_the_chunk() -> None:
    model = default_error_model(seed=4)
    kwargs = {'scenario': default_scenario(), 'C_m_p': np.eye(3), 'rate_hz': RATE_HZ,
              'n_samples': 2500}
    one = static_error_record(model, chunk=2500, **kwargs)  # type: ignore[arg-type]
    many = static_error_record(model, chunk=333, **kwargs)  # type: ignore[arg-type]
    for a, b in zip(one, many, strict=True):
        np.testing.assert_array_equal(a, b)
