"""
System-level self-calibration on the turntable: the Kalman filter over a calibration scheme.

The calibration is the navigator's fine alignment made long (``hours`` from power-on) on a
scheme of many one-way turns about the vertical and about the horizontal inner axis
(``calib6``, :data:`CALIBRATION_SCHEME`, or the faster ``calib90``; docs/design.md 9.2 for
what they can and cannot see) with the filter at a rate the scheme's gimbal rate needs
(:func:`calibration_filter_rate`), with the full sensor-error state (biases, scale
factors, the six gyro installation angles, the three symmetric accelerometer ones) and,
beside the zero horizontal velocity and the known position, the vertical velocity measured
against zero (:attr:`~rins_core.filter_nav.FilterSettings.vertical_measurement`): the held
vertical channel hides an accelerometer's scale factor along gravity, which the vertical
velocity shows. One implementation: the run is :class:`~rins_core.batch.BatchRun` with these
settings, the estimates are the known errors the filter navigator fed back
(:attr:`~rins_core.filter_nav.FilterNavigator.calibration`), the sigmas those of its
sensor-error states.

The frame the calibration is in. A rotation of both triads together is not observable from
velocity and position (docs/design.md 8.3), so the filter's accelerometer installation is
symmetric: ``I + K_a + A_a = (I + K_a + S)(I + W)`` to first order, with ``S`` and ``W`` the
symmetric and antisymmetric parts of ``A_a``, and the frame the filter navigates in is the
accelerometers' own, ``m' = (I + W) m``. In it the gyros read ``(I + K_g + A_g)(I - W)``:
their installation angles are ``A_g - W``. These are the true values the estimates are
compared with (:func:`true_terms`), and what a calibration file holds: applied, it leaves
the same small rotation ``W`` on both triads, a mounting error that changes no velocity or
position. The six accelerometer angles of the file are ``S``'s (``k_ij = k_ji``).
"""

from collections.abc import Callable
from dataclasses import dataclass, replace
import math

import numpy as np
from numpy.typing import NDArray

from rins_core.batch import BatchRun, RunConfig
from rins_core.filter_nav import FilterSettings
from rins_core.filter_track import FilterTrack, concatenate_tracks
from rins_core.imu_model import ImuErrorModel
from rins_core.ins_filter import ACCEL, GYRO, NAV_SIZE, FilterError, StateLayout
from rins_core.schedule import Scheme
from rins_core.strapdown import Calibration
from rins_core.units import ARCSEC, DEG, DEG_PER_H, MICRO_G, PPM

Array = NDArray[np.float64]

CALIBRATION_SCHEME = 'calib6'
"""The built-in scheme of a calibration (:data:`rins_core.schedule.BUILTIN_SCHEMES`)."""

MAX_TURN_PER_INTERVAL = 45.0 * DEG
"""Largest gimbal turn in one filter interval of a calibration (rad). Chosen when the
transition weighted a gyro error's effect on the velocity inside an interval as if the IMU
stood at the interval's mean attitude (about a sixth of the turn per interval off, 22 % at
90 deg): noise-free calibrations on ``calib90`` with the same measurement information per
second then moved an estimate by up to 0.027 sigma at 90 deg per interval and 0.0055 at 45
deg against 10 Hz. With the first-moment sums (``_filter_kernels.sensor_moments_kernel``)
the transition is 4e-5 off at 90 deg, and the same comparison moves
no estimate by more than 0.0011 sigma at 90 deg and 0.0005 at 45 (0.25 h, docs/design.md
9.2): the bound is kept, not needed by the transition any more."""

FILTER_RATES_HZ = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
"""The filter rates a calibration chooses from (each a whole number of the usual IMU
rates' samples per interval)."""

DEFAULT_HOURS = 2.0
"""Calibration time from power-on (h)."""

INSTALLATION_PAIRS = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))
"""``(i, j)`` of the six installation angles ``k12 k13 k21 k23 k31 k32``."""


