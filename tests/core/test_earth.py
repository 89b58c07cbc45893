"""Tests for rins_core.earth: WGS-84 closed forms and identities, ENU frame."""

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from rins_core import earth, units

DEG, NAUTICAL_MILE = units.DEG, units.NAUTICAL_MILE
EPS = np.finfo(np.float64).eps
ARCMIN = DEG / 60.0
a, b = earth.A, earth.B


def _textbook_radii(lat):
    """R_M and R_N in the a, b form (Groves 2.105-2.106 rewritten), independent of e^2."""
    c, s = np.cos(lat), np.sin(lat)
    d = a * a * c * c + b * b * s * s
    return (a * b) ** 2 / d**1.5, a * a / np.sqrt(d)


def _meridian_point(lat):
    """Point (p, z) of the meridian ellipse at geodetic latitude lat, via reduced latitude."""
    beta = np.arctan2(b * np.sin(lat), a * np.cos(lat))
    return np.stack([a * np.cos(beta), b * np.sin(beta)], axis=-1)


# ------------------------------------------------------------------------------ constants


def test_defining_and_derived_constants():
    # TR8350.2 table 3.1 defining constants: exact as typed.
    assert earth.A == 6378137.0
    assert earth.F == 1.0 / 298.257223563
    assert earth.OMEGA_IE == 7.292115e-5
    assert earth.GM == 3.986004418e14
    # TR8350.2 table 3.3 derived constants, quoted to 4 decimals (m) and 14 decimals.
    assert abs(earth.B - 6356752.3142) < 5e-5
    assert abs(earth.E2 - 6.69437999014e-3) < 5e-15
    assert abs(earth.M_RATIO - 0.00344978650684) < 5e-15


def test_somigliana_constant():
    # TR8350.2 quotes k = 0.00193185265241, derived from gamma_e and gamma_p, which it
    # rounds to 1e-10 m/s^2: each contributes up to 5e-11 / 9.78 = 5.1e-12 to k.
    assert abs(earth.SOMIGLIANA_K - 0.00193185265241) < 1.1e-11


def test_sidereal_day():
    # Omega is quoted to 7 digits (1.4e-7 relative, 0.012 s of the 86164.0905 s day).
    assert abs(2.0 * np.pi / earth.OMEGA_IE - 86164.0905) < 0.015


# -------------------------------------------------------------------------------- gravity


def test_normal_gravity_at_equator_and_pole():
    # Equator: sin(0) = 0, so gamma_e comes out untouched.
    assert earth.normal_gravity(0.0) == 9.7803253359
    # Pole: gamma_e (1 + k) / sqrt(1 - e^2) = gamma_p; about six roundings.
    assert_allclose(earth.normal_gravity(np.pi / 2), 9.8321849378, rtol=4 * EPS, atol=0)
    # Symmetric about the equator (sin^2): exact.
    assert earth.normal_gravity(-np.pi / 2) == earth.normal_gravity(np.pi / 2)


def test_normal_gravity_matches_textbook_somigliana():
    rng = np.random.default_rng(1)
    lat = np.concatenate([[45.0 * DEG], rng.uniform(-np.pi / 2, np.pi / 2, 200)])
    c2, s2 = np.cos(lat) ** 2, np.sin(lat) ** 2
    ge, gp = earth.GAMMA_EQUATOR, earth.GAMMA_POLE
    textbook = (a * ge * c2 + b * gp * s2) / np.sqrt(a * a * c2 + b * b * s2)
    # Algebraically identical forms, about ten roundings each.
    assert_allclose(earth.normal_gravity(lat), textbook, rtol=1e-15, atol=0)
    # Sanity: 9.806 m/s^2 at 45 deg, between the equator and pole values.
    assert 9.8061 < earth.normal_gravity(45.0 * DEG) < 9.8063


