"""
Allan deviation analysis of an IMU record: the noise terms read off the log-log curve.

The overlapping Allan deviation ``sigma(tau)`` of a rate record (gyro, rad/s) or a specific
force record (accelerometer, m/s^2) is computed at the edge (:mod:`allantools`, which reads
its own metadata file on import, so it stays out of this I/O-free core); this module holds
what is read off the curve and the static record it is usually computed from.

Power-law terms and where they are read (IEEE Std 952-1997, Annex C; El-Sheimy, Hou & Niu
2008)::

    white noise        sigma = N / sqrt(tau)            slope -1/2, read at tau = 1 s
    bias instability   sigma = 0.664 B                  slope 0, the flat floor
    random walk        sigma = K sqrt(tau / 3)          slope +1/2, read at tau = 3 s

``N`` is the angle random walk (rad/sqrt(s)) or the accelerometer noise density
((m/s^2)/sqrt(Hz)); ``B`` the bias instability (rad/s or m/s^2), ``0.664 = sqrt(2 ln 2 /
pi)`` being the floor of flicker noise of coefficient ``B``; ``K`` the rate (or
acceleration) random walk (rad/s/sqrt(s) or (m/s^2)/sqrt(s)).

How each line is fitted
-----------------------
The local log-log slope of the curve is taken by a weighted least-squares line through the
points within :data:`SLOPE_HALF_WIDTH_DECADES` of each point (weights: the equivalent
degrees of freedom, EDF, of each point). A term is fitted where its slope holds, within
:data:`SLOPE_TOLERANCE`: at slope -0.4 the white noise is at least 80 % of the variance
(90 % when the neighbour is the +1/2 term), so the stretch is where that term dominates.
On that stretch the line of fixed slope is fitted to ``log sigma`` with EDF weights (the
relative variance of an Allan variance estimate is ``2 / EDF``), so the many-EDF
short-tau points dominate the white-noise line. White noise takes the first such stretch
(after any quantisation region of slope -1), random walk the last one.

The floor is where the slope turns through zero, its level the EDF-weighted geometric mean
of ``sigma`` over the points around the turn with slope within the tolerance: the top of a
hump when the curve has one (a correlated bias: a first-order Gauss-Markov process peaks
at ``0.6174 sigma_GM`` at ``tau = 1.89 T``, so that its Allan bias instability reads
``0.6174 / 0.664 = 0.93`` times its standard deviation), else the curve's lowest minimum
(a flicker floor, or the V between the white noise and a rising term; where the falling
and rising lines still add to it, as they do unless decades apart, the reading is high:
the usual, conservative Allan reading).

When a slope has no stretch on the curve, the value given is the line of that slope
through the lowest point of ``sigma`` relative to it (the tangent from below), flagged as
an upper bound: every noise term only adds variance, so a term of that slope cannot lie
above the curve. Points with fewer than :data:`MIN_EDF` degrees of freedom (the longest
taus, spread over 20 %) take no part in finding stretches or bounds.

References
----------
IEEE Std 952-1997, Annex C: Allan variance method of data reduction.
El-Sheimy, Hou & Niu 2008, IEEE Trans. Instrum. Meas. 57(1) 140-149.
Riley 2008, NIST SP 1065, Handbook of frequency stability analysis (estimators, EDF).
Greenhall & Riley 2003, "Uncertainty of stability variances based on finite differences".
"""

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core.imu_model import ImuErrorInjector, ImuErrorModel
from rins_core.imu_truth import TruthGenerator
from rins_core.params import ConfigError
from rins_core.trajectory import Scenario, Sway

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

WHITE_NOISE_SLOPE = -0.5
FLOOR_SLOPE = 0.0
RANDOM_WALK_SLOPE = 0.5
QUANTIZATION_SLOPE = -1.0

SLOPE_TOLERANCE = 0.1
"""A term's stretch: local slope within this of the term's slope (at -0.4 the white noise
is at least 80 % of the variance)."""

SLOPE_HALF_WIDTH_DECADES = 0.25
"""Half-width of the window (in log10 tau) of the local slope fit."""

MIN_EDF = 10.0
"""Fewest equivalent degrees of freedom of a point used to find stretches and bounds
(relative standard deviation of sigma ``1 / sqrt(2 EDF)`` = 22 %)."""

MIN_EDF_HUMP = 100.0
"""Fewest degrees of freedom at the top of a hump taken for a correlated bias (relative
standard deviation 7 %): below it a hump is as likely a ripple of the estimate."""

MIN_STRETCH_POINTS = 3
"""Fewest points of a stretch a line is fitted on."""