@dataclass(frozen=True)
class TermSpec:
    """
    One calibrated term: a triad's bias, scale factors or installation angles.

    Attributes
    ----------
    key : str, the summary key (unit-suffixed)
    param : str, the nav node's ``calibrated_*`` parameter
    triad : 'gyro' or 'accel'
    kind : 'bias', 'scale_factor' or 'installation'
    unit : float, SI value of one unit of the key
    """

    key: str
    param: str
    triad: str
    kind: str
    unit: float

    @property
    def pairs(self) -> tuple[tuple[int, int | None], ...]:
        """The ``(i, j)`` of each value (``j`` None for a bias)."""
        if self.kind == 'bias':
            return ((0, None), (1, None), (2, None))
        if self.kind == 'scale_factor':
            return ((0, 0), (1, 1), (2, 2))
        return INSTALLATION_PAIRS


TERMS = (
    TermSpec('gyro_bias_deg_per_h', 'calibrated_gyro_bias_deg_per_h', GYRO, 'bias', DEG_PER_H),
    TermSpec('gyro_scale_factor_ppm', 'calibrated_gyro_scale_factor_ppm', GYRO, 'scale_factor',
             PPM),
    TermSpec('gyro_installation_arcsec', 'calibrated_gyro_installation_arcsec', GYRO,
             'installation', ARCSEC),
    TermSpec('accel_bias_ug', 'calibrated_accel_bias_ug', ACCEL, 'bias', MICRO_G),
    TermSpec('accel_scale_factor_ppm', 'calibrated_accel_scale_factor_ppm', ACCEL,
             'scale_factor', PPM),
    TermSpec('accel_installation_arcsec', 'calibrated_accel_installation_arcsec', ACCEL,
             'installation', ARCSEC),
)
"""Every calibrated term, in the order of the reports."""


def calibration_settings(settings: FilterSettings, hours: float) -> FilterSettings:
    """
    The filter settings of a calibration of ``hours`` from power-on.

    Everything of ``settings`` is kept (priors, noises, coarse alignment) except: start from
    an alignment that lasts the whole run, the full sensor-error state, the vertical
    velocity measurement, and the gyro installation prior: in the accelerometers' frame the
    gyro angles are ``A_g - W`` (module docstring), and ``W`` (an antisymmetric part of
    accelerometer angles of sigma ``s_a`` each) has the sigma ``s_a / sqrt(2)``, so their
    prior is ``sqrt(s_g^2 + s_a^2 / 2)``.

    Raises
    ------
    FilterError
        For ``hours`` not positive or not longer than the coarse alignment.
    """
    if not (math.isfinite(hours) and hours * 3600.0 > settings.coarse_align_duration_s):
        raise FilterError(f'hours = {hours!r}: allowed: longer than the coarse alignment '
                          f'({settings.coarse_align_duration_s:g} s)')
    gyro_installation = math.hypot(settings.gyro_installation_sigma,
                                   settings.accel_installation_sigma / math.sqrt(2.0))
    return replace(settings, start='align', align_duration_s=hours * 3600.0,
                   scale_factor_states=True, installation_states=True,
                   gyro_installation_sigma=gyro_installation, vertical_measurement=True,
                   aiding=())


