"""
Tests for the Kalman-filter feedback methods of rins_core.strapdown.Strapdown: correct()
undoes the errors of perturbed_state(), set_calibration() equals constructing with the
calibration, and neither changes a run when unused.
"""

import numpy as np
from numpy.testing import assert_allclose
import pytest

from rins_core import earth, rotation
from rins_core.nav_errors import attitude_error
from rins_core.strapdown import Calibration, NavState, Strapdown, StrapdownError, perturbed_state
from rins_core.units import ARCSEC, DEG, DEG_PER_H, MICRO_G, PPM

LAT0 = 30.58 * DEG
LON0 = 114.23 * DEG
RATE_HZ = 100.0
TRUE = NavState(C_m_n=rotation.dcm_from_euler(30 * DEG, 2 * DEG, -3 * DEG),
                v_n=[1.5, -0.5, 0.0], latitude=LAT0, longitude=LON0)


def _increments(n, seed=1):
    rng = np.random.default_rng(seed)
    g = float(earth.normal_gravity(LAT0))
    dtheta = rng.standard_normal((n, 3)) * 1e-4 + [0.0, 0.0, 1e-3]
    dv = rng.standard_normal((n, 3)) * 1e-4 + TRUE.C_m_n.T @ [0.0, 0.0, g] / RATE_HZ
    return dtheta, dv


def test_correct_undoes_perturbed_state():
    phi = np.array([12.0, -7.0, 300.0]) * ARCSEC
    dv = np.array([0.2, -0.1, 0.0])
    nav = Strapdown(initial=perturbed_state(TRUE, attitude_error_n=phi, velocity_error_n=dv,
                                            latitude_error=2e-6, longitude_error=-3e-6),
                    rate_hz=RATE_HZ)
    nav.correct(attitude_error_n=phi, velocity_error_n=dv, latitude_error=2e-6,
                longitude_error=-3e-6)
    s = nav.state
    # exp([phi x]) exp(-[phi x]) = I: the rotation is undone to round-off (a few ulp of
    # rotation, 1e-15 rad); velocity and position by subtraction of the same numbers.
    assert np.max(np.abs(attitude_error(s.C_m_n, TRUE.C_m_n))) < 1e-15
    assert_allclose(s.v_n, TRUE.v_n, atol=1e-15)
    assert s.latitude == pytest.approx(TRUE.latitude, abs=1e-16)
    assert s.longitude == pytest.approx(TRUE.longitude, abs=1e-15)
    assert s.v_n[2] == 0.0


def test_correct_mid_run_equals_starting_from_the_corrected_state():
    # A correction changes the state only: run, correct, run on equals a navigator whose
    # state was corrected the same way (the carried increments are the motion's).
    dtheta, dv = _increments(300)
    a = Strapdown(initial=TRUE, rate_hz=RATE_HZ)
    b = Strapdown(initial=TRUE, rate_hz=RATE_HZ)
    a.run(dtheta[:100], dv[:100])
    b.run(dtheta[:100], dv[:100])
    phi = np.array([1.0, 2.0, -3.0]) * 1e-5
    a.correct(attitude_error_n=phi, latitude_error=1e-7)
    b.correct(attitude_error_n=phi, latitude_error=1e-7)
    out_a = a.run(dtheta[100:], dv[100:])
    out_b = b.run(dtheta[100:], dv[100:])
    assert np.array_equal(out_a.q_m_n, out_b.q_m_n)
    # And the corrected attitude is exp([phi x]) times the uncorrected one.
    c = Strapdown(initial=TRUE, rate_hz=RATE_HZ)
    c.run(dtheta[:100], dv[:100])
    before = c.state.C_m_n
    c.correct(attitude_error_n=phi)
    assert_allclose(c.state.C_m_n, rotation.dcm_from_rotvec(phi) @ before, atol=1e-15)


def test_set_calibration_equals_constructing_with_it_bit_for_bit():
    cal = Calibration(gyro_bias=[0.01 * DEG_PER_H, -0.02 * DEG_PER_H, 0.0],
                      gyro_scale_factor=5 * PPM, gyro_installation=5 * ARCSEC,
                      accel_bias=10 * MICRO_G, accel_scale_factor=-10 * PPM,
                      accel_installation=[1, 2, 3, 4, 5, 6] * np.array(ARCSEC))
    dtheta, dv = _increments(500)
    a = Strapdown(initial=TRUE, rate_hz=RATE_HZ, calibration=cal)
    b = Strapdown(initial=TRUE, rate_hz=RATE_HZ)
    b.set_calibration(cal)
    assert b.calibration is cal
    out_a = a.run(dtheta, dv, output_every=7)
    out_b = b.run(dtheta, dv, output_every=7)
    for name in ('q_m_n', 'v_n', 'latitude', 'longitude'):
        assert np.array_equal(getattr(out_a, name), getattr(out_b, name))


def test_unused_methods_change_nothing():
    dtheta, dv = _increments(400)
    a = Strapdown(initial=TRUE, rate_hz=RATE_HZ)
    b = Strapdown(initial=TRUE, rate_hz=RATE_HZ)
    a.run(dtheta[:200], dv[:200])
    b.run(dtheta[:200], dv[:200])
    b.correct()  # all-zero errors
    b.set_calibration(Calibration())
    out_a = a.run(dtheta[200:], dv[200:])
    out_b = b.run(dtheta[200:], dv[200:])
    for name in ('q_m_n', 'v_n', 'latitude', 'longitude'):
        assert np.array_equal(getattr(out_a, name), getattr(out_b, name))


def test_correct_validation():
    nav = Strapdown(initial=TRUE, rate_hz=RATE_HZ)
    with pytest.raises(StrapdownError, match='attitude_error_n'):
        nav.correct(attitude_error_n=[1.0, 2.0])
    with pytest.raises(StrapdownError, match='latitude_error'):
        nav.correct(latitude_error=float('nan'))
