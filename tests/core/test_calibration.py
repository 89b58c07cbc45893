"""
Tests for rins_core.calibration and the vertical measurement it needs: the frame of the
true terms (a closed form and the invariant it stands for), the vertical rows against their
closed form, the state map, what the vertical measurement makes observable, and the
consistency of the calibration's estimates over seeds (NEES against chi-square).
"""

import dataclasses

import numpy as np
from numpy.testing import assert_allclose
import pytest
from scipy import stats

from rins_bringup.run_config import RunOptions, build_run_config
from rins_core import batch
from rins_core.aiding import ExactMooring
from rins_core.batch import BatchRun
from rins_core.calibration import (
    INSTALLATION_PAIRS,
    MAX_TURN_PER_INTERVAL,
    TERMS,
    calibration_config,
    calibration_filter_rate,
    calibration_parameters,
    run_calibration,
    term_state_columns,
    true_terms,
)
from rins_core.filter_track import nees
from rins_core.imu_model import ImuErrorModel, TriadErrors
from rins_core.ins_filter import (
    ACCEL,
    NAV_SIZE,
    VERTICAL_VELOCITY,
    FilterError,
    StateLayout,
    bias_block,
    interval_sums,
    nonorthogonality_block,
    scale_factor_block,
    vertical_velocity_block,
    vertical_velocity_rows,
)
from rins_core.rotation import dcm_from_euler, quat_from_dcm
from rins_core.schedule import builtin_scheme
from rins_core.strapdown import Calibration, error_matrix
from rins_core.units import ARCSEC, DEG, PPM

RNG = np.random.default_rng(7)


def _errors(gyro_installation, accel_installation):
    return ImuErrorModel(gyro=TriadErrors(installation=gyro_installation),
                         accel=TriadErrors(installation=accel_installation))


def _antisymmetric(W):
    return np.array([W[i, j] for i, j in INSTALLATION_PAIRS])


def test_true_terms_symmetric_accelerometers_are_their_own_frame():
    k_g = RNG.normal(0.0, 5.0, 6)
    s = RNG.normal(0.0, 10.0, 3)
    k_a = np.array([s[0], s[1], s[0], s[2], s[1], s[2]])  # k12 = k21, k13 = k31, k23 = k32
    truth = true_terms(_errors(k_g * ARCSEC, k_a * ARCSEC))
    # Only the division by ARCSEC rounds.
    assert_allclose(truth['gyro_installation_arcsec'], k_g, rtol=1e-12)
    assert_allclose(truth['accel_installation_arcsec'], k_a, rtol=1e-12)


def test_true_terms_leave_one_common_rotation_of_both_triads():
    # Drawn installations: compensated with the true terms, both triads keep the same small
    # rotation W (a mounting error) up to second order in the angles.
    k_g = RNG.normal(0.0, 5.0, 6) * ARCSEC
    k_a = RNG.normal(0.0, 10.0, 6) * ARCSEC
    sf_g, sf_a = RNG.normal(0.0, 5.0, 3) * PPM, RNG.normal(0.0, 10.0, 3) * PPM
    errors = ImuErrorModel(gyro=TriadErrors(scale_factor=sf_g, installation=k_g),
                           accel=TriadErrors(scale_factor=sf_a, installation=k_a))
    truth = true_terms(errors)
    A = error_matrix(np.zeros(3), k_a) - np.eye(3)
    W = 0.5 * (A - A.T)
    residual = {}
    for triad, sf in (('gyro', sf_g), ('accel', sf_a)):
        M_true = error_matrix(sf, getattr(errors, triad).installation)
        M_cal = error_matrix(truth[f'{triad}_scale_factor_ppm'] * PPM,
                             truth[f'{triad}_installation_arcsec'] * ARCSEC)
        residual[triad] = np.linalg.inv(M_cal) @ M_true - np.eye(3)
    # Second order: (30 arcsec)^2 = 2e-8 rad bounds the products of two drawn angles.
    assert_allclose(residual['accel'], W, atol=2e-8)
    assert_allclose(residual['gyro'], W, atol=2e-8)
    assert np.max(np.abs(W)) > 1e-6  # the draw has a rotation worth the test (> 0.2 arcsec)
    assert_allclose(_antisymmetric(W), _antisymmetric(residual['gyro']), atol=2e-8)