def calibration_filter_rate(scheme: Scheme, rate_hz: float, configured_hz: float) -> float:
    """
    The filter rate of a calibration on ``scheme``.

    At most :data:`MAX_TURN_PER_INTERVAL` of gimbal turn per filter interval:
    ``configured_hz`` (the params file's ``filter_rate_hz``) is kept when it is fast enough;
    otherwise the slowest of :data:`FILTER_RATES_HZ` that is, and that divides ``rate_hz``
    (the IMU rate) into whole samples.

    Raises
    ------
    FilterError
        When no rate of :data:`FILTER_RATES_HZ` up to ``rate_hz`` is fast enough.
    """
    fastest = max(m.peak_rate for m in scheme.moves)
    # A rounding allowance: 90 deg/s at 5 Hz is exactly the bound.
    bound = MAX_TURN_PER_INTERVAL * (1.0 + 1e-9)
    if fastest / configured_hz <= bound:
        return configured_hz
    for f in FILTER_RATES_HZ:
        samples = rate_hz / f
        if f <= rate_hz and fastest / f <= bound and abs(samples - round(samples)) < 1e-9:
            return f
    raise FilterError(
        f'scheme {scheme.name!r}: gimbal rate {fastest / DEG:g} deg/s needs a filter rate of '
        f'at least {fastest / MAX_TURN_PER_INTERVAL:g} Hz ({MAX_TURN_PER_INTERVAL / DEG:g} deg '
        f'per interval); allowed: one of {FILTER_RATES_HZ} Hz that divides the IMU rate '
        f'({rate_hz:g} Hz)')


def calibration_config(config: RunConfig, hours: float) -> RunConfig:
    """
    ``config`` made a calibration run of ``hours`` (the scheme is ``config``'s).

    The filter runs at :func:`calibration_filter_rate`.
    """
    if config.nav_filter is None:
        raise FilterError('a calibration needs the filter settings (nav_filter); got None')
    settings = calibration_settings(config.nav_filter, hours)
    rate = calibration_filter_rate(config.turntable.scheme, config.rate_hz,
                                   settings.filter_rate_hz)
    return replace(config, nav_filter=replace(settings, filter_rate_hz=rate), duration_s=0.0)


def term_values(calibration: Calibration, term: TermSpec) -> Array:
    """The term's values of ``calibration`` in the key's units."""
    value = np.asarray(getattr(calibration, f'{term.triad}_{term.kind}'), dtype=np.float64)
    result: Array = value / term.unit
    return result


def true_terms(errors: ImuErrorModel) -> dict[str, Array]:
    """
    The true values of every term in the accelerometers' frame (module docstring).

    Returns
    -------
    dict key -> array in the key's units
    """
    A_a = np.zeros((3, 3))
    for (i, j), k in zip(INSTALLATION_PAIRS, errors.accel.installation, strict=True):
        A_a[i, j] = k
    S = 0.5 * (A_a + A_a.T)
    W = 0.5 * (A_a - A_a.T)
    out: dict[str, Array] = {}
    for term in TERMS:
        model = getattr(errors, term.triad)
        if term.kind == 'bias':
            value = np.asarray(model.bias, dtype=np.float64)
        elif term.kind == 'scale_factor':
            value = np.asarray(model.scale_factor, dtype=np.float64)
        elif term.triad == ACCEL:
            value = np.array([S[i, j] for i, j in INSTALLATION_PAIRS])
        else:
            value = np.asarray(model.installation, dtype=np.float64) - np.array(
                [W[i, j] for i, j in INSTALLATION_PAIRS])
        out[term.key] = value / term.unit
    return out


def term_state_columns(layout: StateLayout) -> dict[str, list[int]]:
    """
    Per term, the state index of each of its values (-1: not a state of ``layout``).

    A state with pairs ``(i, j)`` and ``(j, i)`` (a symmetric accelerometer angle) serves
    both values.
    """
    column: dict[tuple[str, int, int | None], int] = {}
    for block in layout.blocks:
        start = layout.index(block.name).start
        for m, term in enumerate(block.terms):
            for i, j in term:
                column[(block.triad, i, j)] = start + m
    return {t.key: [column.get((t.triad, i, j), -1) for i, j in t.pairs] for t in TERMS}


def sigma_in_units(layout: StateLayout, sigma: Array) -> dict[str, Array]:
    """
    The filter's sigma of every term, ``(E, 3 or 6)`` in the key's units, from ``(E, n)``.

    To first order a term's change is its state (``M <- M (I + E)`` with ``M`` near ``I``,
    ``b <- b + M e``), so its sigma is the state's; NaN for a value with no state.
    """
    rows = np.atleast_2d(np.asarray(sigma, dtype=np.float64))
    out: dict[str, Array] = {}
    for term in TERMS:
        columns = term_state_columns(layout)[term.key]
        values = np.full((rows.shape[0], len(columns)), np.nan)
        for c, index in enumerate(columns):
            if index >= NAV_SIZE:
                values[:, c] = rows[:, index] / term.unit
        out[term.key] = values
    return out


