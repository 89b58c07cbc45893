"""
The filter's epochs against the truth: true error state, sigma, NEES.

In a simulation the error the filter estimates is known: the navigation errors (the
convention of :mod:`rins_core.nav_errors`) and the residual sensor errors, the difference
between the IMU's true errors and the known errors the strapdown removes (the filter's
estimates fed back so far). With the strapdown compensating ``inv(M_est) (measured -
b_est dt)`` and the IMU measuring ``M_true true + b_true dt``, the compensated rate is
``(I + E) true + e`` with ``E = inv(M_est) M_true - I`` and ``e = inv(M_est) (b_true -
b_est)``: the true values of the filter's scale-factor, installation and bias states,
with ``M_true`` and ``b_true`` in the accelerometers' frame, the frame the filter navigates
in (:mod:`rins_core.calibration`). After every feedback the filter's estimate is zero, so
these are its estimation errors.

The normalised estimation error squared ``NEES = e^T P^-1 e`` of a consistent filter is
chi-square with ``n`` degrees of freedom; averaged over ``N`` independent runs, ``N`` times
the average is chi-square with ``N n`` (Bar-Shalom, Li & Kirubarajan 2001, section 5.4).
"""

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core.filter_nav import EpochRecords
from rins_core.imu_model import ImuErrorModel
from rins_core.ins_filter import ACCEL, DLAT, DLON, DV, GYRO, PHI, VERTICAL, StateLayout
from rins_core.nav_errors import attitude_error
from rins_core.rotation import dcm_from_quat, euler_from_dcm
from rins_core.strapdown import Calibration, error_matrix

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]


def residual_sensor_errors(layout: StateLayout, calibration: Calibration,
                           errors: ImuErrorModel) -> Array:
    """
    True values of the layout's sensor-error states (module docstring), in state order.

    The IMU's true errors are taken in the accelerometers' frame, as the calibration reports
    them (:func:`rins_core.calibration.true_terms`): the filter's accelerometer installation
    is symmetric, so the frame it navigates in is the accelerometers' own and the gyro
    installation angles it sees are relative to that frame. A state acting through several
    pairs (``k_ij = k_ji``) has their mean as true value; a state acting through none (the
    vertical velocity error) is not a sensor error and has none here (NaN).

    Returns
    -------
    (n - 7,) array
    """
    values: Array = residual_sensor_errors_of(layout, (calibration,), errors)[0]
    return values


def residual_sensor_errors_of(layout: StateLayout, calibrations: Sequence[Calibration],
                              errors: ImuErrorModel) -> Array:
    """
    :func:`residual_sensor_errors` of each calibration, stacked (the same numbers).

    The inverses and products of all of them in stacked numpy calls: a fine alignment feeds
    its estimates back at every epoch, so a chunk of it holds hundreds of calibrations.

    Returns
    -------
    (C, n - 7) array
    """
    # Imported here: rins_core.calibration imports this module.
    from rins_core.calibration import TERMS, true_terms

    truth = true_terms(errors)
    true_si = {(t.triad, t.kind): truth[t.key] * t.unit for t in TERMS}
    count = len(calibrations)
    # Per triad, the columns E (row-major, 9) then e (3) of every calibration.
    residual: dict[str, Array] = {}
    for triad in (GYRO, ACCEL):
        M_est = np.empty((count, 3, 3))
        bias = np.empty((count, 3))
        for c, calibration in enumerate(calibrations):
            M_est[c] = error_matrix(getattr(calibration, f'{triad}_scale_factor'),
                                    getattr(calibration, f'{triad}_installation'))
            bias[c] = getattr(calibration, f'{triad}_bias')
        M_true = error_matrix(true_si[(triad, 'scale_factor')], true_si[(triad, 'installation')])
        # A stacked inverse and product give each matrix the LAPACK / BLAS result of its own
        # call (the same bits: tests/core/test_filter_track.py).
        inverse = np.linalg.inv(M_est)
        E = inverse @ M_true - np.eye(3)
        e = (inverse @ (true_si[(triad, 'bias')] - bias)[..., None])[..., 0]
        residual[triad] = np.concatenate([E.reshape(count, 9), e], axis=1)
    values = np.empty((count, layout.size - layout.nav_size))
    column = 0
    for block in layout.blocks:
        terms = residual[GYRO if block.triad == GYRO else ACCEL]
        for term in block.terms:
            # Summed pair by pair in order from zero, as the mean of the pairs is defined.
            total = np.zeros(count)
            for i, j in term:
                total += terms[:, 9 + i] if j is None else terms[:, 3 * i + j]
            values[:, column] = total / len(term) if term else math.nan
            column += 1
    return values


