"""
Vehicle scenario: analytic truth of attitude, angular rate, position and velocity.

The vehicle sways sinusoidally in heading, pitch and roll (docs/design.md section 3, the paper's
Table 4) and is either moored (the default) or sails a straight constant-velocity course.

Attitude
    ``C_b_n = Rz(psi) @ Rx(theta) @ Ry(gamma)`` with each Euler angle a :class:`Sway`,
    ``angle(t) = mean + amplitude sin(2 pi t / period + phase)``. The body rate relative to
    ``n`` follows from the Euler rates (:func:`w_nb_b_from_euler`)::

        w_nb_b = Ry(gamma)^T Rx(theta)^T [0, 0, psi_dot] + Ry(gamma)^T [theta_dot, 0, 0]
                 + [0, gamma_dot, 0]

Course
    A constant ENU velocity ``v_n = [v_E, v_N, 0]`` at constant height ``h`` is a rhumb line
    (loxodrome). Its latitude follows from the meridian arc length at height ``h``,
    ``M_h(L) = M(L) + h L``, growing as ``M_h(L) = M_h(L0) + v_N t`` (since
    ``dL/dt = v_N / (R_M + h)``); ``M`` is a closed-form Fourier series in ``sin 2kL``
    (:func:`meridian_arc`) and is inverted by Newton's method. The longitude follows from the
    isometric latitude ``q(L) = atanh(sin L) - e atanh(e sin L)`` (``dq/dL = R_M / (R_N cos
    L)``)::

        lambda - lambda0 = (v_E / v_N) (q(L) - q(L0) + h-correction)       for v_N != 0
        lambda - lambda0 = v_E t / ((R_N + h) cos L0)                       for v_N  = 0

    where the h-correction ``integral h e^2 cos L / ((1 - e^2 sin^2 L)(R_N + h)) dL`` makes
    ``d lambda / dt = v_E / ((R_N + h) cos L)`` exact at any height (it is zero at ``h = 0``
    and smooth everywhere, so Gauss-Legendre integrates it to round-off). For a nearly
    East-West course (``|L - L0| < 0.01`` rad) the ratio ``(q(L) - q(L0)) / v_N`` is evaluated
    as a quadrature mean instead, which stays accurate as ``v_N -> 0``. The course must stay
    away from the poles.

References
----------
Groves 2013, section 2.4.2 (curvilinear position and its rates).
Karney 2011, J. Geodesy 85 475, "Transverse Mercator with an accuracy of a few nanometers"
(meridian arc series in the third flattening ``n``; isometric latitude).
"""

from collections.abc import Mapping
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._jit import jit
from rins_core.earth import E2, A, F
from rins_core.params import (
    ConfigError,
    ParamError,
    ParamSpec,
    ParamValue,
    check_number,
    not_allowed,
    validate_subset,
)
from rins_core.rotation import dcm_from_euler
from rins_core.units import DEG

Array = NDArray[np.float64]

ECCENTRICITY = math.sqrt(E2)
"""First eccentricity of the WGS-84 ellipsoid."""

THIRD_FLATTENING = F / (2.0 - F)
"""Third flattening ``n = (a - b) / (a + b)`` of the WGS-84 ellipsoid."""


def _meridian_arc_coefficients(n_terms: int = 8, n_series: int = 12) -> Array:
    """
    Fourier coefficients of the meridian radius, integrated: ``M(L) = c0 L + sum ck sin 2kL``.

    With the third flattening ``n``, ``1 - e^2 sin^2 L = |1 + n exp(2iL)|^2 / (1 + n)^2``, so
    ``R_M = a (1 - n)^2 (1 + n) |1 + n exp(2iL)|^-3``; expanding ``(1 + z)^(-3/2)`` by the
    binomial series gives the cosine coefficients ``b_k = a (1-n)^2 (1+n) eps_k
    sum_j c_j c_(j+k) n^(2j+k)`` (``eps_0 = 1``, ``eps_k = 2``, ``c_j = binom(-3/2, j)``) and
    ``M = b_0 L + sum b_k / (2k) sin 2kL``. Helmert's classical series (``b_0 = a/(1+n)
    (1 + n^2/4 + n^4/64 + ...)``) is its truncation. The terms dropped are of order
    ``a n^(n_terms + 1) ~ 1e-17 m``.
    """
    n = THIRD_FLATTENING
    c = [1.0]
    for j in range(1, n_series + n_terms + 1):
        c.append(c[-1] * (-1.5 - (j - 1)) / j)
    scale = A * (1.0 - n) ** 2 * (1.0 + n)
    coefficients = np.zeros(n_terms + 1)
    for k in range(n_terms + 1):
        total = math.fsum(c[j] * c[j + k] * n ** (2 * j + k) for j in range(n_series))
        b_k = scale * total * (1.0 if k == 0 else 2.0)
        coefficients[k] = b_k if k == 0 else b_k / (2 * k)
    return coefficients


