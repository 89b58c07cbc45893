"""
The compiled stages of rins_core.strapdown one by one, against independent formulas (the
vectorised Earth model, DCM products, vector identities) and closed forms. The kernel that
chains them is tested end to end in test_strapdown.py; these pin each stage's own contract
for the code that reuses them (filters, calibration).
"""

import numpy as np
from numpy.testing import assert_allclose
import pytest

from rins_core import earth, rotation
from rins_core.strapdown import (
    attitude_update,
    compensate_increment,
    coning_rotation_vector,
    earth_and_transport_rate,
    error_matrix,
    navigation_frame_rotation,
    position_increment,
    specific_force_increment,
    specific_force_n,
    velocity_update,
)
from rins_core.units import ARCSEC, DEG

EPS = np.finfo(np.float64).eps
DT = 0.01


def _t(v):
    """A vector as the tuple the stages take."""
    return tuple(float(x) for x in v)


@pytest.fixture
def rng():
    return np.random.default_rng(20250101)


def test_compensate_increment_inverts_the_error_model(rng):
    M = error_matrix(rng.uniform(-50, 50, 3) * 1e-6, rng.uniform(-20, 20, 6) * ARCSEC)
    inverse = np.linalg.inv(M)
    for _ in range(20):
        true = rng.standard_normal(3) * 1e-3
        bias = rng.standard_normal(3) * 1e-8
        measured = M @ true + bias
        got = np.array(compensate_increment(_t(measured), _t(bias), inverse))
        # A few roundings of |true| in the product, the subtraction and the inversion;
        # a transposed matrix or a sign of the bias would be off by ~1e-5 |true|.
        assert_allclose(got, true, rtol=0, atol=8 * EPS * np.max(np.abs(true)))


def test_earth_and_transport_rate_match_the_earth_module(rng):
    for _ in range(50):
        lat = rng.uniform(-80, 80) * DEG
        h = rng.uniform(-100, 5000)
        v = np.array([rng.uniform(-30, 30), rng.uniform(-30, 30), 0.0])
        w_ie_n, w_en_n, R_M_h, R_N_h, cos_lat = earth_and_transport_rate(lat, h, _t(v))
        R_M, R_N = earth.radii_of_curvature(lat)
        # Same closed forms through different library calls (tan against sin / cos): a few
        # ulps relative.
        assert_allclose(w_ie_n, earth.earth_rate_n(lat), rtol=4 * EPS, atol=0)
        assert_allclose(w_en_n, earth.transport_rate_n(lat, h, v), rtol=8 * EPS, atol=0)
        assert_allclose([R_M_h, R_N_h, cos_lat], [R_M + h, R_N + h, np.cos(lat)],
                        rtol=2 * EPS, atol=0)
        zeta = navigation_frame_rotation(w_ie_n, w_en_n, DT)
        assert_allclose(zeta, (np.array(w_ie_n) + np.array(w_en_n)) * DT, rtol=2 * EPS,
                        atol=0)


def test_rotation_compensation_is_savages_exact_form_to_second_order(rng):
    # Constant-direction rotation a over the interval, constant specific force (no previous
    # motion, so no sculling): Savage's exact dv_sf = v + (1 - cos|a|)/|a|^2 a x v
    # + (1 - sin|a|/|a|)/|a|^2 a x (a x v). Dropping its next terms leaves
    # |a|^2/24 |a x v| + |a|^2/120 |a x (a x v)| <= |a|^3 |v| / 20.
    zero = (0.0, 0.0, 0.0)
    for size in (1e-3, 1e-2, 0.1):
        a = rng.standard_normal(3)
        a *= size / np.linalg.norm(a)
        v = rng.standard_normal(3) * 0.1
        n = np.linalg.norm(a)
        exact = (v + (1 - np.cos(n)) / n**2 * np.cross(a, v)
                 + (1 - np.sin(n) / n) / n**2 * np.cross(a, np.cross(a, v)))
        got = np.array(specific_force_increment(_t(a), _t(v), zero, zero))
        error = np.linalg.norm(got - exact)
        assert error <= n**3 * np.linalg.norm(v) / 20 + 8 * EPS * np.linalg.norm(v)
        # ... and it is second order: without the 1/6 term it errs by ~|a|^2 |v| / 6.
        first_order = v + 0.5 * np.cross(a, v)
        assert np.linalg.norm(first_order - exact) > 10 * error


def test_sculling_term_is_the_previous_sample_form(rng):
    dtheta, dv, dtheta_prev, dv_prev = (rng.standard_normal(3) * s
                                        for s in (1e-3, 0.1, 1e-3, 0.1))
    got = np.array(specific_force_increment(_t(dtheta), _t(dv), _t(dtheta_prev),
                                            _t(dv_prev)))
    expected = (dv + 0.5 * np.cross(dtheta, dv) + np.cross(dtheta, np.cross(dtheta, dv)) / 6
                + (np.cross(dtheta_prev, dv) + np.cross(dv_prev, dtheta)) / 12)
    # Same terms, summed in another order: a few ulps of |dv|; a sign error in the
    # sculling term would be ~1e-4 |dv|.
    assert_allclose(got, expected, rtol=0, atol=8 * EPS * np.linalg.norm(dv))