def nees(error: ArrayLike, P: ArrayLike) -> float:
    """
    ``e^T P^-1 e`` (by a solve); NaN for a singular ``P`` (e.g. an exactly known state).

    States whose true error is unknown (NaN) are left out: the NEES of the others, with their
    marginal covariance.
    """
    e = np.asarray(error, dtype=np.float64)
    C = np.asarray(P, dtype=np.float64)
    known = np.isfinite(e)
    if not np.all(known):
        e, C = e[known], C[np.ix_(known, known)]
    try:
        return float(e @ np.linalg.solve(C, e))
    except np.linalg.LinAlgError:
        return float('nan')


def nees_of(error: ArrayLike, P: ArrayLike) -> Array:
    """
    :func:`nees` of each row (``error`` (K, n), ``P`` (K, n, n)): the same numbers, stacked.

    Rows with the same unknown (NaN) states share one stacked solve, which gives each
    matrix the LAPACK result of its own call; a stack with a singular matrix falls back to
    row by row, where that row alone is NaN.
    """
    e = np.asarray(error, dtype=np.float64)
    C = np.asarray(P, dtype=np.float64)
    out = np.full(e.shape[0], np.nan)
    known = np.isfinite(e)
    if not known.size or np.all(known == known[0]):
        # One pattern (a track's usual case): no sorting of the patterns, no copies.
        groups = [(np.arange(e.shape[0]), known[0] if known.size else known.reshape(-1))]
    else:
        patterns, group = np.unique(known, axis=0, return_inverse=True)
        groups = [(np.flatnonzero(group.reshape(-1) == g), pattern)
                  for g, pattern in enumerate(patterns)]
    for rows, pattern in groups:
        if rows.size == e.shape[0] and np.all(pattern):
            e_g, C_g = e, C
        else:
            e_g = e[np.ix_(rows, pattern)]
            C_g = C[np.ix_(rows, pattern, pattern)]
        try:
            x = np.linalg.solve(C_g, e_g[..., None])[..., 0]
        except np.linalg.LinAlgError:
            out[rows] = [nees(e_g[r], C_g[r]) for r in range(rows.size)]
            continue
        # A stack of (1, n) @ (n, 1) products is the dot product of nees()'s 1-D @ 1-D
        # per row (einsum would sum in another order).
        out[rows] = (e_g[:, None, :] @ x[..., None])[:, 0, 0]
    return out


def chi2_band(dof: int, runs: int, confidence: float = 0.95) -> tuple[float, float]:
    """
    Two-sided band of the NEES averaged over ``runs`` runs of ``dof`` states each.

    ``runs * mean`` is chi-square with ``runs * dof`` degrees of freedom.
    """
    # Imported here: scipy.stats costs a second at start-up, which every batch run that
    # imports this module for its filter track would otherwise pay.
    from scipy import stats  # type: ignore[import-untyped]

    n = dof * runs
    lower = float(stats.chi2.ppf(0.5 * (1.0 - confidence), n)) / runs
    upper = float(stats.chi2.ppf(0.5 * (1.0 + confidence), n)) / runs
    return lower, upper


@dataclass(frozen=True)
class FilterTrack:
    """
    The filter at its epochs with the truth (all arrays over ``E`` epochs).

    Attributes
    ----------
    sample : (E,) int, ``k``; time : (E,) s
    phase : (E,) int, PHASE_FINE or PHASE_NAVIGATION
    sigma : (E, n) array, the filter's standard deviations (SI, state order)
    error : (E, n) array, the true error state (what the filter should have estimated)
    heading_error : (E,) array, rad, vehicle heading (navigation minus truth, the Euler
        heading of docs/design.md 1.4)
    nees : (E,) array, full-state NEES where the covariance was kept, else NaN
    nees_attitude : (E,) array, NEES of the attitude block alone (3 dof), NaN likewise
    labels : tuple of str, state labels
    """

    sample: IntArray
    time: Array
    phase: IntArray
    sigma: Array
    error: Array
    heading_error: Array
    nees: Array
    nees_attitude: Array
    labels: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.sample.shape[0])