MERIDIAN_ARC_COEFFICIENTS = _meridian_arc_coefficients()
"""``[c0, c1, ..., c8]`` with ``M(L) = c0 L + sum_k ck sin(2 k L)`` (m); ``c0`` is the
rectifying radius."""


@jit
def _meridian_arc_kernel(latitude: float, coefficients: Array) -> float:
    # Clenshaw summation of sum_k c_k sin(k x), x = 2 L: stable and needs one sin/cos pair.
    x = 2.0 * latitude
    two_cos = 2.0 * math.cos(x)
    y1 = 0.0
    y2 = 0.0
    for k in range(coefficients.shape[0] - 1, 0, -1):
        y1, y2 = coefficients[k] + two_cos * y1 - y2, y1
    return float(coefficients[0] * latitude + y1 * math.sin(x))


def meridian_arc(latitude: ArrayLike) -> Array:
    """
    Meridian arc length from the equator to geodetic latitude ``latitude`` on the ellipsoid.

    ``M(L) = integral_0^L R_M dL'``, with ``dM/dL = R_M`` to round-off.

    Parameters
    ----------
    latitude : (...) array, rad

    Returns
    -------
    (...) array, m (negative in the southern hemisphere)
    """
    lat = np.asarray(latitude, dtype=np.float64)
    c = MERIDIAN_ARC_COEFFICIENTS
    x = 2.0 * lat
    two_cos = 2.0 * np.cos(x)
    y1 = np.zeros_like(lat)
    y2 = np.zeros_like(lat)
    for k in range(c.shape[0] - 1, 0, -1):
        y1, y2 = c[k] + two_cos * y1 - y2, y1
    result: Array = c[0] * lat + y1 * np.sin(x)
    return result


def isometric_latitude(latitude: ArrayLike) -> Array:
    """
    Isometric latitude ``q(L) = atanh(sin L) - e atanh(e sin L)`` (rad).

    ``dq/dL = R_M / (R_N cos L)``: on the ellipsoid surface a rhumb line is straight in
    ``(q, lambda)``.
    """
    s = np.sin(np.asarray(latitude, dtype=np.float64))
    result: Array = np.arctanh(s) - ECCENTRICITY * np.arctanh(ECCENTRICITY * s)
    return result


@jit
def rhumb_latitude_kernel(
    latitude0: float, height: float, north_distance: float, coefficients: Array
) -> float:
    """
    Latitude reached after travelling ``north_distance`` (m) due North-South at ``height``.

    Solves ``M(L) + h L = M(L0) + h L0 + north_distance`` by Newton's method
    (``d/dL = R_M + h``) from the spherical first guess. Newton's error squares each step,
    times ``R_M' / (2 R_M) < 0.01``; the loop stops once a step is below 1e-14 rad, when the
    remaining error is below 1e-30 rad. The result depends only on the arguments, so every
    caller gets the same bits.
    """
    if north_distance == 0.0:
        return latitude0
    target = (_meridian_arc_kernel(latitude0, coefficients) + height * latitude0
              + north_distance)
    s0 = math.sin(latitude0)
    w0 = 1.0 - E2 * s0 * s0
    lat = latitude0 + north_distance / (A * (1.0 - E2) / (w0 * math.sqrt(w0)) + height)
    for _ in range(12):
        s = math.sin(lat)
        w2 = 1.0 - E2 * s * s
        R_M = A * (1.0 - E2) / (w2 * math.sqrt(w2))
        step = (_meridian_arc_kernel(lat, coefficients) + height * lat - target) / (R_M + height)
        lat -= step
        if abs(step) < 1e-14:
            break
    return lat


