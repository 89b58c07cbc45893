"""
WGS-84 Earth model: radii of curvature, normal gravity, Earth and transport rate.

All vectors are in the local level frame ``n`` = East-North-Up.

References
----------
NIMA TR8350.2 (2000), Department of Defense World Geodetic System 1984, 3rd ed.,
tables 3.1 and 3.4, equations 4-1 (Somigliana) and 4-3 (gravity above the ellipsoid).
Groves 2013, section 2.4 (radii of curvature) and 5.4.1 (transport rate).
"""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._jit import jit
from rins_core.units import NAUTICAL_MILE

Array = NDArray[np.float64]

A = 6378137.0
"""Semi-major axis (m)."""

F = 1.0 / 298.257223563
"""Flattening."""

B = A * (1.0 - F)
"""Semi-minor axis (m)."""

E2 = F * (2.0 - F)
"""First eccentricity squared."""

OMEGA_IE = 7.292115e-5
"""Earth rotation rate relative to inertial space (rad/s)."""

GM = 3.986004418e14
"""Earth's gravitational constant including the atmosphere (m^3/s^2)."""

GAMMA_EQUATOR = 9.7803253359
"""Normal gravity at the equator (m/s^2)."""

GAMMA_POLE = 9.8321849378
"""Normal gravity at the poles (m/s^2)."""

SOMIGLIANA_K = (B * GAMMA_POLE) / (A * GAMMA_EQUATOR) - 1.0
"""Somigliana's constant k = b gamma_p / (a gamma_e) - 1 (= 0.00193185265241...)."""

M_RATIO = OMEGA_IE**2 * A**2 * B / GM
"""m = omega^2 a^2 b / GM, the ratio in the height correction of normal gravity."""


@jit
def radii_kernel(latitude: float) -> tuple[float, float]:
    """Scalar ``(R_M, R_N)`` for compiled kernels; see :func:`radii_of_curvature`."""
    s = np.sin(latitude)
    w2 = 1.0 - E2 * s * s
    return A * (1.0 - E2) / (w2 * np.sqrt(w2)), A / np.sqrt(w2)


@jit
def normal_gravity_kernel(latitude: float, height: float) -> float:
    """Scalar normal gravity for compiled kernels; see :func:`normal_gravity`."""
    s2 = np.sin(latitude) ** 2
    gamma0 = GAMMA_EQUATOR * (1.0 + SOMIGLIANA_K * s2) / np.sqrt(1.0 - E2 * s2)
    correction = (1.0 - 2.0 / A * (1.0 + F + M_RATIO - 2.0 * F * s2) * height
                  + 3.0 / (A * A) * height * height)
    return float(gamma0 * correction)


@jit
def _radii_into(latitude: Array, R_M: Array, R_N: Array) -> None:
    """:func:`radii_kernel` of every element, in one compiled loop (no call per element)."""
    for i in range(latitude.shape[0]):
        R_M[i], R_N[i] = radii_kernel(latitude[i])


@jit
def _gravity_into(latitude: Array, height: Array, g: Array) -> None:
    """:func:`normal_gravity_kernel` of every element pair, in one compiled loop."""
    for i in range(latitude.shape[0]):
        g[i] = normal_gravity_kernel(latitude[i], height[i])


def _flat(a: Array) -> Array:
    flat: Array = np.ascontiguousarray(a.reshape(-1))
    return flat


def radii_of_curvature(latitude: ArrayLike) -> tuple[Array, Array]:
    """
    Meridian and transverse (prime vertical) radii of curvature of the ellipsoid.

    Parameters
    ----------
    latitude : (...) array, rad (geodetic)

    Returns
    -------
    R_M : (...) array, m
        Meridian radius ``a (1 - e^2) / (1 - e^2 sin^2 L)^(3/2)``: North-South curvature.
    R_N : (...) array, m
        Transverse radius ``a / (1 - e^2 sin^2 L)^(1/2)``: East-West curvature.
    """
    lat = np.asarray(latitude, dtype=np.float64)
    R_M, R_N = np.empty(lat.size), np.empty(lat.size)
    _radii_into(_flat(lat), R_M, R_N)
    return R_M.reshape(lat.shape), R_N.reshape(lat.shape)


def normal_gravity(latitude: ArrayLike, height: ArrayLike = 0.0) -> Array:
    """
    Magnitude of WGS-84 normal gravity (gravitation plus centrifugal), positive down.

    Somigliana's closed form on the ellipsoid, with the second-order height correction of
    TR8350.2 eq. 4-3 above it.

    Parameters
    ----------
    latitude : (...) array, rad (geodetic)
    height : (...) array, m above the ellipsoid

    Returns
    -------
    (...) array, m/s^2
    """
    lat, h = np.broadcast_arrays(np.asarray(latitude, dtype=np.float64),
                                 np.asarray(height, dtype=np.float64))
    g = np.empty(lat.size)
    _gravity_into(_flat(lat), _flat(h), g)
    return g.reshape(lat.shape)


