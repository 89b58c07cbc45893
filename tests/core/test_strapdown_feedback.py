"""
Tests for the Kalman-filter feedback methods of rins_core.strapdown.Strapdown: correct()
undoes the errors of perturbed_state(), set_calibration() equals constructing with the
calibration, and neither changes a run when unused.
"""

import numpy as np
from numpy.testing import assert_allclose
import pytest

from rins_core import earth, rotation
from rins_core._filter_kernels import SUM_MOMENT, SUMS_SIZE
from rins_core.ins_filter import interval_sums
from rins_core.nav_errors import attitude_error
from rins_core.strapdown import Calibration, NavState, Strapdown, StrapdownError, perturbed_state
from rins_core.units import ARCSEC, DEG, DEG_PER_H, MICRO_G, PPM

LAT0 = 30.58 * DEG
LON0 = 114.23 * DEG
RATE_HZ = 100.0
TRUE = NavState(C_m_n=rotation.dcm_from_euler(30 * DEG, 2 * DEG, -3 * DEG),
                v_n=[1.5, -0.5, 0.0], latitude=LAT0, longitude=LON0)
TRUE_Q = rotation.quat_from_dcm(TRUE.C_m_n)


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


@pytest.mark.parametrize('full', [True, False])
def test_run_with_interval_sums_navigates_as_run_and_sums_as_interval_sums(full):
    dtheta, dv = _increments(730)
    plain = Strapdown(initial=TRUE, rate_hz=RATE_HZ)
    summed = Strapdown(initial=TRUE, rate_hz=RATE_HZ)
    every_sample = plain.run(dtheta, dv, output_every=1)
    outs, epochs = [], []
    for start, stop in ((0, 150), (150, 151), (151, 730)):  # intervals across calls
        out, sums = summed.run_with_interval_sums(dtheta[start:stop], dv[start:stop],
                                                  interval=100, full=full, output_every=10)
        outs.append(out)
        epochs.append(sums)
    # The navigation is that of run(), bit for bit.
    q = np.concatenate([o.q_m_n for o in outs])
    assert np.array_equal(q, every_sample.q_m_n[9::10])
    # The sums equal those of the attitudes after every sample (the same stage, the same
    # numbers: no calibration, so the compensated increments are the measured ones).
    assert [len(e) for e in epochs] == [1, 0, 6]
    rows = np.concatenate([e.sums for e in epochs])
    q_all = np.concatenate([TRUE_Q[None], every_sample.q_m_n])
    for j in range(7):
        s = slice(100 * j, 100 * (j + 1))
        # The sample before the interval (none before the first of the run).
        previous = ({} if j == 0 else
                    {'dtheta_prev': dtheta[100 * j - 1], 'dv_prev': dv[100 * j - 1]})
        expected = interval_sums(q_all[100 * j:100 * (j + 1) + 1], dtheta[s], dv[s], 0.01,
                                 **previous)
        flat = expected.flat()
        if not full:
            # Bias-only sums: integral C dt and the i = j specific-force entries.
            # Bias-only sums and their first moments (the same entries SUM_MOMENT on).
            mask = np.zeros(SUMS_SIZE, dtype=bool)
            mask[:9] = True
            mask[[36 + 9 * a + 4 * i for a in range(3) for i in range(3)]] = True
            mask[SUM_MOMENT:] = mask[:SUM_MOMENT]
            flat = np.where(mask, flat, 0.0)
        assert np.array_equal(rows[j], flat), j
    sample = np.concatenate([e.sample for e in epochs])
    assert np.array_equal(sample, np.arange(100, 701, 100))
    assert np.array_equal(np.concatenate([e.q_m_n for e in epochs]),
                          every_sample.q_m_n[99::100])