@jit
def _rhumb_latitudes(
    latitude0: float, height: float, north_distance: Array, coefficients: Array, out: Array
) -> None:
    for i in range(north_distance.shape[0]):
        out[i] = rhumb_latitude_kernel(latitude0, height, north_distance[i], coefficients)

# Below this latitude change (rad) the longitude uses the quadrature-mean form, above it
# the closed form (v_E / v_N)(q(L) - q(L0)): there |q(L) - q(L0)| > 0.01, so the closed
# form's round-off (~1e-16 absolute in q) is below 1e-14 relative to the longitude change.
_CLOSED_FORM_MIN_DLAT = 1e-2

# Gauss-Legendre rule for the smooth integrands of the longitude (the h-correction and the
# short-arc mean): 16 nodes integrate them to round-off over any arc away from the poles.
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def _radii(lat: Array) -> tuple[Array, Array]:
    w2 = 1.0 - E2 * np.sin(lat) ** 2
    return A * (1.0 - E2) / (w2 * np.sqrt(w2)), A / np.sqrt(w2)


def _gauss_legendre_mean(
    function: Any, lower: Array, upper: Array
) -> Array:
    """Mean of ``function`` over ``[lower, upper]`` (elementwise) by 16-point Gauss-Legendre."""
    mid = 0.5 * (lower + upper)
    half = 0.5 * (upper - lower)
    nodes = mid[..., None] + half[..., None] * _GL_X
    result: Array = 0.5 * np.sum(_GL_W * function(nodes), axis=-1)
    return result


def rhumb_line_longitude(
    *, latitude0: float, longitude0: float, height: float, velocity_east: float,
    velocity_north: float, t: ArrayLike, latitude: ArrayLike,
) -> Array:
    """
    Longitude (rad) on the constant-velocity course at times ``t`` with latitudes ``latitude``.

    See the module docstring for the formulas; ``latitude`` must be the course's latitude
    at ``t`` (from :func:`rhumb_latitude_kernel`).
    """
    t = np.asarray(t, dtype=np.float64)
    lat = np.asarray(latitude, dtype=np.float64)
    if velocity_east == 0.0:
        return np.full(np.broadcast(t, lat).shape, longitude0)
    if velocity_north == 0.0:
        R_N = A / math.sqrt(1.0 - E2 * math.sin(latitude0) ** 2)
        result: Array = longitude0 + velocity_east * t / ((R_N + height) * math.cos(latitude0))
        return result
    lat0 = np.full_like(lat, latitude0)
    e2 = E2

    def correction(x: Array) -> Array:
        # h (R_M + h)/((R_N + h) cos L) - R_M/(R_N cos L) = h e^2 cos L / (w^2 (R_N + h)).
        w2 = 1.0 - e2 * np.sin(x) ** 2
        out: Array = height * e2 * np.cos(x) / (w2 * (A / np.sqrt(w2) + height))
        return out

    def dq_h(x: Array) -> Array:
        R_M, R_N = _radii(x)
        out: Array = (R_M + height) / ((R_N + height) * np.cos(x))
        return out

    def dm_h(x: Array) -> Array:
        out: Array = _radii(x)[0] + height
        return out

    dlat = lat - lat0
    long_arc = np.abs(dlat) >= _CLOSED_FORM_MIN_DLAT
    dlon = np.empty_like(lat)
    if np.any(long_arc):
        la, l0 = lat[long_arc], lat0[long_arc]
        dq = isometric_latitude(la) - isometric_latitude(l0)
        if height != 0.0:
            dq = dq + (la - l0) * _gauss_legendre_mean(correction, l0, la)
        dlon[long_arc] = velocity_east / velocity_north * dq
    short = ~long_arc
    if np.any(short):
        ls, l0 = lat[short], lat0[short]
        # (q_h(L) - q_h(L0)) / v_N = t mean(dq_h/dL) / mean(dM_h/dL): both means over [L0, L],
        # since v_N t = M_h(L) - M_h(L0); no division by a small v_N or dL.
        ts = np.broadcast_to(t, lat.shape)[short]
        dlon[short] = (velocity_east * ts * _gauss_legendre_mean(dq_h, l0, ls)
                       / _gauss_legendre_mean(dm_h, l0, ls))
    result = longitude0 + dlon
    return result


class ScenarioError(ConfigError):
    """A bad vehicle scenario; the message names the field, its value and what is allowed."""


