"""
Tests for rins_core.filter_track: the true values of the filter's sensor-error states are in
the accelerometers' frame, as the calibration reports its truth.
"""

import numpy as np
from numpy.testing import assert_allclose

from rins_core.calibration import TERMS, true_terms
from rins_core.filter_track import nees, nees_of, residual_sensor_errors, residual_sensor_errors_of
from rins_core.imu_model import ImuErrorModel, TriadErrors
from rins_core.ins_filter import (
    ACCEL,
    GYRO,
    StateLayout,
    bias_block,
    installation_block,
    nonorthogonality_block,
    scale_factor_block,
)
from rins_core.strapdown import Calibration
from rins_core.units import ARCSEC, DEG, DEG_PER_H, DEG_PER_SQRT_H, MICRO_G, PPM

LAYOUT = StateLayout([
    bias_block(GYRO, 1.0), bias_block(ACCEL, 1.0), scale_factor_block(GYRO, 1.0),
    scale_factor_block(ACCEL, 1.0), installation_block(GYRO, 1.0),
    nonorthogonality_block(ACCEL, 1.0)])


def _block(values, name):
    return values[np.arange(LAYOUT.size)[LAYOUT.index(name)] - 7]


def test_a_rotation_of_the_accelerometers_is_a_gyro_installation_in_their_frame():
    # Accelerometers rotated by W (k12 = -k21 = w), gyros aligned with m: in the
    # accelerometers' frame the gyros have the installation -W, the accelerometers none.
    w = 10.0 * ARCSEC
    accel_angles = np.array([w, 0.0, -w, 0.0, 0.0, 0.0])  # k12 k13 k21 k23 k31 k32
    errors = ImuErrorModel(gyro=TriadErrors(scale_factor=5.0 * PPM),
                           accel=TriadErrors(scale_factor=10.0 * PPM,
                                             installation=accel_angles))
    values = residual_sensor_errors(LAYOUT, Calibration(), errors)
    # Second order in the errors: 10 ppm x 10 arcsec = 5e-10 bounds the products.
    assert_allclose(_block(values, 'gyro_installation'), -accel_angles, atol=1e-9)
    assert_allclose(_block(values, 'accel_nonorthogonality'), 0.0, atol=1e-9)
    assert_allclose(_block(values, 'gyro_scale'), 5.0 * PPM, atol=1e-9)
    assert_allclose(_block(values, 'accel_scale'), 10.0 * PPM, atol=1e-9)


def test_the_calibration_truth_fed_back_leaves_no_residual():
    # What a perfect calibration holds (true_terms, in the key's units) compensated: every
    # state's true value is zero, up to the second order of the drawn errors.
    rng = np.random.default_rng(11)
    errors = ImuErrorModel(
        gyro=TriadErrors(bias=rng.normal(0.0, 0.001, 3) * DEG_PER_H,
                         scale_factor=rng.normal(0.0, 5.0, 3) * PPM,
                         installation=rng.normal(0.0, 5.0, 6) * ARCSEC),
        accel=TriadErrors(bias=rng.normal(0.0, 10.0, 3) * MICRO_G,
                          scale_factor=rng.normal(0.0, 10.0, 3) * PPM,
                          installation=rng.normal(0.0, 10.0, 6) * ARCSEC))
    truth = true_terms(errors)
    si = {(t.triad, t.kind): truth[t.key] * t.unit for t in TERMS}
    calibration = Calibration(
        gyro_bias=si[(GYRO, 'bias')], gyro_scale_factor=si[(GYRO, 'scale_factor')],
        gyro_installation=si[(GYRO, 'installation')], accel_bias=si[(ACCEL, 'bias')],
        accel_scale_factor=si[(ACCEL, 'scale_factor')],
        accel_installation=si[(ACCEL, 'installation')])
    values = residual_sensor_errors(LAYOUT, calibration, errors)
    # Scale factors and angles: products of two errors, (30 arcsec)^2 = 2e-8 at most; the
    # biases are the truth itself, through a unit conversion and back (round-off).
    assert_allclose(_block(values, 'gyro_installation'), 0.0, atol=2e-8)
    assert_allclose(_block(values, 'accel_nonorthogonality'), 0.0, atol=2e-8)
    assert_allclose(_block(values, 'gyro_scale'), 0.0, atol=2e-8)
    assert_allclose(_block(values, 'accel_scale'), 0.0, atol=2e-8)
    assert_allclose(_block(values, 'gyro_bias'), 0.0, atol=1e-24)
    assert_allclose(_block(values, 'accel_bias'), 0.0, atol=1e-18)