def test_vertical_velocity_rows_closed_form():
    # A still IMU at a tilted attitude for one interval: the Up effect of each accelerometer
    # state is C_m_n[U, i] T (bias), C_m_n[U, i] f_i T (scale), and the pair's sum.
    C_m_n = dcm_from_euler(0.4, 0.3, -0.2)
    g, dt, n = 9.79, 0.01, 100
    f_m = C_m_n.T @ np.array([0.0, 0.0, g])
    q = np.tile(quat_from_dcm(C_m_n), (n + 1, 1))
    sums = interval_sums(q, np.zeros((n, 3)), np.tile(f_m * dt, (n, 1)), dt).flat()
    layout = StateLayout([bias_block(ACCEL, 1.0), scale_factor_block(ACCEL, 1.0),
                          nonorthogonality_block(ACCEL, 1.0), vertical_velocity_block(0.01, 0.0)])
    row = vertical_velocity_rows(layout, sums)[0]
    T = n * dt
    up = C_m_n[2]
    expected = np.concatenate([
        up * T, up * f_m * T,
        [(up[i] * f_m[j] + up[j] * f_m[i]) * T for i, j in ((0, 1), (0, 2), (1, 2))], [0.0]])
    assert_allclose(row[:NAV_SIZE], 0.0, atol=0.0)
    assert_allclose(row[NAV_SIZE:], expected, rtol=1e-12, atol=1e-15)


def test_every_calibrated_value_has_a_state():
    layout = calibration_config(_config('traditional', 1), 0.1).nav_filter.layout()
    columns = term_state_columns(layout)
    assert all(c >= NAV_SIZE for key in columns for c in columns[key])
    accel = columns['accel_installation_arcsec']
    assert accel[0] == accel[2] and accel[1] == accel[4] and accel[3] == accel[5]
    assert layout.has(VERTICAL_VELOCITY)


def _config(mount, seed, draw='gaussian'):
    return build_run_config(None, RunOptions(mount=mount, seed=seed, error_draw=draw,
                                             start='align', scheme='calib6',
                                             hours=1.0 / 3600.0))


def _final_sigma(config, block):
    run = BatchRun(config)
    for _ in run.chunks():
        pass
    navigator = run.filter_navigator
    return np.sqrt(np.diag(navigator.kalman.P))[navigator.layout.index(block)]


def test_vertical_measurement_makes_the_vertical_scale_factors_observable():
    # Traditional mounting: z and y of m go through the vertical (z up for the first 12 min,
    # then the inner gimbal turns), x never (the inner axis). Without the vertical
    # measurement only the horizontal part of their effect at tilted positions shows them.
    hours = 0.75
    config = calibration_config(_config('traditional', 1, 'fixed'), hours)
    prior = config.nav_filter.accel_scale_factor_sigma
    with_vertical = _final_sigma(config, 'accel_scale') / prior
    without = _final_sigma(dataclasses.replace(config, nav_filter=dataclasses.replace(
        config.nav_filter, vertical_measurement=False)), 'accel_scale') / prior
    # Measured (share of the prior): y, z 0.16 and 0.07 with, 0.82 and 0.81 without; x 0.993
    # both.
    assert np.all(with_vertical[1:] < 0.25) and np.all(without[1:] > 0.7)
    assert with_vertical[0] > 0.98 and without[0] > 0.98


@pytest.mark.parametrize('mount', ['traditional', 'body_diagonal'])
def test_calibration_is_consistent_over_seeds(mount):
    # Gaussian draws are the filter's priors (the gyro angles widened by the accelerometers'
    # rotation): the NEES of the 21 sensor-error states summed over the seeds is chi-square.
    seeds = (1, 2, 3, 4)
    total = 0.0
    dof = 0
    for seed in seeds:
        result = run_calibration(_config(mount, seed), 0.25)
        e = result.state_error
        total += nees(e, result.covariance)
        dof += int(np.sum(np.isfinite(e)))
    assert dof == 21 * len(seeds)
    low, high = stats.chi2.ppf([0.005, 0.995], dof)
    assert low < total < high, (total, low, high)


@pytest.mark.parametrize('mount', ['traditional', 'body_diagonal'])
def test_calibration_without_any_error_or_noise_estimates_nothing(mount, monkeypatch):
    # No IMU error, no IMU noise, exact measurements: the one error left is the coarse
    # alignment's heading (0.4 arcsec, 1.1e-4 of its 1 deg prior), which moves every other
    # estimate by a like share of its sigma (measured at most 4e-4 sigma at 0.5 h); the
    # specific-force sums' fourth-order remainder is some 1e-11 g on calib6's constant-rate
    # turns (below 1e-4 sigma of the vertical scale factors). The midpoint rule's (w dt)^2 / 6
    # of gravity during the 18 deg/s inner turns (1.6 micro-g) made up to 0.70 sigma here
    # (traditional accelerometer angles; -3.2 sigma for the y and z scale factors at 2 h).
    monkeypatch.setattr(batch, 'SimulatedAiding', ExactMooring)
    config = build_run_config(None, RunOptions(mount=mount, errors='none', seed=1,
                                               start='align', scheme='calib6',
                                               hours=1.0 / 3600.0))
    result = run_calibration(config, 0.5)
    for key, r in result.terms.items():
        assert np.all(np.abs(r.estimate) < 2e-3 * r.sigma), (key, r.estimate / r.sigma)