@dataclass(frozen=True)
class Sway:
    """
    A sinusoidal angle ``mean + amplitude sin(2 pi t / period + phase)``.

    Attributes
    ----------
    amplitude : float, rad (0 for a constant angle; the period then does not matter)
    period : float, s, > 0
    phase : float, rad
    mean : float, rad
    """

    amplitude: float = 0.0
    period: float = 1.0
    phase: float = 0.0
    mean: float = 0.0

    def __post_init__(self) -> None:
        for key in ('amplitude', 'phase', 'mean'):
            object.__setattr__(self, key, check_number(f'Sway.{key}', getattr(self, key),
                                                       error=ScenarioError))
        object.__setattr__(self, 'period', check_number('Sway.period', self.period, above=0.0,
                                                        unit='s', error=ScenarioError))

    @classmethod
    def constant(cls, mean: float = 0.0) -> 'Sway':
        """An angle that does not move: amplitude 0."""
        return cls(amplitude=0.0, period=1.0, phase=0.0, mean=mean)

    @property
    def omega(self) -> float:
        """Angular frequency ``2 pi / period`` (rad/s)."""
        return 2.0 * math.pi / self.period

    def phase_at(self, t: ArrayLike) -> Array:
        """
        Phase ``2 pi t / period + phase`` (rad) at times ``t`` (s).

        ``t`` is reduced modulo the period first (``fmod`` is exact), so the rounding of
        ``omega`` does not grow with ``t`` into a phase drift (2e-11 rad after 72 h).
        """
        t = np.asarray(t, dtype=np.float64)
        result: Array = self.omega * np.fmod(t, self.period) + self.phase
        return result

    def angle(self, t: ArrayLike) -> Array:
        """Angle (rad) at times ``t`` (s)."""
        result: Array = self.mean + self.amplitude * np.sin(self.phase_at(t))
        return result

    def rate(self, t: ArrayLike) -> Array:
        """Time derivative of :meth:`angle` (rad/s) at times ``t`` (s)."""
        result: Array = self.amplitude * self.omega * np.cos(self.phase_at(t))
        return result


def w_nb_b_from_euler(
    *, pitch: ArrayLike, roll: ArrayLike, heading_rate: ArrayLike, pitch_rate: ArrayLike,
    roll_rate: ArrayLike,
) -> Array:
    """
    Body rate relative to ``n`` (rad/s, in ``b``) from Euler angles and rates.

    For ``C_b_n = Rz(psi) @ Rx(theta) @ Ry(gamma)``::

        w_nb_b = Ry(gamma)^T Rx(theta)^T [0, 0, psi_dot] + Ry(gamma)^T [theta_dot, 0, 0]
                 + [0, gamma_dot, 0]
               = [theta_dot cos gamma - psi_dot sin gamma cos theta,
                  gamma_dot + psi_dot sin theta,
                  theta_dot sin gamma + psi_dot cos gamma cos theta]

    (heading does not enter: a rotation about Up does not change the body-frame rates).

    Parameters
    ----------
    pitch, roll : (...) arrays, rad
    heading_rate, pitch_rate, roll_rate : (...) arrays, rad/s

    Returns
    -------
    (..., 3) array, rad/s
    """
    theta = np.asarray(pitch, dtype=np.float64)
    gamma = np.asarray(roll, dtype=np.float64)
    psi_dot = np.asarray(heading_rate, dtype=np.float64)
    theta_dot = np.asarray(pitch_rate, dtype=np.float64)
    gamma_dot = np.asarray(roll_rate, dtype=np.float64)
    st, ct = np.sin(theta), np.cos(theta)
    sg, cg = np.sin(gamma), np.cos(gamma)
    return np.stack(
        [
            theta_dot * cg - psi_dot * sg * ct,
            gamma_dot + psi_dot * st,
            theta_dot * sg + psi_dot * cg * ct,
        ],
        axis=-1,
    )


def _table4_heading() -> Sway:
    return Sway(amplitude=0.5 * DEG, period=8.0)


def _table4_pitch() -> Sway:
    return Sway(amplitude=5.0 * DEG, period=12.0)


