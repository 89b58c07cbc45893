"""
Tests for the Kalman-filter feedback methods of rins_core.strapdown.Strapdown: correct()
undoes the errors of perturbed_state(), set_calibration() equals constructing with the
calibration, and neither changes a run when unused.
"""

import numpy as np
from numpy.testing import assert_allclose
import pytest

from rins_core import earth, rotation
from rins_core._filter_kernels import SUM_F_N, SUM_MOMENT
from rins_core.compensation import GimbalRateSteps
from rins_core.imu_truth import TruthGenerator
from rins_core.ins_filter import interval_sums
from rins_core.nav_errors import attitude_error
from rins_core.schedule import builtin_scheme
from rins_core.strapdown import (
    Calibration,
    NavState,
    Strapdown,
    StrapdownError,
    earth_and_transport_rate,
    navigation_frame_rotation,
    perturbed_state,
    specific_force_increment,
    specific_force_n,
)
from rins_core.trajectory import Scenario, Sway
from rins_core.turntable import BODY_DIAGONAL_C_M_P, Turntable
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


def _specific_force_n(dtheta, dv, out):
    """Each sample's ``dv_sf_n`` as the held channel's update forms it, from its outputs."""
    q = np.concatenate([TRUE_Q[None], out.q_m_n])
    lat = np.concatenate([[TRUE.latitude], out.latitude])
    v = np.concatenate([[TRUE.v_n], out.v_n])
    zero = np.zeros(3)
    rows = []
    for k in range(dtheta.shape[0]):
        # Midpoint extrapolation from the last change (none before the first sample).
        lat_mid = lat[k] + (0.5 * (lat[k] - lat[k - 1]) if k > 0 else 0.0)
        v_mid = v[k] + (0.5 * (v[k] - v[k - 1]) if k > 0 else 0.0)
        w_ie_n, w_en_n, *_ = earth_and_transport_rate.py_func(lat_mid, 0.0, tuple(v_mid))
        zeta = navigation_frame_rotation.py_func(w_ie_n, w_en_n, 1.0 / RATE_HZ)
        dv_sf_m = specific_force_increment.py_func(
            tuple(dtheta[k]), tuple(dv[k]), tuple(dtheta[k - 1] if k > 0 else zero),
            tuple(dv[k - 1] if k > 0 else zero))
        rows.append(specific_force_n.py_func(tuple(q[k]), dv_sf_m, zeta))
    return np.array(rows)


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
    f_n = _specific_force_n(dtheta, dv, every_sample)
    rows = np.concatenate([e.sums for e in epochs])
    q_all = np.concatenate([TRUE_Q[None], every_sample.q_m_n])
    for j in range(7):
        s = slice(100 * j, 100 * (j + 1))
        expected = interval_sums(q_all[100 * j:100 * (j + 1) + 1], dtheta[s], dv[s], 0.01)
        flat = expected.flat()[:SUM_F_N]
        if not full:
            # Bias-only sums: integral C dt and its first moments, zeros elsewhere.
            mask = np.zeros(SUM_F_N, dtype=bool)
            mask[:9] = mask[SUM_MOMENT:SUM_MOMENT + 9] = True
            flat = np.where(mask, flat, 0.0)
        assert np.array_equal(rows[j, :SUM_F_N], flat), j
        # integral f_n dt is the strapdown's own specific-force increment in n, sample by
        # sample (its physics is tested at rest below): the stages again, in Python floats.
        # The attitude one sample late would be 4e-5 to 8e-5 of g T off (measured on these
        # increments).
        g_T = 9.79 * 100 * 0.01
        assert np.max(np.abs(rows[j, SUM_F_N:] - f_n[s].sum(axis=0))) < 1e-14 * g_T, j
    sample = np.concatenate([e.sample for e in epochs])
    assert np.array_equal(sample, np.arange(100, 701, 100))
    assert np.array_equal(np.concatenate([e.q_m_n for e in epochs]),
                          every_sample.q_m_n[99::100])


@pytest.mark.parametrize('full', [True, False])
def test_the_specific_force_sums_of_an_imu_at_rest_on_the_turning_turntable_are_gravity(full):
    # At rest the specific force in n is (0, 0, g) whatever the gimbals do: each interval's
    # integral f_n dt, from exact increments of 300 s of zha16 (moves of 6 deg/s), is g T.
    # Measured: 1e-13 to 5e-11 of g T, and 4.6e-10 on Up in the three intervals where an
    # outer move starts (the 4e-9 m/s a gimbal rate step leaves, module docstring of
    # rins_core.strapdown). The attitude one sample late would be off by up to 1e-3 of g T.
    scenario = Scenario(heading=Sway.constant(0.3), pitch=Sway.constant(0.01),
                        roll=Sway.constant(-0.02))
    turntable = Turntable(builtin_scheme('zha16'))
    n = 30000
    inc = TruthGenerator(scenario, turntable, BODY_DIAGONAL_C_M_P, RATE_HZ).increments(0, n)
    rates = np.stack(turntable.rates(np.arange(n + 1) / RATE_HZ), axis=1)
    steps = GimbalRateSteps(BODY_DIAGONAL_C_M_P, RATE_HZ).changes(
        np.concatenate([[0.0], inc.beta[:-1]]), rates)
    lat, lon, h = (float(x) for x in scenario.position(0.0))
    C_m_n = (scenario.C_b_n(np.zeros(1))[0] @ turntable.C_p_b(np.zeros(1))[0]
             @ BODY_DIAGONAL_C_M_P)
    nav = Strapdown(initial=NavState(C_m_n=C_m_n, v_n=np.zeros(3), latitude=lat,
                                     longitude=lon, height=h), rate_hz=RATE_HZ)
    _, sums = nav.run_with_interval_sums(inc.dtheta_m, inc.dv_m, interval=100, full=full,
                                         gimbal_rate_change=steps)
    g_T = float(earth.normal_gravity(lat, h)) * 1.0
    assert sums.sums.shape[0] == 300
    assert np.max(np.abs(sums.sums[:, SUM_F_N:] - [0.0, 0.0, g_T])) < 1e-9 * g_T


def test_run_refuses_to_go_on_while_a_sample_waits_for_its_pair_in_the_sums():
    # The sums take samples in pairs from the even places of an interval: after 151 samples
    # the last waits for the next one. A run without the sums would skip its pair.
    dtheta, dv = _increments(200)
    nav = Strapdown(initial=TRUE, rate_hz=RATE_HZ)
    nav.run_with_interval_sums(dtheta[:151], dv[:151], interval=100, full=True)
    with pytest.raises(StrapdownError, match='waits for the next one'):
        nav.run(dtheta[151:], dv[151:])
    nav.run_with_interval_sums(dtheta[151:152], dv[151:152], interval=100, full=True)
    nav.run(dtheta[152:], dv[152:])  # the pair is complete: no sample waits