def test_normal_gravity_vertical_gradient():
    lat = np.array([0.0, 30.58 * DEG, 45.0 * DEG, 80.0 * DEG])
    g0 = earth.normal_gravity(lat)
    dh = 100.0
    fd = (earth.normal_gravity(lat, dh) - earth.normal_gravity(lat, -dh)) / (2.0 * dh)
    s2 = np.sin(lat) ** 2
    analytic = -2.0 * g0 / a * (1.0 + earth.F + earth.M_RATIO - 2.0 * earth.F * s2)
    # Central differences are exact for a quadratic in h; round-off 2 ulp(9.8) / 200 m
    # is 2e-17 s^-2, 1e-11 of the gradient.
    assert_allclose(fd, analytic, rtol=1e-10, atol=0)
    # The conventional free-air gradient 0.3086 mGal/m at mid latitude, 4 digits.
    assert abs(fd[2] - (-3.086e-6)) < 0.5e-9
    # Free-air (spherical) approximation -2 g / a: the ellipsoidal terms f + m - 2 f s^2
    # are below 0.7 %.
    assert_allclose(fd, -2.0 * g0 / a, rtol=7e-3, atol=0)


def test_normal_gravity_second_order_height_term():
    lat = np.array([0.0, 45.0 * DEG, 90.0 * DEG])
    g0 = earth.normal_gravity(lat)
    dh = 10000.0
    second = (earth.normal_gravity(lat, dh) + earth.normal_gravity(lat, -dh) - 2.0 * g0) / dh**2
    # Like the inverse-square law (a / (a + h))^2: 6 g / a^2. The numerator is 1.4e-4 m/s^2,
    # its round-off ~4 ulp(9.8) = 7e-15 m/s^2, i.e. 5e-11 relative.
    assert_allclose(second, 6.0 * g0 / a**2, rtol=1e-9, atol=0)
    # No height, no correction: the factor is exactly 1.
    assert_array_equal(earth.normal_gravity(lat, 0.0), g0)


def test_gravity_vector_points_down():
    lat = np.random.default_rng(2).uniform(-1.5, 1.5, size=(3, 4))
    g = earth.gravity_n(lat, 50.0)
    assert g.shape == (3, 4, 3)
    assert_array_equal(g[..., :2], 0.0)
    assert_array_equal(g[..., 2], -earth.normal_gravity(lat, 50.0))


# -------------------------------------------------------------------------------- radii


def test_radii_at_equator_and_pole():
    R_M, R_N = earth.radii_of_curvature(0.0)
    # sin(0) = 0: no arithmetic beyond a (1 - e^2).
    assert R_N == a
    assert R_M == a * (1.0 - earth.E2)
    R_M, R_N = earth.radii_of_curvature(np.pi / 2)
    # a^2 / b through e^2 = 1 - (b/a)^2 and a 3/2 power: a few roundings.
    assert_allclose([R_M, R_N], a * a / b, rtol=4 * EPS, atol=0)
    # TR8350.2 table 3.3 polar radius of curvature, quoted to 4 decimals.
    assert abs(R_N - 6399593.6258) < 5e-5


def test_radii_match_the_ellipse_geometry():
    lat = np.random.default_rng(3).uniform(-np.pi / 2, np.pi / 2, 500)
    R_M, R_N = earth.radii_of_curvature(lat)
    tb_M, tb_N = _textbook_radii(lat)
    # Same quantities written with a and b instead of e^2: a few roundings.
    assert_allclose(R_M, tb_M, rtol=1e-15, atol=0)
    assert_allclose(R_N, tb_N, rtol=1e-15, atol=0)
    # R_N is the distance from the surface to the polar axis along the normal:
    # p = R_N cos L and z = R_N (1 - e^2) sin L on the meridian ellipse. Round-off of
    # arctan2, sin and cos, a few ulps of 6.4e6 m.
    pz = _meridian_point(lat)
    assert_allclose(pz[:, 0], R_N * np.cos(lat), rtol=0, atol=1e-8)
    assert_allclose(pz[:, 1], R_N * (1.0 - earth.E2) * np.sin(lat), rtol=0, atol=1e-8)