def _noise_free_at_rate(mount, filter_rate_hz):
    # Drawn errors, no noise, exact measurements (the caller patches the aiding), the IMU at
    # 50 Hz, 0.25 h of calib90; every measurement sigma times sqrt(rate / 1 Hz), so the
    # measurements carry the same information per second at every rate and only the
    # interval's discretisation differs.
    config = build_run_config(None, RunOptions(
        mount=mount, errors='bias,scale_factor,installation', error_draw='gaussian', seed=1,
        start='align', scheme='calib90', hours=1.0 / 3600.0, rate_hz=50.0))
    f = config.nav_filter
    k = np.sqrt(filter_rate_hz)
    config = dataclasses.replace(config, nav_filter=dataclasses.replace(
        f, filter_rate_hz=filter_rate_hz, zero_velocity_sigma=f.zero_velocity_sigma * k,
        mooring_position_sigma=f.mooring_position_sigma * k,
        vertical_velocity_sigma=f.vertical_velocity_sigma * k))
    result = run_calibration(config, 0.25)
    keep = np.isfinite(result.state_error)
    return result.state_error[keep], np.sqrt(np.diag(result.covariance))[keep]


@pytest.mark.parametrize('mount', ['traditional', 'body_diagonal'])
def test_calibration_filter_rate_leaves_no_discretisation_error(mount, monkeypatch):
    # The rate calibration_filter_rate chooses for calib90 (2 Hz, 45 deg per interval)
    # against 10 Hz (9 deg): every sensor-error estimate within 0.002 of its sigma. With the
    # first-moment transition measured 0.0005 and 0.0001 sigma at 2 Hz (0.0011 and 0.0003 at
    # 1 Hz); the transition that took the IMU at its mean attitude gave 0.0036 and 0.0043
    # at 2 Hz (0.0118 and 0.0184 at 1 Hz), which the bound fails.
    monkeypatch.setattr(batch, 'SimulatedAiding', ExactMooring)
    config = build_run_config(None, RunOptions(start='align', scheme='calib90', rate_hz=50.0,
                                               hours=1.0 / 3600.0))
    chosen = calibration_config(config, 0.25).nav_filter.filter_rate_hz
    assert chosen == 2.0
    error, _ = _noise_free_at_rate(mount, chosen)
    reference, sigma = _noise_free_at_rate(mount, 10.0)
    change = np.abs(error - reference) / sigma
    assert change.max() < 0.002, change


def test_calibration_filter_rate_bounds_the_turn_per_interval():
    fast, slow = builtin_scheme('calib90'), builtin_scheme('calib6')
    # 90 deg/s needs 2 Hz for 45 deg per interval; 18 deg/s keeps the configured 1 Hz.
    assert calibration_filter_rate(fast, 100.0, 1.0) == 2.0
    assert calibration_filter_rate(slow, 100.0, 1.0) == 1.0
    assert calibration_filter_rate(fast, 100.0, 10.0) == 10.0
    assert calibration_filter_rate(fast, 25.0, 1.0) == 5.0  # 2 Hz is 12.5 samples
    for scheme, rate in ((fast, 100.0), (slow, 100.0), (fast, 25.0)):
        f = calibration_filter_rate(scheme, rate, 1.0)
        assert max(m.peak_rate for m in scheme.moves) / f <= MAX_TURN_PER_INTERVAL * (1 + 1e-9)
    # Too slow an IMU, and one that no rate of 2 Hz or more divides into whole samples.
    for rate in (1.0, 33.0):
        with pytest.raises(FilterError, match='filter rate of at least 2 Hz'):
            calibration_filter_rate(fast, rate, 1.0)
    config = calibration_config(build_run_config(None, RunOptions(
        seed=1, start='align', hours=1.0 / 3600.0, scheme='calib90')), 0.1)
    assert config.nav_filter.filter_rate_hz == 2.0


def test_calibration_parameters_are_the_calibration_in_param_units():
    cal = Calibration(gyro_bias=np.array([1.0, 2.0, 3.0]) * 1e-3 * DEG / 3600.0,
                      accel_scale_factor=np.array([1.0, -2.0, 3.0]) * PPM)
    params = calibration_parameters(cal)
    assert set(params) == {t.param for t in TERMS}
    assert_allclose(params['calibrated_gyro_bias_deg_per_h'], [1e-3, 2e-3, 3e-3], rtol=1e-12)
    assert_allclose(params['calibrated_accel_scale_factor_ppm'], [1.0, -2.0, 3.0], rtol=1e-12)
