"""
Tests for rins_core.filter_track: the true values of the filter's sensor-error states are in
the accelerometers' frame, as the calibration reports its truth.
"""

import numpy as np
from numpy.testing import assert_allclose

from rins_core.calibration import TERMS, true_terms
from rins_core.filter_track import residual_sensor_errors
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
from rins_core.units import ARCSEC, DEG_PER_H, MICRO_G, PPM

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