def vertical_gravity_gradient(latitude: float, height: float = 0.0) -> float:
    """
    ``-d g / d h`` of :func:`normal_gravity` (1/s^2): what makes inertial height unstable.

    A height error ``dh`` changes the computed gravity by ``-(-dg/dh) dh``, an acceleration
    along the error: ``dh'' = omega_s^2 dh`` with ``omega_s^2 = -dg/dh``, about ``2 g / R``
    (3.1e-6 1/s^2, a time constant ``1 / omega_s`` of about 570 s). Exact derivative of the
    second-order height correction of TR8350.2 eq. 4-3.

    Parameters
    ----------
    latitude : float, rad (geodetic)
    height : float, m above the ellipsoid

    Returns
    -------
    float, 1/s^2
    """
    s2 = float(np.sin(latitude)) ** 2
    gamma0 = GAMMA_EQUATOR * (1.0 + SOMIGLIANA_K * s2) / float(np.sqrt(1.0 - E2 * s2))
    return gamma0 * (2.0 / A * (1.0 + F + M_RATIO - 2.0 * F * s2) - 6.0 / (A * A) * height)


def gravity_n(latitude: ArrayLike, height: ArrayLike = 0.0) -> Array:
    """Normal gravity vector ``g_n = [0, 0, -g]`` in ENU, shape ``(..., 3)``, m/s^2."""
    g = normal_gravity(latitude, height)
    zero = np.zeros_like(g)
    return np.stack([zero, zero, -g], axis=-1)


def earth_rate_n(latitude: ArrayLike) -> Array:
    """Earth rate ``w_ie_n = [0, Omega cos L, Omega sin L]`` in ENU, ``(..., 3)``, rad/s."""
    lat = np.asarray(latitude, dtype=np.float64)
    return np.stack(
        [np.zeros_like(lat), OMEGA_IE * np.cos(lat), OMEGA_IE * np.sin(lat)], axis=-1
    )


def transport_rate_n(latitude: ArrayLike, height: ArrayLike, v_n: ArrayLike) -> Array:
    """
    Transport rate ``w_en_n``: the rate of ``n`` relative to ``e`` as the vehicle moves.

    ``w_en_n = [-v_N / (R_M + h), v_E / (R_N + h), v_E tan(L) / (R_N + h)]`` in ENU.

    Parameters
    ----------
    latitude : (...) array, rad
    height : (...) array, m
    v_n : (..., 3) array, m/s, velocity relative to the Earth in ENU

    Returns
    -------
    (..., 3) array, rad/s
    """
    lat = np.asarray(latitude, dtype=np.float64)
    h = np.asarray(height, dtype=np.float64)
    v = np.asarray(v_n, dtype=np.float64)
    R_M, R_N = radii_of_curvature(lat)
    v_e, v_north = v[..., 0], v[..., 1]
    return np.stack(
        [-v_north / (R_M + h), v_e / (R_N + h), v_e * np.tan(lat) / (R_N + h)], axis=-1
    )


def position_rate(
    latitude: ArrayLike, height: ArrayLike, v_n: ArrayLike
) -> tuple[Array, Array]:
    """
    Rates of geodetic latitude and longitude (rad/s) for an ENU velocity ``v_n``.

    ``dL/dt = v_N / (R_M + h)``, ``dlambda/dt = v_E / ((R_N + h) cos L)``.
    """
    lat = np.asarray(latitude, dtype=np.float64)
    h = np.asarray(height, dtype=np.float64)
    v = np.asarray(v_n, dtype=np.float64)
    R_M, R_N = radii_of_curvature(lat)
    lat_rate: Array = v[..., 1] / (R_M + h)
    lon_rate: Array = v[..., 0] / ((R_N + h) * np.cos(lat))
    return lat_rate, lon_rate


def nautical_miles_of_position_error(
    *, latitude_error: ArrayLike, longitude_error: ArrayLike, latitude: ArrayLike
) -> tuple[Array, Array]:
    """
    Latitude and longitude errors as distances in nautical miles (docs/design.md section 4).

    ``dL * R_M / 1852`` and ``dlambda * R_N cos L / 1852``.

    Parameters
    ----------
    latitude_error, longitude_error : (...) arrays, rad
    latitude : (...) array, rad, where the errors are measured (the true latitude)

    Returns
    -------
    north_nmi, east_nmi : (...) arrays, nautical miles
    """
    lat = np.asarray(latitude, dtype=np.float64)
    R_M, R_N = radii_of_curvature(lat)
    north: Array = np.asarray(latitude_error) * R_M / NAUTICAL_MILE
    east: Array = np.asarray(longitude_error) * R_N * np.cos(lat) / NAUTICAL_MILE
    return north, east



def local_enu(
    latitude: ArrayLike, longitude: ArrayLike, height: ArrayLike, *,
    origin_latitude: float, origin_longitude: float, origin_height: float,
) -> Array:
    """
    Local East-North-Up coordinates (m) of geodetic positions, origin at a start point.

    Curvilinear: ``x_E = dlambda (R_N0 + h0) cos L0``, ``y_N = dL (R_M0 + h0)``,
    ``z_U = h - h0`` with the radii at the origin. Exact to first order in the distance
    (its second-order error is ``d^2 / (2 R)``: 8 um at the 10 m a moored ship sways, 0.27 m
    at 1 nmi), which is the accuracy a local odometry frame needs; positions themselves are
    reported geodetically.

    Returns
    -------
    (..., 3) array, m
    """
    R_M0, R_N0 = radii_kernel(origin_latitude)
    lat = np.asarray(latitude, dtype=np.float64)
    lon = np.asarray(longitude, dtype=np.float64)
    h = np.asarray(height, dtype=np.float64)
    d_lon = np.remainder(lon - origin_longitude + np.pi, 2.0 * np.pi) - np.pi
    return np.stack([
        d_lon * (R_N0 + origin_height) * np.cos(origin_latitude),
        (lat - origin_latitude) * (R_M0 + origin_height),
        h - origin_height + 0.0 * lat,
    ], axis=-1)