def _table4_roll() -> Sway:
    return Sway(amplitude=3.0 * DEG, period=7.0)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """
    The vehicle's motion: position, sway in heading, pitch and roll, constant ENU velocity.

    Defaults are the paper's Table 4 (docs/design.md section 3): moored at 30.58 deg N,
    114.23 deg E, height 0; roll 3 deg sin(2 pi t / 7), pitch 5 deg sin(pi t / 6), heading
    0.5 deg sin(pi t / 4).

    Attributes
    ----------
    latitude, longitude : float, rad, geodetic position at t = 0 (|latitude| < pi/2)
    height : float, m above the ellipsoid (constant)
    heading, pitch, roll : Sway, the Euler angles of ``C_b_n = Rz(psi) Rx(theta) Ry(gamma)``
    velocity_east, velocity_north : float, m/s, constant velocity relative to the Earth
        (0, 0: moored)
    """

    latitude: float = 30.58 * DEG
    longitude: float = 114.23 * DEG
    height: float = 0.0
    heading: Sway = field(default_factory=_table4_heading)
    pitch: Sway = field(default_factory=_table4_pitch)
    roll: Sway = field(default_factory=_table4_roll)
    velocity_east: float = 0.0
    velocity_north: float = 0.0

    def __post_init__(self) -> None:
        for key in ('longitude', 'height', 'velocity_east', 'velocity_north'):
            object.__setattr__(self, key, check_number(f'Scenario.{key}', getattr(self, key),
                                                       error=ScenarioError))
        # The ENU frame is undefined at the poles.
        object.__setattr__(self, 'latitude', check_number(
            'Scenario.latitude', self.latitude, above=-0.5 * math.pi, below=0.5 * math.pi,
            unit='rad', error=ScenarioError))
        for key in ('heading', 'pitch', 'roll'):
            if not isinstance(getattr(self, key), Sway):
                raise not_allowed(f'Scenario.{key}', getattr(self, key), 'a Sway',
                                  error=ScenarioError)

    @property
    def moored(self) -> bool:
        """True when the vehicle does not translate (zero velocity)."""
        return self.velocity_east == 0.0 and self.velocity_north == 0.0

    def euler(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Heading, pitch and roll (rad) at times ``t`` (s)."""
        return self.heading.angle(t), self.pitch.angle(t), self.roll.angle(t)

    def euler_rates(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Time derivatives of heading, pitch and roll (rad/s) at times ``t`` (s)."""
        return self.heading.rate(t), self.pitch.rate(t), self.roll.rate(t)

    def C_b_n(self, t: ArrayLike) -> Array:
        """Vehicle attitude ``C_b_n`` at times ``t`` (s), shape ``(..., 3, 3)``."""
        return dcm_from_euler(*self.euler(t))

    def w_nb_b(self, t: ArrayLike) -> Array:
        """Body rate relative to ``n`` in ``b`` (rad/s) at times ``t``, shape ``(..., 3)``."""
        _, pitch, roll = self.euler(t)
        heading_rate, pitch_rate, roll_rate = self.euler_rates(t)
        return w_nb_b_from_euler(pitch=pitch, roll=roll, heading_rate=heading_rate,
                                 pitch_rate=pitch_rate, roll_rate=roll_rate)

    def latitude_at(self, t: ArrayLike) -> Array:
        """Geodetic latitude (rad) at times ``t`` (s)."""
        t = np.asarray(t, dtype=np.float64)
        if self.velocity_north == 0.0:
            return np.full(t.shape, self.latitude)
        distance = np.ascontiguousarray(self.velocity_north * t).reshape(-1)
        flat = np.empty_like(distance)
        _rhumb_latitudes(self.latitude, self.height, distance, MERIDIAN_ARC_COEFFICIENTS, flat)
        result = flat.reshape(t.shape)
        if not np.all(np.abs(result) < 0.5 * math.pi):
            raise ScenarioError('the course reaches a pole within the times asked for')
        return result

    def position(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """
        Geodetic latitude (rad), longitude (rad) and height (m) at times ``t`` (s).

        Longitude is not wrapped: it grows continuously along an eastward course.
        """
        t = np.asarray(t, dtype=np.float64)
        lat = self.latitude_at(t)
        lon = rhumb_line_longitude(
            latitude0=self.latitude, longitude0=self.longitude, height=self.height,
            velocity_east=self.velocity_east, velocity_north=self.velocity_north, t=t,
            latitude=lat,
        )
        return lat, lon, np.full(t.shape, self.height)

    def velocity_n(self, t: ArrayLike) -> Array:
        """Velocity relative to the Earth in ENU (m/s) at times ``t``, shape ``(..., 3)``."""
        t = np.asarray(t, dtype=np.float64)
        out = np.zeros(t.shape + (3,))
        out[..., 0] = self.velocity_east
        out[..., 1] = self.velocity_north
        return out


def default_scenario() -> Scenario:
    """The paper's Table 4 scenario (docs/design.md section 3): moored, swaying."""
    return Scenario()


def _sway_specs(name: str, amplitude_deg: float, period_s: float) -> tuple[ParamSpec, ...]:
    return (
        ParamSpec(f'{name}_amplitude_deg', amplitude_deg,
                  f'{name} sway amplitude in degrees (0: constant {name})', 'deg',
                  minimum=-180.0, maximum=180.0),
        ParamSpec(f'{name}_period_s', period_s, f'{name} sway period in seconds (> 0)', 's',
                  minimum=0.0),
        ParamSpec(f'{name}_phase_deg', 0.0, f'{name} sway phase at t = 0 in degrees', 'deg',
                  minimum=-360.0, maximum=360.0),
        ParamSpec(f'{name}_mean_deg', 0.0, f'mean {name} in degrees', 'deg',
                  minimum=-360.0, maximum=360.0),
    )


SCENARIO_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('latitude_deg', 30.58, 'geodetic latitude at t = 0 in degrees', 'deg',
              minimum=-89.0, maximum=89.0),
    ParamSpec('longitude_deg', 114.23, 'longitude at t = 0 in degrees', 'deg',
              minimum=-180.0, maximum=360.0),
    ParamSpec('height_m', 0.0, 'height above the WGS-84 ellipsoid in metres (constant)', 'm',
              minimum=-1.0e4, maximum=1.0e5),
    *_sway_specs('heading', 0.5, 8.0),
    *_sway_specs('pitch', 5.0, 12.0),
    *_sway_specs('roll', 3.0, 7.0),
    ParamSpec('velocity_east_m_per_s', 0.0,
              'constant East velocity in metres per second (0 with north: moored)', 'm/s',
              minimum=-1000.0, maximum=1000.0),
    ParamSpec('velocity_north_m_per_s', 0.0,
              'constant North velocity in metres per second (0 with east: moored)', 'm/s',
              minimum=-1000.0, maximum=1000.0),
)
"""Scenario parameters in human units (docs/design.md section 3 defaults, the paper's Table 4)."""


def _number(p: Mapping[str, ParamValue], key: str) -> float:
    value = p[key]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParamError(f'{key} = {value!r}: allowed: a number')
    return float(value)


def scenario_from_params(
    values: Mapping[str, Any], *, section: str = '', allow_unknown: bool = True
) -> Scenario:
    """
    Build a :class:`Scenario` from parameters named as in :data:`SCENARIO_PARAMS`.

    Missing keys take their defaults. Values are converted to SI once, here.

    Parameters
    ----------
    values : mapping from parameter name to value (human units)
    section : str, prefix for error messages (e.g. the node name)
    allow_unknown : bool, default True: ignore names not in :data:`SCENARIO_PARAMS` (the
        mapping is usually a whole node's parameters, checked against all its specs by
        the caller); False rejects them

    Raises
    ------
    ParamError
        Naming the key, its value and what is allowed.
    """
    p = validate_subset(SCENARIO_PARAMS, values, section=section,
                        allow_unknown=allow_unknown)
    prefix = f'{section}.' if section else ''

    def sway(name: str) -> Sway:
        period = _number(p, f'{name}_period_s')
        if period <= 0.0:
            raise ParamError(f'{prefix}{name}_period_s = {period!r}: allowed: > 0 [s]')
        return Sway(
            amplitude=_number(p, f'{name}_amplitude_deg') * DEG,
            period=period,
            phase=_number(p, f'{name}_phase_deg') * DEG,
            mean=_number(p, f'{name}_mean_deg') * DEG,
        )

    return Scenario(
        latitude=_number(p, 'latitude_deg') * DEG,
        longitude=_number(p, 'longitude_deg') * DEG,
        height=_number(p, 'height_m'),
        heading=sway('heading'),
        pitch=sway('pitch'),
        roll=sway('roll'),
        velocity_east=_number(p, 'velocity_east_m_per_s'),
        velocity_north=_number(p, 'velocity_north_m_per_s'),
    )