def _fine_alignment_records():
    """The records of a short fine alignment: a fed-back calibration and a P every epoch."""
    from rins_core.aiding import SimulatedAiding
    from rins_core.filter_nav import FilterNavigator, FilterSettings
    from rins_core.imu_model import ImuErrorInjector, default_error_model
    from rins_core.imu_truth import TruthGenerator
    from rins_core.schedule import builtin_scheme
    from rins_core.trajectory import Scenario
    from rins_core.turntable import BODY_DIAGONAL_C_M_P, Turntable

    rate_hz = 100.0
    settings = FilterSettings(
        start='align', coarse_align_duration_s=10.0, align_duration_s=30.0,
        gyro_arw=0.0003 * DEG_PER_SQRT_H, accel_vrw=1.0 * MICRO_G,
        gyro_bias_sigma=0.001 * DEG_PER_H, accel_bias_sigma=10 * MICRO_G,
        scale_factor_states=True, gyro_scale_factor_sigma=5 * PPM,
        accel_scale_factor_sigma=10 * PPM, installation_states=True,
        gyro_installation_sigma=5 * ARCSEC, accel_installation_sigma=10 * ARCSEC,
        coarse_level_sigma=60 * ARCSEC, coarse_heading_sigma=1.0 * DEG)
    scenario = Scenario()
    inc = TruthGenerator(scenario, Turntable(builtin_scheme('zha16')), BODY_DIAGONAL_C_M_P,
                         rate_hz).increments(0, 3000)
    errors = default_error_model()
    dtheta, dv = ImuErrorInjector(errors, rate_hz, seed=3).apply(inc.dtheta_m, inc.dv_m)
    lat, lon, h = (float(x) for x in scenario.position(0.0))
    nav = FilterNavigator(settings=settings, rate_hz=rate_hz, latitude=lat, longitude=lon,
                          height=h, calibration=None,
                          aiding_source=SimulatedAiding(scenario, settings, rate_hz, 3))
    nav.run(dtheta, dv)
    return nav.layout, nav.take_records(), errors


def test_stacked_residuals_and_nees_are_the_per_epoch_ones_to_the_bit():
    # The track computes these for all of a chunk's epochs in stacked calls; the stacked
    # LAPACK / BLAS calls must give each epoch the very bits of its own call, so that a
    # track does not depend on how its epochs were grouped (no tolerance: exact equality).
    layout, records, errors = _fine_alignment_records()
    assert len(records.calibrations) == 21  # the start and one per epoch's feedback
    stacked = residual_sensor_errors_of(layout, records.calibrations, errors)
    for c, calibration in enumerate(records.calibrations):
        alone = residual_sensor_errors_of(layout, (calibration,), errors)[0]
        assert alone.tobytes() == stacked[c].tobytes()
        assert alone.tobytes() == residual_sensor_errors(layout, calibration, errors).tobytes()
    rng = np.random.default_rng(5)
    P = records.P[records.P_index]
    error = rng.normal(size=(P.shape[0], layout.size)) * np.sqrt(np.diagonal(P, axis1=1,
                                                                               axis2=2))
    error[::4, 8] = np.nan  # another pattern of unknown states in some rows
    P[7] = 0.0  # a singular covariance: that row alone is NaN
    got = nees_of(error, P)
    want = np.array([nees(e, C) for e, C in zip(error, P, strict=True)])
    assert np.isnan(got[7]) and np.isnan(want[7])
    assert got.tobytes() == want.tobytes()
    assert np.all(np.isfinite(np.delete(got, 7)))