def test_meridian_radius_is_the_arc_length_rate():
    lat = np.linspace(-1.5, 1.5, 31)
    dlat = 1e-5
    chord = np.linalg.norm(_meridian_point(lat + dlat) - _meridian_point(lat - dlat), axis=-1)
    R_M, _ = earth.radii_of_curvature(lat)
    # chord / arc = 1 - dlat^2 / 6 (2e-11) plus the variation of R_M (same order); the
    # positions' round-off (~1e-9 m on a 127 m chord) is 1e-11.
    assert_allclose(chord / (2.0 * dlat), R_M, rtol=1e-9, atol=0)


# ------------------------------------------------------------------- Earth and transport


def test_earth_rate_closed_forms():
    Omega = 7.292115e-5
    # cos(0) = 1, sin(0) = 0: exact.
    assert_array_equal(earth.earth_rate_n(0.0), [0.0, Omega, 0.0])
    # cos(fl(pi/2)) = 6.1e-17, so the North component is Omega * 6.1e-17 = 4.5e-21.
    assert_allclose(earth.earth_rate_n(np.pi / 2), [0.0, 0.0, Omega], rtol=0, atol=1e-20)
    # The South pole: Earth rate points down in ENU.
    assert_allclose(earth.earth_rate_n(-np.pi / 2), [0.0, 0.0, -Omega], rtol=0, atol=1e-20)
    lat = np.random.default_rng(4).uniform(-np.pi / 2, np.pi / 2, (5, 6))
    w = earth.earth_rate_n(lat)
    assert w.shape == (5, 6, 3)
    # |w_ie_n| = Omega at every latitude, a couple of roundings; no East component.
    assert_allclose(np.linalg.norm(w, axis=-1), Omega, rtol=4 * EPS, atol=0)
    assert_array_equal(w[..., 0], 0.0)


def test_transport_rate_closed_form():
    lat, h = 30.58 * DEG, 120.0
    v_n = np.array([7.0, -3.0, 0.5])
    R_M, R_N = _textbook_radii(lat)
    expected = [3.0 / (R_M + h), 7.0 / (R_N + h), 7.0 * np.tan(lat) / (R_N + h)]
    # A division or two on top of the radii's own round-off: a few ulps.
    assert_allclose(earth.transport_rate_n(lat, h, v_n), expected, rtol=4e-15, atol=0)


def test_transport_rate_at_the_equator():
    # East at the equator: n turns about North at v / (a + h); exact arithmetic on a.
    w = earth.transport_rate_n(0.0, 10.0, [5.0, 0.0, 0.0])
    assert_array_equal(w, [0.0, 5.0 / (a + 10.0), 0.0])
    # North at the equator: n turns about -East (Up tilts North) at v / (R_M + h).
    w = earth.transport_rate_n(0.0, 0.0, [0.0, 5.0, 0.0])
    assert_array_equal(w, [-5.0 / (a * (1.0 - earth.E2)), 0.0, 0.0])


def test_transport_rate_is_the_position_rate_in_n():
    # w_en_n = [-dL/dt, dlambda/dt cos L, dlambda/dt sin L] (Groves 5.44).
    rng = np.random.default_rng(5)
    lat = rng.uniform(-1.4, 1.4, 300)
    h = rng.uniform(-100.0, 10000.0, 300)
    v_n = rng.normal(scale=20.0, size=(300, 3))
    lat_rate, lon_rate = earth.position_rate(lat, h, v_n)
    w = earth.transport_rate_n(lat, h, v_n)
    expected = np.stack([-lat_rate, lon_rate * np.cos(lat), lon_rate * np.sin(lat)], -1)
    # cos L / cos L and tan L = sin L / cos L in floating point: a few ulps.
    assert_allclose(w, expected, rtol=8 * EPS, atol=0)
    # The vertical velocity plays no part.
    v_flat = v_n.copy()
    v_flat[:, 2] = 0.0
    assert_array_equal(earth.transport_rate_n(lat, h, v_flat), w)