def test_velocity_update_keeps_an_imu_at_rest_at_rest():
    # At rest on the Earth, n fixed to the Earth: C_m_n is constant and f_n = [0, 0, g]. The
    # measured dv_m is C_n_m f_n dt, dtheta_m is C_n_m w_ie_n dt; the rotation compensation
    # 1/2 dtheta x dv and the frame term -1/2 zeta x dv_sf_n cancel to first order; what is
    # left is (1/6 - 1/4) w x (w x f) dt^3, at most Omega^2 g dt^3 / 12 = 4.4e-15 m/s. A
    # wrong sign of either term leaves Omega g dt^2 = 7e-9 m/s.
    lat, h = 30.58 * DEG, 0.0
    C_m_n = rotation.dcm_from_euler(30.0 * DEG, 2.0 * DEG, -3.0 * DEG)
    q_m_n = _t(rotation.quat_from_dcm(C_m_n))
    g = float(earth.normal_gravity(lat))
    w_ie_n, w_en_n, *_ = earth_and_transport_rate(lat, h, (0.0, 0.0, 0.0))
    zeta = navigation_frame_rotation(w_ie_n, w_en_n, DT)
    dtheta = C_m_n.T @ np.array(w_ie_n) * DT
    dv = C_m_n.T @ np.array([0.0, 0.0, g]) * DT
    dv_sf_m = specific_force_increment(_t(dtheta), _t(dv), _t(dtheta), _t(dv))
    v_new = velocity_update((0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                            specific_force_n(q_m_n, dv_sf_m, zeta), w_ie_n, w_en_n, DT)
    assert v_new[2] == 0.0  # the vertical channel is held
    assert np.max(np.abs(v_new[:2])) < 1e-14


def test_velocity_update_coriolis_of_a_moving_vehicle():
    # No specific force increment: the velocity changes by -(2 w_ie_n + w_en_n) x v dt,
    # horizontal components (v_U = 0).
    lat, h = 45.0 * DEG, 10.0
    v = (10.0, -4.0, 0.0)
    w_ie_n, w_en_n, *_ = earth_and_transport_rate(lat, h, v)
    zero = (0.0, 0.0, 0.0)
    v_new = velocity_update(v, v, zero, w_ie_n, w_en_n, DT)
    expected = np.array(v) - np.cross(2 * np.array(w_ie_n) + np.array(w_en_n), v) * DT
    # Round-off of |v| (1e-14 m/s); the change itself is 1e-5 m/s.
    assert_allclose(v_new[:2], expected[:2], rtol=0, atol=4 * EPS * 10.0)
    assert v_new[2] == 0.0


def test_position_increment_is_the_position_rate_of_the_mean_velocity(rng):
    for _ in range(20):
        lat = rng.uniform(-80, 80) * DEG
        h = rng.uniform(0, 1000)
        v0, v1 = (np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), 0.0])
                  for _ in range(2))
        _, _, R_M_h, R_N_h, cos_lat = earth_and_transport_rate(lat, h, _t(v0))
        d_lat, d_lon = position_increment(_t(v0), _t(v1), R_M_h, R_N_h, cos_lat, DT)
        lat_rate, lon_rate = earth.position_rate(lat, h, 0.5 * (v0 + v1))
        assert_allclose([d_lat, d_lon], [lat_rate * DT, lon_rate * DT], rtol=4 * EPS, atol=0)


def test_attitude_update_composes_frame_and_body_rotations(rng):
    for body_angle in (1e-3, 0.3):  # the series and the library branch of the quaternion
        C_m_n = rotation.dcm_from_rotvec(rng.standard_normal(3))
        phi = rng.standard_normal(3)
        phi *= body_angle / np.linalg.norm(phi)
        zeta = rng.standard_normal(3) * 1e-6
        q = attitude_update(_t(rotation.quat_from_dcm(C_m_n)), _t(phi), _t(zeta))
        assert abs(np.linalg.norm(q) - 1.0) < 2 * EPS
        expected = rotation.dcm_from_rotvec(-zeta) @ C_m_n @ rotation.dcm_from_rotvec(phi)
        # A few ulps of rotation; exchanging the sides or the sign of zeta would move it by
        # |phi| or 2e-6 rad.
        assert_allclose(rotation.dcm_from_quat(np.array(q)), expected, rtol=0, atol=8 * EPS)


def test_three_sample_coning_equals_two_sample_for_linear_rates(rng):
    # w(t) = a + b t: increments dtheta_j = (a + b t_j) h at the interval midpoints t_j, and
    # both previous-sample forms reduce to -1/12 b h^2 x dtheta_k (module docstring).
    a = rng.standard_normal(3) * 0.1
    b = rng.standard_normal(3) * 0.5
    h = DT
    dtheta = [(a + b * (j + 0.5) * h) * h for j in range(3)]
    two = np.array(coning_rotation_vector(_t(dtheta[2]), _t(dtheta[1]), _t(dtheta[0]), False))
    three = np.array(coning_rotation_vector(_t(dtheta[2]), _t(dtheta[1]), _t(dtheta[0]), True))
    closed = dtheta[2] + np.cross(-b * h * h / 12.0, dtheta[2])
    scale = np.linalg.norm(dtheta[2])
    # The coning term is ~|b| h^2 |dtheta| / 12 = 4e-8 of |dtheta|; round-off is eps.
    assert_allclose(two, closed, rtol=0, atol=8 * EPS * scale)
    assert_allclose(three, closed, rtol=0, atol=8 * EPS * scale)
    assert np.linalg.norm(two - dtheta[2]) > 1e-9 * scale