WHITE_NOISE_TAU = 1.0
"""s: where the white-noise line is read (N)."""

RANDOM_WALK_TAU = 3.0
"""s: where the random-walk line is read (K)."""

FLICKER_FLOOR = math.sqrt(2.0 * math.log(2.0) / math.pi)
"""0.6643: the Allan deviation floor of flicker noise per unit bias instability B."""

GAUSS_MARKOV_PEAK = 0.6174
"""Largest Allan deviation of a first-order Gauss-Markov process per unit standard
deviation (at ``tau = 1.89 T``; see :func:`gauss_markov_adev`)."""


class AllanError(ConfigError):
    """An Allan analysis input is malformed; the message names the field and its value."""


@dataclass(frozen=True)
class AllanCurve:
    """
    An overlapping Allan deviation curve.

    Attributes
    ----------
    tau : (M,) array, s, increasing averaging times
    adev : (M,) array, > 0, Allan deviation (unit of the record)
    edf : (M,) array, > 0, equivalent degrees of freedom of each point
    """

    tau: Array
    adev: Array
    edf: Array

    def __post_init__(self) -> None:
        for key in ('tau', 'adev', 'edf'):
            value = np.asarray(getattr(self, key), dtype=np.float64)
            if value.ndim != 1 or not np.all(np.isfinite(value)) or np.any(value <= 0.0):
                raise AllanError(f'AllanCurve.{key}: allowed: a 1-D array of finite numbers '
                                 f'> 0 (got shape {value.shape})')
            object.__setattr__(self, key, value)
        if not (self.tau.shape == self.adev.shape == self.edf.shape):
            raise AllanError(f'AllanCurve: tau, adev, edf shapes {self.tau.shape}, '
                             f'{self.adev.shape}, {self.edf.shape}; allowed: equal')
        if self.tau.shape[0] < 2 or np.any(np.diff(self.tau) <= 0.0):
            raise AllanError('AllanCurve.tau: allowed: at least 2 increasing values')

    @property
    def relative_sigma(self) -> Array:
        """``1 / sqrt(2 EDF)``: relative standard deviation of each Allan deviation point."""
        result: Array = 1.0 / np.sqrt(2.0 * self.edf)
        return result


def averaging_factors(n_samples: int, *, per_decade: int = 10, stop_ratio: int = 4
                      ) -> IntArray:
    """
    Averaging factors ``m`` (``tau = m / rate``), about ``per_decade`` per decade.

    From 1 to ``n_samples // stop_ratio`` (NIST SP 1065 stops the overlapping Allan
    deviation at a quarter of the record: beyond it fewer than two independent averages
    remain); log-spaced and rounded to distinct integers.

    Raises
    ------
    AllanError
        For fewer than ``2 * stop_ratio`` samples or non-positive arguments.
    """
    if per_decade < 1 or stop_ratio < 1:
        raise AllanError(f'(per_decade, stop_ratio) = ({per_decade!r}, {stop_ratio!r}): '
                         'allowed: integers >= 1')
    top = n_samples // stop_ratio
    if top < 2:
        raise AllanError(f'n_samples = {n_samples!r}: allowed: >= {2 * stop_ratio} (a record '
                         'too short for an Allan deviation)')
    count = max(2, int(math.ceil(per_decade * math.log10(top))) + 1)
    m: IntArray = np.unique(np.round(np.logspace(0.0, math.log10(top), count)).astype(np.int64))
    return m


def local_slopes(curve: AllanCurve, *,
                 half_width_decades: float = SLOPE_HALF_WIDTH_DECADES) -> Array:
    """
    Local slope ``d log sigma / d log tau`` at every point of the curve.

    A weighted least-squares line through the points within ``half_width_decades`` (in
    log10 tau) of each point, weights the EDF. An isolated point gets the slope of its
    neighbours' chord.
    """
    x = np.log10(curve.tau)
    y = np.log10(curve.adev)
    slopes = np.empty_like(x)
    for i in range(x.shape[0]):
        window = np.abs(x - x[i]) <= half_width_decades + 1e-12
        if np.count_nonzero(window) < 2:
            lo, hi = max(i - 1, 0), min(i + 1, x.shape[0] - 1)
            window = np.zeros_like(window)
            window[lo:hi + 1] = True
        w = curve.edf[window]
        xm = np.sum(w * x[window]) / np.sum(w)
        ym = np.sum(w * y[window]) / np.sum(w)
        dx = x[window] - xm
        slopes[i] = np.sum(w * dx * (y[window] - ym)) / np.sum(w * dx * dx)
    return slopes


