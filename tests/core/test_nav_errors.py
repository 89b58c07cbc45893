"""Tests for rins_core.nav_errors: closed-form error figures, signs and summaries."""

import math

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from rins_core import earth, nav_errors, rotation
from rins_core.nav_errors import ErrorFigure, NavErrorsError
from rins_core.units import ARCSEC, DEG, NAUTICAL_MILE

EPS = np.finfo(np.float64).eps
LAT = 30.58 * DEG
LON = 114.23 * DEG


def _errors(*, C_nav=None, C_true=None, v_nav=None, dlat=0.0, dlon=0.0, m=3):
    C_true = np.broadcast_to(np.eye(3) if C_true is None else C_true, (m, 3, 3))
    C_nav = C_true if C_nav is None else np.broadcast_to(C_nav, (m, 3, 3))
    v_true = np.zeros((m, 3))
    v_nav = v_true if v_nav is None else np.broadcast_to(v_nav, (m, 3))
    lat = np.full(m, LAT)
    lon = np.full(m, LON)
    return nav_errors.navigation_errors(
        C_b_n_nav=C_nav, v_n_nav=v_nav, latitude_nav=lat + dlat, longitude_nav=lon + dlon,
        C_b_n_true=C_true, v_n_true=v_true, latitude_true=lat, longitude_true=lon)


def test_one_nautical_mile_offsets():
    R_M, R_N = (float(r) for r in earth.radii_of_curvature(LAT))
    e = _errors(dlat=NAUTICAL_MILE / R_M, dlon=-NAUTICAL_MILE / (R_N * math.cos(LAT)))
    # A few roundings in the offset, the addition to L (ulp 1.1e-16 of 0.53 rad against
    # 2.9e-4 rad: 4e-13 relative) and back.
    assert_allclose(e.lat_nmi, 1.0, rtol=1e-12)
    assert_allclose(e.lon_nmi, -1.0, rtol=1e-12)
    d = e.summary().as_dict()
    assert d['lat_error_final_nmi'] == pytest.approx(1.0, rel=1e-12)
    assert d['lon_error_max_nmi'] == pytest.approx(-1.0, rel=1e-12)


def test_longitude_difference_wraps():
    e = nav_errors.navigation_errors(
        C_b_n_nav=np.eye(3)[None], v_n_nav=np.zeros((1, 3)), latitude_nav=[LAT],
        longitude_nav=[math.pi - 1e-9], C_b_n_true=np.eye(3)[None], v_n_true=np.zeros((1, 3)),
        latitude_true=[LAT], longitude_true=[-math.pi + 1e-9])
    # -2e-9 rad after removing one turn; the inputs near pi carry 4.4e-16 of round-off.
    assert e.longitude[0] == pytest.approx(-2e-9, abs=1e-15)


def test_attitude_error_sign_convention():
    eps = 10.0 * ARCSEC
    C_true = rotation.dcm_from_euler(0.4, 0.0, 0.0)
    # The computed frame turned by +eps about Up: C_nav C_true^T = exp(-[phi x]) with
    # phi = [0, 0, eps], i.e. C_nav = Rz(-eps) C_true: the computed heading is eps smaller.
    C_nav = rotation.rz(-eps) @ C_true
    e = _errors(C_nav=C_nav, C_true=C_true)
    # Rotation vectors of 5e-5 rad from 3x3 products: absolute round-off a few eps.
    assert_allclose(e.attitude, np.broadcast_to([0.0, 0.0, eps], (3, 3)), rtol=0,
                    atol=4 * EPS)
    assert_allclose(e.heading, -eps, rtol=0, atol=4 * EPS)
    # Small-angle form: C_nav C_true^T ~ I - [phi x].
    product = C_nav @ C_true.T
    assert_allclose(product, np.eye(3) - rotation.skew([0.0, 0.0, eps]), rtol=0,
                    atol=eps**2)
    # A tilt: phi_E > 0 turns the computed frame about East.
    phi = np.array([3.0, -2.0, 0.0]) * ARCSEC
    e = _errors(C_nav=rotation.dcm_from_rotvec(-phi))
    assert_allclose(e.attitude[0], phi, rtol=0, atol=4 * EPS)
    # For a level vehicle heading North, b = n: the computed pitch (about b_x = East) is
    # -phi_E and the computed roll (about b_y = North) is -phi_N, to second order.
    assert e.pitch[0] == pytest.approx(-phi[0], abs=1e-15)
    assert e.roll[0] == pytest.approx(-phi[1], abs=1e-15)


def test_attitude_error_is_exact_for_large_errors():
    phi = np.array([0.3, -0.2, 1.1])
    assert_allclose(nav_errors.attitude_error(rotation.dcm_from_rotvec(-phi), np.eye(3)), phi,
                    rtol=0, atol=8 * EPS)


def test_error_figure_final_max_rms():
    f = ErrorFigure.of([1.0, -3.0, 2.0])
    assert f.final == 2.0
    assert f.max == -3.0
    assert f.rms == pytest.approx(math.sqrt(14.0 / 3.0), rel=2 * EPS)
    v = ErrorFigure.of([[1.0, 0.0, -1.0], [-2.0, 0.5, 0.0], [0.0, 0.0, 4.0]])
    assert_array_equal(v.final, [0.0, 0.0, 4.0])
    assert_array_equal(v.max, [-2.0, 0.5, 4.0])
    assert_allclose(v.rms, np.sqrt([5.0 / 3, 0.25 / 3, 17.0 / 3]), rtol=2 * EPS)
    with pytest.raises(NavErrorsError, match='empty'):
        ErrorFigure.of(np.zeros((0, 3)))


def test_summary_keys_and_units():
    eps = 2.0 * ARCSEC
    e = _errors(C_nav=rotation.rz(-eps), v_nav=[0.1, -0.2, 0.0], dlat=1e-7, m=4)
    assert len(e) == 4
    d = e.summary().as_dict()
    for quantity, unit in [('attitude', 'arcsec'), ('heading', 'arcsec'), ('pitch', 'arcsec'),
                           ('roll', 'arcsec'), ('velocity', 'mps'), ('lat', 'nmi'),
                           ('lon', 'nmi')]:
        for stat in ('final', 'max', 'rms'):
            assert f'{quantity}_error_{stat}_{unit}' in d
    assert len(d) == 21
    # Converted once to arcsec: 2 arcsec about Up, within the round-off of 1e-5 rad.
    assert_allclose(d['attitude_error_rms_arcsec'], [0.0, 0.0, 2.0], rtol=0, atol=1e-9)
    assert d['heading_error_final_arcsec'] == pytest.approx(-2.0, abs=1e-9)
    assert d['velocity_error_max_mps'] == [0.1, -0.2, 0.0]
    assert isinstance(d['lat_error_final_nmi'], float)
    R_M = float(earth.radii_of_curvature(LAT)[0])
    assert d['lat_error_final_nmi'] == pytest.approx(1e-7 * R_M / NAUTICAL_MILE, rel=1e-8)


def test_shape_validation():
    with pytest.raises(NavErrorsError, match='v_n_nav'):
        nav_errors.navigation_errors(
            C_b_n_nav=np.eye(3)[None], v_n_nav=np.zeros((2, 3)), latitude_nav=[LAT],
            longitude_nav=[LON], C_b_n_true=np.eye(3)[None], v_n_true=np.zeros((1, 3)),
            latitude_true=[LAT], longitude_true=[LON])