def test_position_rate_closed_forms():
    # Equator, h = 0: one division by a(1 - e^2) and by a; cos(0) = 1.
    lat_rate, lon_rate = earth.position_rate(0.0, 0.0, [10.0, 10.0, 0.0])
    assert lat_rate == 10.0 / (a * (1.0 - earth.E2))
    assert lon_rate == 10.0 / a
    # 60 deg, 1000 m: the parallel's radius is (R_N + h) cos 60 = (R_N + h) / 2.
    lat, h = 60.0 * DEG, 1000.0
    R_M, R_N = _textbook_radii(lat)
    lat_rate, lon_rate = earth.position_rate(lat, h, [4.0, -2.0, 9.0])
    # cos(fl(60 deg)) = 0.5 to an ulp, plus the radii's few roundings.
    assert_allclose(lat_rate, -2.0 / (R_M + h), rtol=4e-15, atol=0)
    assert_allclose(lon_rate, 4.0 / ((R_N + h) * 0.5), rtol=4e-15, atol=0)


def test_position_rate_moves_along_the_meridian_ellipse():
    # Integrating dL/dt for a North velocity: distance along the surface = v t.
    lat0, v, t = 0.7, 15.0, 60.0
    # R_M varies by 1e-6 over the 6e-5 rad covered: the midpoint rule is exact to 1e-13.
    lat_rate, _ = earth.position_rate(lat0, 0.0, [0.0, v, 0.0])
    lat_mid = lat0 + 0.5 * lat_rate * t
    lat_rate_mid, _ = earth.position_rate(lat_mid, 0.0, [0.0, v, 0.0])
    lat1 = lat0 + lat_rate_mid * t
    # Arc length from chords of the ellipse itself, 900 m in 100 pieces (chord/arc error
    # (9 m / R)^2 / 24 ~ 1e-13); round-off of 1e-9 m per point is 1e-11 of 900 m.
    grid = np.linspace(lat0, lat1, 101)
    arc = np.linalg.norm(np.diff(_meridian_point(grid), axis=0), axis=-1).sum()
    assert_allclose(arc, v * t, rtol=1e-10, atol=0)


# ---------------------------------------------------------------- error in nautical miles


def test_nautical_miles_require_keywords():
    with pytest.raises(TypeError):
        earth.nautical_miles_of_position_error(ARCMIN, 0.0, 0.0)


def test_one_arcminute_in_nautical_miles():
    north, east = earth.nautical_miles_of_position_error(
        latitude_error=ARCMIN, longitude_error=ARCMIN, latitude=0.0
    )
    # At the equator R_M = a (1 - e^2) and R_N cos L = a exactly: one multiply, one divide.
    assert_allclose(north, ARCMIN * a * (1.0 - earth.E2) / NAUTICAL_MILE, rtol=2 * EPS, atol=0)
    assert_allclose(east, ARCMIN * a / NAUTICAL_MILE, rtol=2 * EPS, atol=0)
    # Sanity: 1842.90 m per arcminute of latitude at the equator (0.9951 nmi) and the
    # geographical mile of 1855.3248 m along it; both quoted values rounded to the last digit.
    assert abs(north * NAUTICAL_MILE - 1842.90) < 0.005
    assert abs(east * NAUTICAL_MILE - 1855.3248) < 5e-5
    # Sanity only: the nautical mile was defined as an arcminute of latitude near 45 deg.
    north45, _ = earth.nautical_miles_of_position_error(
        latitude_error=ARCMIN, longitude_error=0.0, latitude=45.0 * DEG
    )
    assert abs(north45 - 1.0) < 2e-3