def noise_exponents(slopes: ArrayLike) -> IntArray:
    """
    Power-law exponent ``alpha`` of the rate PSD ``S(f) ~ f^alpha`` from Allan slopes.

    An Allan deviation slope ``mu / 2`` means ``alpha = -mu - 1``: white noise (slope
    -1/2) 0, flicker (0) -1, random walk (+1/2) -2; slopes below -1/2 give 1 or 2 (white
    and flicker phase noise, i.e. quantisation, which the Allan deviation does not tell
    apart). Rounded and clipped to -2..2, the exponents the EDF formulas take.
    """
    alpha = np.clip(np.round(-2.0 * np.asarray(slopes, dtype=np.float64) - 1.0), -2, 2)
    result: IntArray = alpha.astype(np.int64)
    return result


def _stretches(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Maximal runs ``[start, stop)`` of True in ``mask``."""
    runs: list[tuple[int, int]] = []
    start = -1
    for i, flag in enumerate(mask.tolist()):
        if flag and start < 0:
            start = i
        elif not flag and start >= 0:
            runs.append((start, i))
            start = -1
    if start >= 0:
        runs.append((start, mask.shape[0]))
    return runs


@dataclass(frozen=True)
class LineFit:
    """
    One noise term read off the Allan deviation curve.

    Attributes
    ----------
    value : float, the coefficient: N (unit sqrt(s)), B (unit) or K (unit / sqrt(s))
    slope : float, the line's log-log slope (-0.5, 0 or +0.5)
    tau_range : (float, float), s, the stretch fitted on (or the point of the bound)
    edf : float, EDF of the fitted point nearest the reading tau (the estimate's own
        relative standard deviation is about ``1 / sqrt(2 edf)``)
    bound : bool, True when the curve has no stretch of this slope and ``value`` is an
        upper bound (the tangent line from below)
    """

    value: float
    slope: float
    tau_range: tuple[float, float]
    edf: float
    bound: bool

    @property
    def relative_sigma(self) -> float:
        """``1 / sqrt(2 edf)``: relative standard deviation of the curve where it is read."""
        return 1.0 / math.sqrt(2.0 * self.edf)


@dataclass(frozen=True)
class NoiseTerms:
    """White noise N, bias instability B and random walk K of one axis (SI units)."""

    white_noise: LineFit
    bias_instability: LineFit
    random_walk: LineFit

    def adev_lines(self, tau: ArrayLike) -> dict[str, Array]:
        """The three fitted lines ``sigma(tau)`` (for plots)."""
        t = np.asarray(tau, dtype=np.float64)
        return {
            'white_noise': self.white_noise.value / np.sqrt(t),
            'bias_instability': np.full_like(t, FLICKER_FLOOR * self.bias_instability.value),
            'random_walk': self.random_walk.value * np.sqrt(t / 3.0),
        }


# Per term: sigma = coefficient * tau^slope * factor, read at read_tau.
_FACTOR = {WHITE_NOISE_SLOPE: 1.0, FLOOR_SLOPE: FLICKER_FLOOR,
           RANDOM_WALK_SLOPE: 1.0 / math.sqrt(3.0)}
_READ_TAU = {WHITE_NOISE_SLOPE: WHITE_NOISE_TAU, RANDOM_WALK_SLOPE: RANDOM_WALK_TAU}


def _coefficients(curve: AllanCurve, slope: float) -> Array:
    """Per point, the coefficient of the line of ``slope`` through it."""
    result: Array = curve.adev / (curve.tau**slope * _FACTOR[slope])
    return result


def _fit_on(curve: AllanCurve, slope: float, start: int, stop: int) -> LineFit:
    coefficient = _coefficients(curve, slope)[start:stop]
    w = curve.edf[start:stop]
    value = float(np.exp(np.sum(w * np.log(coefficient)) / np.sum(w)))
    tau = curve.tau[start:stop]
    # The floor is a level, read across its stretch: its EDF is taken at the middle.
    read_tau = _READ_TAU.get(slope, math.sqrt(tau[0] * tau[-1]))
    nearest = int(np.argmin(np.abs(np.log(tau / read_tau))))
    return LineFit(value=value, slope=slope, tau_range=(float(tau[0]), float(tau[-1])),
                   edf=float(w[nearest]), bound=False)


def _bound(curve: AllanCurve, slope: float, usable: NDArray[np.bool_]) -> LineFit:
    index = np.flatnonzero(usable) if np.any(usable) else np.arange(curve.tau.shape[0])
    coefficient = _coefficients(curve, slope)[index]
    best = int(index[int(np.argmin(coefficient))])
    return LineFit(value=float(np.min(coefficient)), slope=slope,
                   tau_range=(float(curve.tau[best]), float(curve.tau[best])),
                   edf=float(curve.edf[best]), bound=True)


def fit_noise_terms(curve: AllanCurve, *, tolerance: float = SLOPE_TOLERANCE) -> NoiseTerms:
    """
    White noise, bias instability and random walk of one axis' Allan deviation curve.

    See the module docstring for the rules; every value is in the record's unit times the
    power of seconds its line implies (N: unit sqrt(s), B: unit, K: unit / sqrt(s)).

    Parameters
    ----------
    curve : AllanCurve
    tolerance : float, how far the local slope may stray from a term's slope on its stretch

    Returns
    -------
    NoiseTerms
    """
    if not 0.0 < tolerance < 0.25:
        raise AllanError(f'tolerance = {tolerance!r}: allowed: 0 < tolerance < 0.25 (the '
                         'slopes of the terms are 0.5 apart)')
    slopes = local_slopes(curve)
    usable = curve.edf >= MIN_EDF

    def runs(slope: float) -> list[tuple[int, int]]:
        mask = (np.abs(slopes - slope) <= tolerance) & usable
        return [r for r in _stretches(mask) if r[1] - r[0] >= MIN_STRETCH_POINTS]

    white = runs(WHITE_NOISE_SLOPE)
    white_fit = _fit_on(curve, WHITE_NOISE_SLOPE, *white[0]) if white \
        else _bound(curve, WHITE_NOISE_SLOPE, usable)
    walk = runs(RANDOM_WALK_SLOPE)
    walk_fit = _fit_on(curve, RANDOM_WALK_SLOPE, *walk[-1]) if walk \
        else _bound(curve, RANDOM_WALK_SLOPE, usable)
    floor = _floor_stretch(curve, slopes, usable, tolerance)
    floor_fit = _fit_on(curve, FLOOR_SLOPE, *floor) if floor is not None \
        else _bound(curve, FLOOR_SLOPE, usable)
    return NoiseTerms(white_noise=white_fit, bias_instability=floor_fit, random_walk=walk_fit)


def _floor_stretch(curve: AllanCurve, slopes: Array, usable: NDArray[np.bool_],
                   tolerance: float) -> tuple[int, int] | None:
    """
    The points ``[start, stop)`` of the floor, or None when the slope never turns.

    The stationary points are where the local slope changes sign between usable points.
    A maximum is a hump (a correlated bias) when its slope rises to ``2 tolerance`` before
    and falls to ``-2 tolerance`` after it, with :data:`MIN_EDF_HUMP` degrees of freedom:
    the highest such hump is the floor. Otherwise the lowest minimum is. The stretch is
    the run of usable points with ``|slope| <= tolerance`` around the turn (at least the
    point nearest it).
    """
    index = np.flatnonzero(usable)
    if index.shape[0] < 2:
        return None
    s = slopes[index]
    turns = [i for i in range(index.shape[0] - 1) if (s[i] > 0.0) != (s[i + 1] > 0.0)]
    if not turns:
        return None
    # Per turn, the usable point nearer zero slope.
    points = [i if abs(s[i]) <= abs(s[i + 1]) else i + 1 for i in turns]
    humps = [p for t, p in zip(turns, points, strict=True)
             if s[t] > 0.0 and np.max(s[:t + 1]) >= 2.0 * tolerance
             and np.min(s[t + 1:]) <= -2.0 * tolerance and curve.edf[index[p]] >= MIN_EDF_HUMP]
    minima = [p for t, p in zip(turns, points, strict=True) if s[t] <= 0.0]
    if humps:
        best = max(humps, key=lambda p: curve.adev[index[p]])
    elif minima:
        best = min(minima, key=lambda p: curve.adev[index[p]])
    else:
        return None
    start = stop = best
    while start > 0 and abs(s[start - 1]) <= tolerance and index[start - 1] == index[start] - 1:
        start -= 1
    while stop + 1 < index.shape[0] and abs(s[stop + 1]) <= tolerance \
            and index[stop + 1] == index[stop] + 1:
        stop += 1
    return int(index[start]), int(index[stop]) + 1


_SERIES_BELOW = 0.5


def gauss_markov_adev(tau: ArrayLike, *, sigma: float, correlation_time: float) -> Array:
    """
    Allan deviation of a stationary first-order Gauss-Markov process (closed form).

    ``sigma_A^2 = sigma^2 (2 / x) (1 - (3 - 4 e^-x + e^-2x) / (2 x))`` with
    ``x = tau / T``: from the autocovariance ``sigma^2 exp(-|u| / T)``, the variance of a
    tau-average less the covariance of two adjacent ones. It rises as a random walk of
    ``K = sigma sqrt(2 / T)`` for ``tau << T``, peaks at ``0.6174 sigma`` at
    ``tau = 1.89 T`` and falls as white noise of ``N = sigma sqrt(2 T)`` for ``tau >> T``
    (IEEE Std 952-1997, C.6).

    Parameters
    ----------
    tau : array, s, > 0
    sigma : float, stationary standard deviation (unit of the process)
    correlation_time : float, s, > 0
    """
    x = np.asarray(tau, dtype=np.float64) / correlation_time
    # The closed form cancels twice for small x (3 - 4 e^-x + e^-2x ~ 2x, then 1 - that
    # / 2x ~ x^2 / 3): relative error ~ eps / x^2. Below x = 0.5 the power series
    # sum_(k>=3) -(-1)^k (2^k - 4) x^(k-2) / k! (2x/3 - x^2/2 + 7x^3/30 - ...) is used,
    # truncated at k = 20 (next term (2x)^21 / 21! < 1e-19 relative at x = 0.5).
    small = x < _SERIES_BELOW
    xs = np.where(small, 1.0, x)
    closed = (2.0 / xs) * (1.0 - (3.0 - 4.0 * np.exp(-xs) + np.exp(-2.0 * xs)) / (2.0 * xs))
    xl = np.where(small, x, 0.0)
    series = np.zeros_like(xl)
    for k in range(20, 2, -1):
        series = series * xl + (-1.0) ** (k + 1) * (2.0**k - 4.0) / math.factorial(k)
    series = series * xl
    result: Array = sigma * np.sqrt(np.where(small, series, closed))
    return result


def static_scenario(scenario: Scenario) -> Scenario:
    """The scenario's place at rest: the same position and mean attitude, no sway, no speed."""
    return Scenario(
        latitude=scenario.latitude, longitude=scenario.longitude, height=scenario.height,
        heading=Sway.constant(scenario.heading.mean), pitch=Sway.constant(scenario.pitch.mean),
        roll=Sway.constant(scenario.roll.mean),
    )


def static_error_record(
    model: ImuErrorModel, *, scenario: Scenario, C_m_p: ArrayLike, rate_hz: float,
    n_samples: int, chunk: int = 200_000,
) -> tuple[Array, Array]:
    """
    Errors of a static IMU record: measured less true rate and specific force per sample.

    The IMU at rest on a resting turntable (both gimbals at 0) at the scenario's place
    (:func:`static_scenario`): true increments from the core's truth generator, measured
    ones from the error injector with ``model`` (and its seed), both at ``rate_hz``. The
    difference divided by the sample interval is what an Allan analysis of the raw record
    sees, less the Earth rate and gravity (constants, which no Allan deviation sees, but
    whose digits would cost round-off in the cumulative sums).

    Parameters
    ----------
    model : ImuErrorModel, the errors (and the seed of their random parts)
    scenario : Scenario, its place and mean attitude are used
    C_m_p : (3, 3) array, IMU mounting
    rate_hz : float, Hz
    n_samples : int, >= 1
    chunk : int, samples per step (the result does not depend on it)

    Returns
    -------
    gyro : (n_samples, 3) array, rad/s, measured less true ``dtheta_m / dt``
    accel : (n_samples, 3) array, m/s^2, measured less true ``dv_m / dt``
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) \
            or n_samples < 1:
        raise AllanError(f'n_samples = {n_samples!r}: allowed: an integer >= 1')
    if chunk < 1:
        raise AllanError(f'chunk = {chunk!r}: allowed: >= 1')
    truth = TruthGenerator(static_scenario(scenario), None, C_m_p, rate_hz)
    injector = ImuErrorInjector(model, rate_hz)
    gyro = np.empty((int(n_samples), 3))
    accel = np.empty((int(n_samples), 3))
    for k0 in range(0, int(n_samples), chunk):
        k1 = min(k0 + chunk, int(n_samples))
        still = np.zeros(k1 - k0 + 1)
        true = truth.increments_at_ticks(k0, still, still)
        dtheta_m, dv_m = injector.apply(true.dtheta_m, true.dv_m)
        gyro[k0:k1] = (dtheta_m - true.dtheta_m) * rate_hz
        accel[k0:k1] = (dv_m - true.dv_m) * rate_hz
    return gyro, accel