@dataclass(frozen=True)
class TermResult:
    """
    One term after the calibration, in its key's units.

    Attributes
    ----------
    estimate, sigma : arrays, the known error fed back and the filter's 1-sigma
    truth : array or None, the true value (a simulation); None when unknown
    """

    estimate: Array
    sigma: Array
    truth: Array | None

    @property
    def error(self) -> Array | None:
        """Estimate minus truth (None without the truth)."""
        return None if self.truth is None else self.estimate - self.truth


@dataclass(frozen=True)
class CalibrationResult:
    """
    A calibration run's outcome.

    Attributes
    ----------
    calibration : Calibration, the known errors at the end (what the file holds)
    terms : dict key -> TermResult, in the order of :data:`TERMS`
    track : FilterTrack, the filter's epochs against the truth
    sigma_history : dict key -> (E, 3 or 6) array, every epoch's sigma in the key's units
    covariance : (n, n) array, the filter's final covariance (SI, state order)
    state_error : (n,) array, the estimation error of each sensor-error state (SI: estimate
        minus truth of the term value it is), NaN for the others (navigation, vertical
        velocity); with ``covariance`` the NEES of the calibration
    filter_rate_hz : float, the filter rate the calibration ran at
        (:func:`calibration_filter_rate`)
    """

    calibration: Calibration
    terms: dict[str, TermResult]
    track: FilterTrack
    sigma_history: dict[str, Array]
    covariance: Array
    state_error: Array
    filter_rate_hz: float


def run_calibration(config: RunConfig, hours: float = DEFAULT_HOURS, *,
                    on_progress: Callable[[int, int], None] | None = None
                    ) -> CalibrationResult:
    """
    Calibrate: the run of :func:`calibration_config`, its estimates, sigmas and truth.

    Parameters
    ----------
    config : RunConfig, the simulation (scheme, mounting, errors, seed, filter priors)
    hours : float, calibration time from power-on
    on_progress : called with (samples done, samples total) after every chunk
    """
    cfg = calibration_config(config, hours)
    run = BatchRun(cfg)
    tracks = []
    for out in run.chunks():
        if out.filter_track is not None:
            tracks.append(out.filter_track)
        if on_progress is not None:
            on_progress(run.samples_done, cfg.n_samples)
    navigator = run.filter_navigator
    assert navigator is not None
    track = concatenate_tracks(tracks)
    history = sigma_in_units(navigator.layout, track.sigma)
    truth = true_terms(cfg.errors)
    calibration = navigator.calibration
    terms = {t.key: TermResult(estimate=term_values(calibration, t),
                               sigma=history[t.key][-1], truth=truth[t.key]) for t in TERMS}
    layout = navigator.layout
    state_error = np.full(layout.size, np.nan)
    for t in TERMS:
        error = terms[t.key].error
        assert error is not None
        for value, index in zip(error, term_state_columns(layout)[t.key], strict=True):
            if index >= NAV_SIZE:
                state_error[index] = value * t.unit
    kalman = navigator.kalman
    assert kalman is not None and cfg.nav_filter is not None
    return CalibrationResult(calibration=calibration, terms=terms, track=track,
                             sigma_history=history, covariance=kalman.P.copy(),
                             state_error=state_error,
                             filter_rate_hz=cfg.nav_filter.filter_rate_hz)


def calibration_parameters(calibration: Calibration) -> dict[str, list[float]]:
    """The nav node's ``calibrated_*`` parameters of ``calibration`` (their units)."""
    return {t.param: [float(v) for v in term_values(calibration, t)] for t in TERMS}