def track_from_records(
    records: EpochRecords, layout: StateLayout, *, rate_hz: float,
    true_C_m_n: ArrayLike, true_C_b_n: ArrayLike, true_v_n: ArrayLike,
    true_latitude: ArrayLike, true_longitude: ArrayLike, C_m_b: ArrayLike,
    errors: ImuErrorModel, residuals: ArrayLike | None = None,
) -> FilterTrack:
    """
    Compare epoch records with the truth at the same samples.

    Parameters
    ----------
    records : EpochRecords (E epochs)
    layout : the filter's StateLayout
    rate_hz : IMU rate
    true_C_m_n, true_C_b_n : (E, 3, 3) arrays, true IMU and vehicle attitude
    true_v_n : (E, 3) array, m/s; true_latitude, true_longitude : (E,) rad
    C_m_b : (E, 3, 3) array, IMU to vehicle from the encoder readings (as the navigator)
    errors : ImuErrorModel, the IMU's true errors
    residuals : (C, n - 7) array or None, :func:`residual_sensor_errors_of` the records'
        calibrations, if the caller has them (None: computed here)
    """
    E = len(records)
    n = layout.size
    C_nav = dcm_from_quat(records.q_m_n) if E else np.zeros((0, 3, 3))
    error = np.zeros((E, n))
    error[:, PHI] = attitude_error(C_nav, true_C_m_n) if E else np.zeros((0, 3))
    error[:, DV] = records.v_n - np.asarray(true_v_n).reshape(E, 3)[:, :2]
    error[:, DLAT] = records.latitude - np.asarray(true_latitude)
    error[:, DLON] = records.longitude - np.asarray(true_longitude)
    if E:
        sensor = (residual_sensor_errors_of(layout, records.calibrations, errors)
                  if residuals is None else np.asarray(residuals, dtype=np.float64))
        error[:, layout.nav_size:] = sensor[records.calibration_index]
    if layout.vertical:
        # The records carry no height or vertical velocity: those errors are unknown here
        # (NaN), and nees() leaves them out (scripts/filter_vertical_study.py
        # checks the vertical ones from the outputs).
        error[:, VERTICAL] = np.nan
    heading_nav = euler_from_dcm(C_nav @ np.swapaxes(np.asarray(C_m_b), -1, -2))[0]
    heading_true = euler_from_dcm(np.asarray(true_C_b_n).reshape(E, 3, 3))[0]
    d_heading = heading_nav - heading_true
    d_heading = d_heading - 2.0 * np.pi * np.round(d_heading / (2.0 * np.pi))
    full = np.full(E, np.nan)
    att = np.full(E, np.nan)
    kept = np.flatnonzero(records.P_index >= 0)
    if kept.size:
        P = records.P[records.P_index[kept]]
        full[kept] = nees_of(error[kept], P)
        att[kept] = nees_of(error[kept][:, PHI], P[:, PHI, PHI])
    return FilterTrack(
        sample=records.sample, time=records.sample / rate_hz, phase=records.phase,
        sigma=records.sigma, error=error, heading_error=d_heading, nees=full,
        nees_attitude=att, labels=tuple(layout.labels()))


def concatenate_tracks(parts: list[FilterTrack]) -> FilterTrack:
    """One track from consecutive pieces (at least one)."""
    names = ('sample', 'time', 'phase', 'sigma', 'error', 'heading_error', 'nees',
             'nees_attitude')
    return FilterTrack(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in names},
                       labels=parts[0].labels)


def within_3sigma_intervals(time: ArrayLike, error: ArrayLike, sigma: ArrayLike,
                            period_s: float, start_s: float) -> IntArray:
    """
    Per interval between fixes: records with every component within 3-sigma, and records.

    An aided run's errors are correlated over a fix interval (the error a fix leaves grows
    until the next one), so whole intervals fall outside together: the share of the
    records within 3-sigma is a mean over intervals, not over independent records.

    Parameters
    ----------
    time : (E,) s; error, sigma : (E, c) arrays, the components checked (e.g. North, East)
    period_s : s, fix period; start_s : s, the first interval's start (the navigation's)

    Returns
    -------
    (I, 2) int array: within, records of each interval that has records, in time order
    """
    t = np.asarray(time, dtype=np.float64)
    inside = np.all(np.abs(np.asarray(error)) <= 3.0 * np.asarray(sigma), axis=1)
    # A record at a fix epoch holds the state after the fix: it opens the next interval.
    index = np.floor((t - start_s) / period_s + 1e-9).astype(np.int64)
    intervals = np.unique(index)
    return np.array([[int(np.sum(inside[index == i])), int(np.sum(index == i))]
                     for i in intervals], dtype=np.int64).reshape(-1, 2)


def worst_share_reference(intervals: list[IntArray], runs: int, *, draws: int = 4000,
                          seed: int = 0) -> tuple[float, float]:
    """
    The worst run's within-3-sigma share that runs behaving like the pooled ones give.

    Synthetic runs of as many intervals as the first run are drawn, with replacement, from
    the intervals of all runs (:func:`within_3sigma_intervals`); each share is its records
    within over its records. Returns the median and the 5th percentile of the smallest of
    ``runs`` such shares: what the worst of ``runs`` seeds is expected to be when every
    seed behaves like the pool, whatever the pool's time correlation within an interval.
    """
    pool = np.concatenate(intervals)
    n = intervals[0].shape[0]
    rng = np.random.default_rng(seed)
    worst = np.empty(draws)
    step = 100  # draws at a time: (step, runs, n, 2) integers, some MB
    for first in range(0, draws, step):
        count = min(step, draws - first)
        picks = pool[rng.integers(0, pool.shape[0], (count, runs, n))]
        shares = picks[..., 0].sum(axis=-1) / picks[..., 1].sum(axis=-1)
        worst[first:first + count] = shares.min(axis=1)
    return float(np.median(worst)), float(np.percentile(worst, 5.0))
