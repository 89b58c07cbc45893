"""
Tests for rins_core.coarse_alignment: the closed-form gravity integral, Wahba's solution,
the error-free alignment on the swaying ship with the gimbals turning, its accuracy with
the Table 4 errors, chunking and validation.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest
import scipy.integrate

from rins_core import rotation
from rins_core.coarse_alignment import (
    CoarseAlignment,
    CoarseAlignmentError,
    earth_turn_n0,
    gravity_integral_n0,
    wahba_svd,
)
from rins_core.compensation import vehicle_attitude
from rins_core.earth import OMEGA_IE, normal_gravity
from rins_core.imu_model import ImuErrorInjector, default_error_model
from rins_core.imu_truth import TruthGenerator
from rins_core.nav_errors import attitude_error
from rins_core.schedule import builtin_scheme
from rins_core.trajectory import Scenario
from rins_core.turntable import BODY_DIAGONAL_C_M_P, Turntable
from rins_core.units import ARCSEC, DEG

LAT = 30.58 * DEG
RATE_HZ = 100.0
MOUNTS = {'traditional': np.eye(3), 'body_diagonal': BODY_DIAGONAL_C_M_P}


def test_earth_turn_is_a_rotation_about_the_earth_axis():
    C = earth_turn_n0(LAT, 3600.0)
    axis = np.array([0.0, math.cos(LAT), math.sin(LAT)])
    assert_allclose(C @ axis, axis, atol=1e-16)
    assert rotation.rotvec_from_dcm(C) @ axis == pytest.approx(OMEGA_IE * 3600.0, rel=1e-13)


def test_gravity_integral_closed_form_against_quadrature():
    t = np.array([1e-3, 10.0, 120.0, 3600.0])
    g = float(normal_gravity(LAT, 0.0))
    got = gravity_integral_n0(LAT, 0.0, t)
    for k, tk in enumerate(t):
        for axis in range(3):
            value, _ = scipy.integrate.quad(
                lambda s, a=axis: (earth_turn_n0(LAT, s) @ [0.0, 0.0, g])[a], 0.0, tk,
                epsabs=1e-13, epsrel=1e-13)
            # quad's own accuracy, relative to the integral's size g t.
            assert got[k, axis] == pytest.approx(value, abs=1e-12 * g * tk)


def test_wahba_recovers_a_rotation_from_exact_vectors():
    rng = np.random.default_rng(2)
    C = rotation.dcm_from_euler(1.2, -0.4, 0.3)
    b = rng.standard_normal((5, 3))
    assert_allclose(wahba_svd(b @ C.T, b), C, atol=1e-14)


def _align(mount, seconds, *, errors=None, seed=1, chunk=1000):
    scenario = Scenario()
    turntable = Turntable(builtin_scheme('zha16'))
    C_m_p = MOUNTS[mount]
    truth = TruthGenerator(scenario, turntable, C_m_p, RATE_HZ)
    n = int(seconds * RATE_HZ)
    inc = truth.increments(0, n)
    dtheta, dv = inc.dtheta_m, inc.dv_m
    if errors is not None:
        dtheta, dv = ImuErrorInjector(errors, RATE_HZ, seed=seed).apply(dtheta, dv)
    coarse = CoarseAlignment(latitude=scenario.latitude, height=0.0, rate_hz=RATE_HZ)
    for k in range(0, n, chunk):
        coarse.add(dtheta[k:k + chunk], dv[k:k + chunk])
    C_m_n = coarse.solve()
    C_b_n = vehicle_attitude(C_m_n, inc.alpha[-1], inc.beta[-1], C_m_p)
    true_C_b_n = scenario.C_b_n(seconds)
    heading = rotation.euler_from_dcm(C_b_n)[0] - rotation.euler_from_dcm(true_C_b_n)[0]
    return attitude_error(C_b_n, true_C_b_n), float(heading), C_m_n


@pytest.mark.parametrize('mount', sorted(MOUNTS))
def test_error_free_alignment_on_the_swaying_ship_with_turning_gimbals(mount):
    phi, heading, _ = _align(mount, 120.0)
    # The integration's own error (two-sample forms over the sway and 6 deg/s moves) is
    # 0.2 arcsec of heading; a missing rotation compensation tilts the gravity sum by arcsec
    # per move (minutes of heading), a wrong sign of the Earth turn gives 2 Omega t cos L
    # = 0.86 deg of heading.
    assert abs(heading) < 1.0 * ARCSEC
    assert np.max(np.abs(phi[:2])) < 0.1 * ARCSEC


@pytest.mark.parametrize('mount', sorted(MOUNTS))
def test_table4_errors_heading_within_a_few_tenths_of_a_degree_after_120_s(mount):
    for seed in (1, 2, 3):
        phi, heading, _ = _align(mount, 120.0, errors=default_error_model(), seed=seed)
        # The installation errors (10 arcsec accelerometer, 5 arcsec gyro, on every axis)
        # act as a tilt that changes with the IMU's orientation, against the gravity turn
        # Omega cos L t = 7.5e-3 rad after 120 s: about 2 x 4.8e-5 / 7.5e-3 rad = 0.74 deg
        # at most; the level error is of the order of the installation angles.
        assert abs(heading) < 0.75 * DEG, (seed, heading / DEG)
        assert np.max(np.abs(phi[:2])) < 30.0 * ARCSEC, (seed, phi / ARCSEC)


def test_chunking_does_not_change_the_result():
    _, _, a = _align('body_diagonal', 30.0, chunk=3000)
    _, _, b = _align('body_diagonal', 30.0, chunk=7)
    assert np.array_equal(a, b)


def test_validation():
    with pytest.raises(CoarseAlignmentError, match='latitude'):
        CoarseAlignment(latitude=2.0, height=0.0, rate_hz=RATE_HZ)
    with pytest.raises(CoarseAlignmentError, match='epoch_s'):
        CoarseAlignment(latitude=LAT, height=0.0, rate_hz=RATE_HZ, epoch_s=0.015)
    coarse = CoarseAlignment(latitude=LAT, height=0.0, rate_hz=RATE_HZ)
    coarse.add(np.zeros((150, 3)), np.zeros((150, 3)))
    with pytest.raises(CoarseAlignmentError, match='at least 2 epochs'):
        coarse.solve()
    with pytest.raises(CoarseAlignmentError, match='same number'):
        coarse.add(np.zeros((2, 3)), np.zeros((3, 3)))