def test_nautical_miles_keep_north_and_east_apart():
    rng = np.random.default_rng(6)
    lat = rng.uniform(-1.4, 1.4, 100)
    dlat = rng.normal(scale=1e-5, size=100)
    dlon = rng.normal(scale=1e-5, size=100)
    north, east = earth.nautical_miles_of_position_error(
        latitude_error=dlat, longitude_error=dlon, latitude=lat
    )
    R_M, R_N = _textbook_radii(lat)
    # docs/design.md section 4: dL R_M / 1852 and dlambda R_N cos L / 1852; a few ulps.
    assert_allclose(north, dlat * R_M / 1852.0, rtol=4e-15, atol=0)
    assert_allclose(east, dlon * R_N * np.cos(lat) / 1852.0, rtol=4e-15, atol=0)
    # A latitude error shows only in the North figure and vice versa (catches a swap).
    n_only, e_zero = earth.nautical_miles_of_position_error(
        latitude_error=dlat, longitude_error=0.0, latitude=lat
    )
    assert_array_equal(n_only, north)
    assert_array_equal(e_zero, 0.0)


# ------------------------------------------------------------------------- vectorisation


@pytest.mark.parametrize('shape', [(7,), (3, 4)])
def test_vectorised_equals_loop(shape):
    rng = np.random.default_rng(7)
    lat = rng.uniform(-1.5, 1.5, shape)
    h = rng.uniform(-100.0, 10000.0, shape)
    v_n = rng.normal(scale=10.0, size=shape + (3,))
    dlat, dlon = rng.normal(scale=1e-5, size=(2,) + shape)
    cases = [
        (earth.radii_of_curvature, (lat,), {}),
        (earth.normal_gravity, (lat, h), {}),
        (earth.gravity_n, (lat, h), {}),
        (earth.earth_rate_n, (lat,), {}),
        (earth.transport_rate_n, (lat, h, v_n), {}),
        (earth.position_rate, (lat, h, v_n), {}),
        (earth.nautical_miles_of_position_error, (),
         {'latitude_error': dlat, 'longitude_error': dlon, 'latitude': lat}),
    ]
    for func, args, kwargs in cases:
        batched = func(*args, **kwargs)
        batched = batched if isinstance(batched, tuple) else (batched,)
        for idx in np.ndindex(*shape):
            single = func(*[x[idx] for x in args], **{k: x[idx] for k, x in kwargs.items()})
            single = single if isinstance(single, tuple) else (single,)
            for bat, one in zip(batched, single, strict=True):
                assert bat[idx].shape == np.shape(one)
                # Vectorised transcendental functions may round differently by an ulp.
                assert_allclose(bat[idx], one, rtol=4 * EPS, atol=0)


def test_scalar_height_broadcasts_over_latitudes():
    lat = np.linspace(-1.5, 1.5, 11)
    g = earth.normal_gravity(lat, 250.0)
    assert g.shape == lat.shape
    # Broadcasting a scalar is the same computation element by element (an ulp at most).
    assert_allclose(g, [earth.normal_gravity(x, 250.0) for x in lat], rtol=2 * EPS, atol=0)


def test_array_radii_and_gravity_are_the_scalar_kernels_bit_for_bit():
    # One implementation: the array forms run the kernels the compiled navigators call, so
    # a batch run's error figures (radii) and a kernel's gravity agree to the last bit.
    rng = np.random.default_rng(11)
    lat = np.concatenate([rng.uniform(-np.pi / 2, np.pi / 2, 2001), [0.0, np.pi / 2, -0.0]])
    h = rng.uniform(-500.0, 30000.0, lat.shape)
    R_M, R_N = earth.radii_of_curvature(lat.reshape(-1, 3))
    g = earth.normal_gravity(lat, h)
    for i, x in enumerate(lat):
        assert (R_M.reshape(-1)[i], R_N.reshape(-1)[i]) == earth.radii_kernel(x)
        assert g[i] == earth.normal_gravity_kernel(x, h[i])
