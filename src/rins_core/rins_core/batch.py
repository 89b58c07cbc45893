"""
One batch run: truth, IMU errors and navigation composed in one process, in chunks.

The same core objects the live nodes wrap (:class:`~rins_core.imu_truth.TruthGenerator`,
the IMU error injector, :class:`~rins_core.strapdown.Strapdown`, the turntable's encoder
model and :mod:`rins_core.compensation`) are stepped chunk by chunk, so memory stays bounded
however long the run and the result does not depend on the chunk size. Every
``output_every`` samples the navigation solution, the truth and the errors are recorded.

A chunk is made in two stages: :meth:`BatchRun.measure` (the truth and the IMU errors:
what the IMU simulator publishes) and :meth:`BatchRun.navigate` (the encoder readings, the
navigator and the error figures: :meth:`BatchRun.integrate`, then :meth:`BatchRun.outputs`).
They take about the same time.
The second needs nothing of the first but its arrays, so with ``threads`` the next chunk is
measured in another thread while this one is navigated (:func:`rins_core.pipeline.run_ahead`;
both stages' kernels release the GIL); each stage runs the same operations in the same
order either way, so the results are the same bits.
"""

from collections.abc import Callable, Generator, Iterator, Sequence
from dataclasses import dataclass, field
import math
import threading
import time

import numpy as np
from numpy.typing import NDArray

from rins_core.aiding import SimulatedAiding, SimulatedHeightReference
from rins_core.compensation import (
    GimbalRateSteps,
    initial_state_from_truth,
    vehicle_attitude,
    vehicle_rate_b,
)
from rins_core.earth import earth_rate_n, transport_rate_n
from rins_core.error_reduce import ReducedErrors, ReducedSeries
from rins_core.filter_nav import VELOCITY_B, EpochRecords, FilterNavigator, FilterSettings
from rins_core.filter_track import (
    FilterTrack,
    concatenate_tracks,
    residual_sensor_errors_of,
    track_from_records,
)
from rins_core.imu_model import ImuErrorInjector, ImuErrorModel
from rins_core.imu_truth import TruthChunk, TruthGenerator
from rins_core.nav_errors import ErrorSeries, ErrorSummary, navigation_errors
from rins_core.params import ConfigError
from rins_core.pipeline import map_ahead, run_ahead
from rins_core.strapdown import (
    DEFAULT_VERTICAL_TIME_CONSTANT_S,
    Calibration,
    NavOutput,
    NavState,
    Strapdown,
)
from rins_core.trajectory import Scenario
from rins_core.turntable import C_p_b, Turntable

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

class NonFiniteError(RuntimeError):
    """The navigation solution became NaN or infinite: the run failed (never a result)."""


DEFAULT_CHUNK = 100_000
"""Samples per chunk: ~20 MB of working arrays, large enough to amortise the call costs."""

TRUTH_WORKERS = 2
"""Threads computing a threaded run's truth (:class:`MountedTruth`), chunks in turn."""

AHEAD_NICE = 10
"""How much lower the truth's and the IMU errors' threads are scheduled than the navigation.

They only have to stay a chunk ahead (bounded queues): when the stages want more than the
cores, the navigation, the pipeline's last stage and a run's critical path with the filter,
then runs whenever it can, and the others take what is left. Otherwise the scheduler shares
the cores evenly and the navigation waits for one: about a fifth of its time (design 5.6)."""


@dataclass(frozen=True)
class RunConfig:
    """
    Everything one batch run needs, already validated and in SI units.

    Attributes
    ----------
    scenario, turntable : the vehicle truth and the true gimbals
    C_m_p : (3, 3) array, IMU mounting
    mount : str, a label for reports ('traditional', 'body_diagonal', 'custom')
    errors : ImuErrorModel, the errors the IMU has
    seed : int, seed of every random process
    rate_hz : float, IMU sample rate
    duration_s : float, simulated time
    output_every : int, record every this many samples
    calibration : Calibration or None, the known errors the navigator removes
    encoder_seed : int, seed of the encoder noise (as the turntable node's parameter)
    nav_filter : FilterSettings or None, the Kalman filter (and, with ``start='align'``,
        the self-alignment before the navigation); None: the plain strapdown from the truth
    error_draw : str, how ``errors`` was drawn (``imu_sim_node.error_draw``), for reports
    vertical_channel : str, the strapdown's vertical channel ('held', 'free', 'damped'; with
        ``nav_filter`` that of the filter: 'held' or 'free')
    vertical_time_constant_s : float, s, the damped loop's time constant
    height_reference_every : int, samples between simulated height references for the
        damped channel (:class:`rins_core.aiding.SimulatedHeightReference`); 0: none
    height_reference_sigma_m : float, m, their noise
    held_height_sigma, held_vertical_velocity_sigma : m and m/s, the standard deviations the
        published covariances give the held vertical channel (``nav_node``'s
        ``held_height_sigma_m``, ``held_vertical_velocity_sigma_mps``)
    """

    scenario: Scenario
    turntable: Turntable
    C_m_p: Array
    mount: str
    errors: ImuErrorModel
    seed: int
    rate_hz: float
    duration_s: float
    output_every: int = 100
    calibration: Calibration | None = None
    encoder_seed: int = 0
    label: str = ''
    nav_filter: FilterSettings | None = None
    error_draw: str = 'fixed'
    vertical_channel: str = 'held'
    vertical_time_constant_s: float = DEFAULT_VERTICAL_TIME_CONSTANT_S
    height_reference_every: int = 0
    height_reference_sigma_m: float = 1.0
    held_height_sigma: float = 1.0
    held_vertical_velocity_sigma: float = 0.01

    def __post_init__(self) -> None:
        # An alignment-only run (rins align) navigates for no time after it.
        if not (math.isfinite(self.duration_s) and self.duration_s >= 0.0
                and (self.duration_s > 0.0 or self.align_s > 0.0)):
            raise ConfigError(f'duration = {self.duration_s!r} s: allowed: > 0 (>= 0 after '
                              'an alignment)')
        if self.output_every < 1:
            raise ConfigError(f'output_every = {self.output_every!r}: allowed: >= 1')
        if self.nav_filter is not None and \
                self.vertical_channel != self.nav_filter.vertical_channel:
            raise ConfigError(f'vertical_channel = {self.vertical_channel!r}: allowed: that '
                              f'of the Kalman filter ({self.nav_filter.vertical_channel!r})')

    @property
    def align_s(self) -> float:
        """Alignment time before the navigation (s): 0 unless ``nav_filter`` aligns."""
        f = self.nav_filter
        return f.align_duration_s if f is not None and f.start == 'align' else 0.0

    @property
    def n_samples(self) -> int:
        """
        Number of IMU samples: the whole samples in ``duration_s``, after the alignment.

        With ``start='align'`` the run is the alignment followed by ``duration_s`` of
        navigation (time from power-on); the error figures cover the navigation.
        """
        return int(math.floor((self.align_s + self.duration_s) * self.rate_hz + 1e-9))


@dataclass(frozen=True)
class OutputChunk:
    """
    Recorded states at the output samples of one chunk (all arrays length M).

    Attributes
    ----------
    sample : sample index k; time = k / rate_hz
    time : s
    nav_C_b_n, nav_v_n, nav_latitude, nav_longitude, nav_height : navigation solution
    true_C_b_n, true_v_n, true_latitude, true_longitude, true_height, true_w_nb_b : truth
    encoder_alpha, encoder_beta : rad, the encoder readings the navigator used
    gimbal_alpha_rate, gimbal_beta_rate : rad/s, true gimbal rates
    nav_w_nb_b : rad/s, vehicle rate from the measured IMU rate of the sample ending there
    errors : ErrorSeries of these samples
    filter_track : FilterTrack or None, the filter's epochs of the chunk with the truth
        (runs with ``nav_filter`` only)
    nav_P : (K, n, n) array or None, the filter's covariances the outputs carry (runs with
        ``nav_filter`` only): for each output the last one the filter kept at or before it
        (every epoch of the fine alignment, every measurement epoch and every
        ``covariance_every_s`` of the navigation), ``nav_P[nav_P_index[i]]`` for output ``i``
    nav_P_index : (M,) int or None, see ``nav_P``
    nav_w_im_m : (M, 3) array, rad/s, the measured IMU rate of the sample ending at each
        output (the rate the gyro scale-factor states scale)
    imu_dtheta_m, imu_dv_m : (N, 3) measured increments of every sample of the chunk
        (only when the run was asked to keep them), with ``imu_sample`` their indices
    joint_sample, joint_alpha, joint_beta, joint_alpha_rate, joint_beta_rate : the joint
        states of every sample (kept with the increments, so that a bag can be navigated
        again): encoder angles (rad) and true gimbal rates (rad/s) at ``t_k``; the first
        chunk starts with sample 0, whose angles are the true ones (the navigator's
        initial state uses the true gimbal attitude and no encoder reading is drawn there)
    """

    sample: IntArray
    time: Array
    nav_C_b_n: Array
    nav_v_n: Array
    nav_latitude: Array
    nav_longitude: Array
    nav_height: Array
    true_C_b_n: Array
    true_v_n: Array
    true_latitude: Array
    true_longitude: Array
    true_height: Array
    true_w_nb_b: Array
    encoder_alpha: Array
    encoder_beta: Array
    gimbal_alpha_rate: Array
    gimbal_beta_rate: Array
    nav_w_nb_b: Array
    errors: ErrorSeries
    filter_track: FilterTrack | None = None
    nav_P: Array | None = None
    nav_P_index: IntArray | None = None
    nav_w_im_m: Array | None = None
    imu_sample: IntArray | None = None
    imu_dtheta_m: Array | None = None
    imu_dv_m: Array | None = None
    joint_sample: IntArray | None = None
    joint_alpha: Array | None = None
    joint_beta: Array | None = None
    joint_alpha_rate: Array | None = None
    joint_beta_rate: Array | None = None


@dataclass(frozen=True)
class Measurements:
    """
    What :meth:`BatchRun.measure` hands to :meth:`BatchRun.navigate`: samples ``k0+1..k1``.

    Attributes
    ----------
    k0, k1 : the chunk is the intervals ending at samples ``k0 + 1 .. k1``
    dtheta_m, dv_m : (N, 3) measured increments (rad, m/s): the truth with the IMU errors
    alpha, beta : (N,) true gimbal angles at ``t_k`` (rad), for the encoder readings
    """

    k0: int
    k1: int
    dtheta_m: Array
    dv_m: Array
    alpha: Array
    beta: Array


_ERROR_SERIES = ('attitude', 'heading', 'pitch', 'roll', 'velocity', 'latitude', 'longitude',
                 'lat_nmi', 'lon_nmi')


def concatenate_errors(parts: list[ErrorSeries]) -> ErrorSeries:
    """One :class:`ErrorSeries` from consecutive pieces."""
    return ErrorSeries(**{n: np.concatenate([getattr(p, n) for p in parts])
                          for n in _ERROR_SERIES})


@dataclass
class RunResult:
    """
    Outcome of a run: the error series at the output samples and their summary.

    ``filter_track`` (runs with a filter) holds the filter's epochs against the truth,
    alignment included; ``time`` and ``errors`` cover the navigation phase.
    """

    config: RunConfig
    time: Array
    errors: ErrorSeries
    samples: int
    wall_s: float
    filter_track: FilterTrack | None = None
    summary: ErrorSummary = field(init=False)

    def __post_init__(self) -> None:
        self.summary = self.errors.summary()

    @property
    def horizontal_velocity_rms(self) -> float:
        """m/s, the RMS of the horizontal velocity error, ``sqrt(mean(vE^2 + vN^2))``."""
        v = self.errors.velocity[:, :2]
        return float(np.sqrt(np.mean(np.sum(v * v, axis=1))))


def initial_state(config: RunConfig, encoder_alpha0: float, encoder_beta0: float
                  ) -> NavState:
    """
    The state the navigator starts from (docs/design.md section 4).

    The true vehicle state at ``t = 0`` through the gimbals as the encoders read them (ideal
    axes), exactly as the live navigator derives it from the first joint state.
    """
    return initial_state_from_truth(config.scenario,
                                    C_p_b=C_p_b(encoder_alpha0, encoder_beta0),
                                    C_m_p=config.C_m_p)


def same_truth(a: RunConfig, b: RunConfig, *, mounting: bool = True) -> bool:
    """
    Whether two runs have the same true IMU increments: scenario, gimbals, mounting, rate.

    Seeds, IMU errors, calibration, encoder noise, duration and outputs may differ. With
    ``mounting`` False the mountings may differ too (the same motion of the inner gimbal:
    :meth:`~rins_core.imu_truth.TruthGenerator.increments_mounted` gives both at once).
    """
    return (a.scenario == b.scenario and a.turntable.scheme == b.turntable.scheme
            and a.turntable.imperfections.nonorthogonality
            == b.turntable.imperfections.nonorthogonality
            and (not mounting or np.array_equal(a.C_m_p, b.C_m_p)) and a.rate_hz == b.rate_hz)


@dataclass(frozen=True)
class ChunkGimbals:
    """
    What the navigation of one chunk takes from the turntable (samples ``k0 + 1 .. k1``).

    Attributes
    ----------
    alpha_enc, beta_enc : (N,) encoder readings at ``t_k`` (rad)
    tick_rates : (N + 1, 2) joint-state velocities at the ticks ``t_k0 .. t_k1`` (rad/s)
    rate_change : (N, 3) the strapdown's ``gimbal_rate_change`` rows
    """

    alpha_enc: Array
    beta_enc: Array
    tick_rates: Array
    rate_change: Array


class GimbalStream:
    """
    The encoder readings, joint-state rates and rate steps of a run's chunks, in order.

    The encoder noise stream starts with sample 0 (drawn here, as the turntable node
    publishes it first); :attr:`alpha0`, :attr:`beta0` are its readings.
    """

    def __init__(self, config: RunConfig) -> None:
        self.config = config
        self._rng = np.random.default_rng(config.encoder_seed)
        gimbal0 = config.turntable.state(0.0)
        alpha0, beta0 = config.turntable.encoder_readings(gimbal0.alpha, gimbal0.beta,
                                                          self._rng)
        self.alpha0, self.beta0 = float(alpha0), float(beta0)
        self._rate_steps = GimbalRateSteps(config.C_m_p, config.rate_hz)
        self._beta_enc_last = self.beta0
        self._k = 0

    def chunk(self, k0: int, k1: int, alpha: Array, beta: Array) -> ChunkGimbals:
        """The next chunk's (true angles ``alpha``, ``beta`` at ``t_k0+1 .. t_k1``)."""
        if k0 != self._k:
            raise ValueError(f'gimbals of samples {k0 + 1}..{k1} asked for; the stream is '
                             f'at sample {self._k} (chunks in order)')
        self._k = k1
        cfg = self.config
        # Encoder readings of every sample are drawn (as the turntable node does), so the
        # noise stream is the same whatever the output rate.
        alpha_enc, beta_enc = cfg.turntable.encoder_readings(alpha, beta, self._rng)
        # Joint states at the ticks t_k0 .. t_k1 (what the turntable node publishes): those
        # at the interval starts give the gimbal rate steps.
        tick_rates = np.empty((k1 - k0 + 1, 2))
        cfg.turntable.rates(np.arange(k0, k1 + 1, dtype=np.int64) / cfg.rate_hz,
                            out=(tick_rates[:, 0], tick_rates[:, 1]))
        beta_start = np.concatenate([[self._beta_enc_last], beta_enc[:-1]])
        self._beta_enc_last = float(beta_enc[-1])
        rate_change = self._rate_steps.changes(beta_start, tick_rates)
        return ChunkGimbals(alpha_enc=alpha_enc, beta_enc=beta_enc, tick_rates=tick_rates,
                            rate_change=rate_change)


class SharedGimbals:
    """A :class:`GimbalStream` read by the runs of a group: each chunk computed once."""

    def __init__(self, stream: GimbalStream) -> None:
        self.stream = stream
        self.alpha0, self.beta0 = stream.alpha0, stream.beta0
        self._last: tuple[tuple[int, int], ChunkGimbals] | None = None
        self.computed = 0
        """Chunks computed (the others were shared)."""

    def chunk(self, k0: int, k1: int, alpha: Array, beta: Array) -> ChunkGimbals:
        """:meth:`GimbalStream.chunk`, once per chunk for the whole group (in order)."""
        if self._last is None or self._last[0] != (k0, k1):
            self._last = ((k0, k1), self.stream.chunk(k0, k1, alpha, beta))
            self.computed += 1
        return self._last[1]


def same_gimbals(a: RunConfig, b: RunConfig) -> bool:
    """Whether two runs of one truth read the same encoders (the same noise, the same steps)."""
    return (same_truth(a, b) and a.encoder_seed == b.encoder_seed
            and a.turntable.imperfections == b.turntable.imperfections)


class SharedTruth:
    """
    One truth stream for the runs of a group (:func:`same_truth`): each chunk made once.

    The runs of :func:`run_batch_group` ask for the same chunks one after the other; the
    last one is kept. The truth depends on the samples alone, so every run gets the bits
    its own generator would give.
    """

    def __init__(self, config: RunConfig) -> None:
        self.config = config
        self._generator = TruthGenerator(config.scenario, config.turntable, config.C_m_p,
                                         config.rate_hz)
        self._last: tuple[tuple[int, int], TruthChunk] | None = None
        self.computed = 0
        """Chunks computed (the others were shared)."""
        self._gimbals: SharedGimbals | None = None
        self._outputs: tuple[tuple[int, int], Array,
                             tuple[Array, Array, Array, Array, Array, Array]] | None = None

    def increments(self, k0: int, k1: int) -> TruthChunk:
        """:meth:`TruthGenerator.increments`, once per chunk for the whole group."""
        if self._last is None or self._last[0] != (k0, k1):
            self._last = ((k0, k1), self._generator.increments(k0, k1))
            self.computed += 1
        return self._last[1]

    def gimbals(self, config: RunConfig) -> SharedGimbals | None:
        """
        The group's gimbal stream for a run with these encoders, or None for other ones.

        The runs of a group read the same encoders unless their encoder seeds or
        imperfections differ (:func:`same_gimbals`): one stream, of its own noise
        generator, serves them all, each chunk computed once.
        """
        if not same_gimbals(self.config, config):
            return None
        if self._gimbals is None:
            self._gimbals = SharedGimbals(GimbalStream(self.config))
        return self._gimbals

    def at_outputs(self, k0: int, k1: int, t: Array
                   ) -> tuple[Array, Array, Array, Array, Array, Array]:
        """
        The truth at the output times ``t`` of chunk ``k0 .. k1``, once for the group.

        ``(C_b_n, latitude, longitude, height, v_n, w_nb_b)`` of the scenario; runs whose
        outputs fall at other times (another ``output_every``) get their own.
        """
        last = self._outputs
        if last is not None and last[0] == (k0, k1) and np.array_equal(last[1], t):
            return last[2]
        sc = self.config.scenario
        lat, lon, h = sc.position(t)
        truth = (sc.C_b_n(t), np.asarray(lat), np.asarray(lon), np.asarray(h),
                 sc.velocity_n(t), sc.w_nb_b(t))
        self._outputs = ((k0, k1), t.copy(), truth)
        return truth


class MountedTruth:
    """
    The truth of runs that differ at most in their mounting, computed ahead in threads.

    Chunk after chunk of ``chunk`` samples from sample ``k0`` on, the integrals in ``p`` are
    computed once and rotated into every run's ``m``
    (:meth:`~rins_core.imu_truth.TruthGenerator.increments_mounted`, bit for bit each
    run's own generator), by :data:`TRUTH_WORKERS` threads taking the chunks in turn, each
    at most a chunk ahead of the runs. Each run reads its mounting through :meth:`view`; the
    runs may read from threads of their own, in any interleaving, as long as each asks for
    the chunks in order. :meth:`close` stops the threads.

    Parameters
    ----------
    configs : the runs (:func:`same_truth` but for the mounting), index ``j`` for ``view(j)``
    chunk : samples per chunk, as the runs will ask for them
    k0 : the sample the first chunk starts after

    Raises
    ------
    ConfigError
        If the runs differ in more than their mounting or their number of samples, or none
        is given.
    """

    def __init__(self, configs: Sequence[RunConfig], *, chunk: int, k0: int = 0) -> None:
        if not configs:
            raise ConfigError('MountedTruth: allowed: at least one configuration')
        first = configs[0]
        for c in configs[1:]:
            if not same_truth(first, c, mounting=False) or c.n_samples != first.n_samples:
                raise ConfigError(f'{c.label or "run"}: allowed: the scenario, gimbals, rate '
                                  f'and duration of {first.label or "the first run"}')
        self.configs = list(configs)
        generator = TruthGenerator(first.scenario, first.turntable, first.C_m_p, first.rate_hz)
        mountings = [c.C_m_p for c in configs]
        n_samples = first.n_samples

        def truth(span: tuple[int, int]) -> tuple[int, int, list[TruthChunk]]:
            a, b = span
            # One mounting: the run's own call, exactly.
            return a, b, ([generator.increments(a, b)] if len(mountings) == 1
                          else generator.increments_mounted(a, b, mountings))

        spans = [(a, min(a + chunk, n_samples)) for a in range(k0, n_samples, chunk)]
        # The truth is the largest stage of a run (about a third of its work): in two
        # threads, chunk about chunk, no thread of the run needs more than a core's half.
        # Each chunk is a function of its samples alone, so the bits are the same.
        self._ahead = map_ahead(truth, spans, name='truth', workers=TRUTH_WORKERS, depth=1,
                                nice=AHEAD_NICE)
        self._lock = threading.Lock()
        self._waiting: dict[tuple[int, int], list[TruthChunk | None]] = {}

    def view(self, j: int) -> 'MountingView':
        """The truth of run ``j`` (its ``increments``), for :class:`BatchRun`'s ``truth``."""
        return MountingView(self, j)

    def increments(self, j: int, k0: int, k1: int) -> TruthChunk:
        """Run ``j``'s true increments of samples ``k0 + 1 .. k1`` (the next chunk it reads)."""
        with self._lock:
            if (k0, k1) not in self._waiting:
                a, b, computed = next(self._ahead)
                if (a, b) != (k0, k1):
                    raise ValueError(f'truth of samples {k0 + 1}..{k1} asked for; computed '
                                     f'ahead: {a + 1}..{b} (chunks in order, of the size '
                                     'given)')
                self._waiting[(a, b)] = list(computed)
            parts = self._waiting[(k0, k1)]
            part = parts[j]
            if part is None:
                raise ValueError(f'truth of samples {k0 + 1}..{k1}: read twice by run {j}')
            parts[j] = None
            if all(p is None for p in parts):
                del self._waiting[(k0, k1)]
            return part

    def close(self) -> None:
        """Stop the thread (the chunks not read are dropped)."""
        self._ahead.close()


class MountingView:
    """One run's truth in a :class:`MountedTruth` (what :class:`BatchRun` reads)."""

    def __init__(self, source: MountedTruth, j: int) -> None:
        self._source = source
        self._j = j
        self.config = source.configs[j]

    def increments(self, k0: int, k1: int) -> TruthChunk:
        """:meth:`TruthGenerator.increments` of this run, from the shared computation."""
        return self._source.increments(self._j, k0, k1)


@dataclass(frozen=True)
class Integrated:
    """A chunk the navigator has integrated (:meth:`BatchRun.integrate`), before its outputs."""

    measurements: Measurements
    gimbals: ChunkGimbals
    nav: NavOutput
    records: EpochRecords | None
    """The filter's epoch records of the chunk (None without the filter)."""


class BatchRun:
    """
    A run in progress: call :meth:`advance` until :attr:`done`, or iterate :meth:`chunks`.

    :meth:`advance` is :meth:`measure` then :meth:`navigate`; the two may be called
    separately (and from two threads, each stage from one) as long as every measured chunk
    is navigated in order.

    Parameters
    ----------
    config : RunConfig
    keep_imu : bool, return the measured increments of every sample (for bags of
        ``/imu/data_raw``); costs memory per chunk only.
    truth : SharedTruth of a group of runs with this one's truth, or its view of a
        MountedTruth (default: its own)

    Raises
    ------
    ConfigError
        A shared truth of another scenario, gimbals, mounting or rate.
    """

    def __init__(self, config: RunConfig, *, keep_imu: bool = False,
                 truth: SharedTruth | MountingView | None = None) -> None:
        self.config = config
        self._keep_imu = keep_imu
        if truth is not None and not same_truth(truth.config, config):
            raise ConfigError(f'{config.label or "run"}: the shared truth is of another '
                              'scenario, turntable, mounting or rate')
        self._truth: TruthGenerator | SharedTruth | MountingView = truth if truth is not None \
            else \
            TruthGenerator(config.scenario, config.turntable, config.C_m_p, config.rate_hz)
        self._injector = ImuErrorInjector(config.errors, config.rate_hz, seed=config.seed)
        # The encoders: the group's stream when the runs of a shared truth read the same.
        shared = truth.gimbals(config) if isinstance(truth, SharedTruth) else None
        self._gimbals: GimbalStream | SharedGimbals = shared if shared is not None \
            else GimbalStream(config)
        self._shared_outputs = truth if isinstance(truth, SharedTruth) else None
        alpha0, beta0 = self._gimbals.alpha0, self._gimbals.beta0
        initial = initial_state(config, alpha0, beta0)
        self._filter_nav: FilterNavigator | None = None
        self._height_reference: SimulatedHeightReference | None = None
        if config.nav_filter is None:
            self._nav = Strapdown(initial=initial, rate_hz=config.rate_hz,
                                  calibration=config.calibration,
                                  vertical_channel=config.vertical_channel,
                                  vertical_time_constant_s=config.vertical_time_constant_s)
            if config.vertical_channel == 'damped' and config.height_reference_every > 0:
                self._height_reference = SimulatedHeightReference(
                    config.scenario, config.rate_hz, config.seed,
                    period=config.height_reference_every,
                    sigma=config.height_reference_sigma_m)
        else:
            sc = config.scenario
            lat, lon, h = (float(x) for x in sc.position(0.0))
            self._filter_nav = FilterNavigator(
                settings=config.nav_filter, rate_hz=config.rate_hz, latitude=lat,
                longitude=lon, height=h, calibration=config.calibration,
                aiding_source=SimulatedAiding(sc, config.nav_filter, config.rate_hz,
                                              config.seed),
                initial=initial)
        # The residual sensor errors of the last calibration of the last chunk: the next
        # chunk's records start with it (unchanged through a navigation without fixes).
        self._last_residuals: tuple[Calibration, Array] | None = None
        # The last covariance the filter kept (outputs before the next kept one carry it).
        self._last_P: Array | None = None
        self._k = 0
        self._output_k = 0
        self._measured_k = 0

    @property
    def filter_navigator(self) -> FilterNavigator | None:
        """The filter navigator of a run with ``nav_filter`` (its calibration, its filter)."""
        return self._filter_nav

    @property
    def samples_done(self) -> int:
        """Samples whose outputs are made (the navigation may be a chunk further on)."""
        return self._output_k

    @property
    def done(self) -> bool:
        """True once every sample of the run is integrated."""
        return self._k >= self.config.n_samples

    def advance(self, n: int = DEFAULT_CHUNK) -> OutputChunk:
        """Integrate the next ``n`` samples (fewer at the end) and return their outputs."""
        return self.navigate(self.measure(n))

    @property
    def measured_all(self) -> bool:
        """True once every sample of the run is measured."""
        return self._measured_k >= self.config.n_samples

    def measure(self, n: int = DEFAULT_CHUNK) -> Measurements:
        """The truth and the IMU's readings of the next ``n`` samples (fewer at the end)."""
        cfg = self.config
        k0 = self._measured_k
        k1 = min(k0 + n, cfg.n_samples)
        truth = self._truth.increments(k0, k1)
        dtheta_m, dv_m = self._injector.apply(truth.dtheta_m, truth.dv_m)
        self._measured_k = k1
        return Measurements(k0=k0, k1=k1, dtheta_m=dtheta_m, dv_m=dv_m, alpha=truth.alpha,
                            beta=truth.beta)

    def navigate(self, m: Measurements) -> OutputChunk:
        """Navigate measured samples (the next ones: chunks in order) and return the outputs."""
        return self.outputs(self.integrate(m))

    def integrate(self, m: Measurements) -> Integrated:
        """
        The navigation's part of :meth:`navigate`: the navigator (and filter) over ``m``.

        What is left (:meth:`outputs`: the errors against the truth, the filter track, the
        covariances the outputs carry) needs no state of the navigator, so a thread of its
        own can do it while this one integrates the next chunk.
        """
        if m.k0 != self._k:
            raise ValueError(f'measurements of samples {m.k0 + 1}..{m.k1}: the navigation is '
                             f'at sample {self._k}; chunks must be navigated in order')
        cfg = self.config
        k0, k1 = m.k0, m.k1
        gimbals = self._gimbals.chunk(k0, k1, m.alpha, m.beta)
        records = None
        if self._filter_nav is None:
            reference = (None if self._height_reference is None
                         else self._height_reference.references(k0, k1))
            nav = self._nav.run(m.dtheta_m, m.dv_m, output_every=cfg.output_every,
                                gimbal_rate_change=gimbals.rate_change,
                                height_reference=reference)
        else:
            nav, records = self._filter_advance(m.dtheta_m, m.dv_m, gimbals)
        # Once NaN, always NaN: the state at the end of the chunk tells for every sample
        # before it. Garbage out is a failure, whatever produced it.
        if not self._state_finite() or not (
                np.all(np.isfinite(nav.latitude)) and np.all(np.isfinite(nav.v_n))):
            bad = np.flatnonzero(~np.isfinite(nav.latitude) | ~np.all(np.isfinite(nav.v_n),
                                                                      axis=1))
            when = (f't = {nav.time[bad[0]]:.9g} s' if bad.size
                    else f'between t = {k0 / cfg.rate_hz:.9g} and {k1 / cfg.rate_hz:.9g} s')
            raise NonFiniteError(f'{cfg.label or "run"}: the navigation solution became '
                                 f'non-finite ({when}); the IMU errors or the scenario are '
                                 'beyond what the navigator can integrate')
        self._k = k1
        return Integrated(m, gimbals, nav, records)

    def outputs(self, done: Integrated) -> OutputChunk:
        """The outputs of a chunk :meth:`integrate` has navigated (chunks in order)."""
        cfg = self.config
        m, gimbals, nav = done.measurements, done.gimbals, done.nav
        k0, k1 = m.k0, m.k1
        if k0 != self._output_k:
            raise ValueError(f'outputs of samples {k0 + 1}..{k1} asked for; they are made '
                             f'up to sample {self._output_k} (chunks in order)')
        self._output_k = k1
        dtheta_m, dv_m = m.dtheta_m, m.dv_m
        alpha_enc, beta_enc = gimbals.alpha_enc, gimbals.beta_enc
        tick_alpha_rate, tick_beta_rate = gimbals.tick_rates[:, 0], gimbals.tick_rates[:, 1]
        track = None
        nav_P = nav_P_index = None
        if done.records is not None:
            track = self._filter_track(k0, done.records, alpha_enc, beta_enc)
            nav_P, nav_P_index = self._output_covariances(done.records, nav.sample)
        index = nav.sample - (k0 + 1)
        t = nav.time
        C_m_n = nav.C_m_n  # a property that computes the matrices: once
        nav_C_b_n = vehicle_attitude(C_m_n, alpha_enc[index], beta_enc[index], cfg.C_m_p)
        sc = cfg.scenario
        if self._shared_outputs is not None:
            true_C_b_n, true_lat, true_lon, true_h, true_v, true_w_nb_b = \
                self._shared_outputs.at_outputs(k0, k1, t)
        else:
            true_C_b_n = sc.C_b_n(t)
            true_lat, true_lon, true_h = sc.position(t)
            true_v = sc.velocity_n(t)
            true_w_nb_b = sc.w_nb_b(t)
        gimbal_rate_alpha = tick_alpha_rate[1:][index]
        gimbal_rate_beta = tick_beta_rate[1:][index]
        w_in_n = earth_rate_n(nav.latitude) + transport_rate_n(nav.latitude, nav.height,
                                                                 nav.v_n)
        # The IMU rate is the mean over (t_{k-1}, t_k]; so is the gimbal rate of the tick that
        # starts the interval (profiles change rate on ticks; the one at t_k is the next's).
        nav_w_nb_b = vehicle_rate_b(dtheta_m[index] * cfg.rate_hz, C_m_n, w_in_n,
                                    alpha_enc[index], beta_enc[index],
                                    tick_alpha_rate[:-1][index], tick_beta_rate[:-1][index],
                                    cfg.C_m_p)
        errors = navigation_errors(
            C_b_n_nav=nav_C_b_n, v_n_nav=nav.v_n, latitude_nav=nav.latitude,
            longitude_nav=nav.longitude, C_b_n_true=true_C_b_n, v_n_true=true_v,
            latitude_true=true_lat, longitude_true=true_lon,
        )
        # Joint states of every sample for bags that can be navigated again; the first chunk
        # leads with sample 0 (lead = 1).
        lead = 1 if k0 == 0 else 0
        keep = self._keep_imu
        first = cfg.turntable.state(np.zeros(lead))
        return OutputChunk(
            sample=nav.sample, time=t, nav_C_b_n=nav_C_b_n, nav_v_n=nav.v_n,
            nav_latitude=nav.latitude, nav_longitude=nav.longitude, nav_height=nav.height,
            true_C_b_n=true_C_b_n, true_v_n=true_v, true_latitude=np.asarray(true_lat),
            true_longitude=np.asarray(true_lon), true_height=np.asarray(true_h),
            true_w_nb_b=true_w_nb_b, encoder_alpha=alpha_enc[index],
            encoder_beta=beta_enc[index], gimbal_alpha_rate=gimbal_rate_alpha,
            gimbal_beta_rate=gimbal_rate_beta, nav_w_nb_b=nav_w_nb_b, errors=errors,
            filter_track=track, nav_P=nav_P, nav_P_index=nav_P_index,
            nav_w_im_m=dtheta_m[index] * cfg.rate_hz,
            imu_sample=np.arange(k0 + 1, k1 + 1, dtype=np.int64) if self._keep_imu else None,
            imu_dtheta_m=dtheta_m if self._keep_imu else None,
            imu_dv_m=dv_m if self._keep_imu else None,
            joint_sample=np.arange(k0 + 1 - lead, k1 + 1, dtype=np.int64) if keep else None,
            joint_alpha=np.concatenate([first.alpha, alpha_enc]) if keep else None,
            joint_beta=np.concatenate([first.beta, beta_enc]) if keep else None,
            joint_alpha_rate=tick_alpha_rate[1 - lead:] if keep else None,
            joint_beta_rate=tick_beta_rate[1 - lead:] if keep else None,
        )

    def _state_finite(self) -> bool:
        """The navigator's attitude (and the filter's covariance) are finite numbers."""
        if self._filter_nav is None:
            return bool(np.all(np.isfinite(self._nav.q_m_n)))
        strapdown, kalman = self._filter_nav.strapdown, self._filter_nav.kalman
        return (strapdown is None or bool(np.all(np.isfinite(strapdown.q_m_n)))) and (
            kalman is None or bool(np.all(np.isfinite(kalman.P))))

    def _output_covariances(self, records: EpochRecords, sample: IntArray
                            ) -> tuple[Array, IntArray]:
        """
        The covariances the outputs at ``sample`` carry: the last kept at or before each.

        Returns ``(P, index)``: output ``i`` carries ``P[index[i]]``; the first row of ``P``
        is the one kept before this chunk (zeros before any, which no output uses: the
        first output is the end of the alignment, an epoch that keeps its covariance).
        """
        kept = np.flatnonzero(records.P_index >= 0)
        n = self._filter_nav.layout.size if self._filter_nav is not None else 0
        previous = self._last_P if self._last_P is not None else np.zeros((n, n))
        P = np.concatenate([previous[None], records.P[records.P_index[kept]]])
        # Row j + 1 of P is the j-th kept epoch; 0 (the previous one) before the first.
        index = np.searchsorted(records.sample[kept], sample, side='right').astype(np.int64)
        if kept.size:
            self._last_P = P[-1]
        return P, index

    def _filter_advance(self, dtheta_m: Array, dv_m: Array, gimbals: ChunkGimbals
                        ) -> tuple[NavOutput, EpochRecords]:
        """The filter navigator over one chunk, and its epoch records."""
        cfg = self.config
        nav_filter = self._filter_nav
        assert nav_filter is not None and cfg.nav_filter is not None
        needs_C_m_b = any(a.kind == VELOCITY_B for a in cfg.nav_filter.aiding)
        C_m_b = (C_p_b(gimbals.alpha_enc, gimbals.beta_enc) @ cfg.C_m_p if needs_C_m_b
                 else None)
        nav = nav_filter.run(dtheta_m, dv_m, output_every=cfg.output_every,
                             gimbal_rate_change=gimbals.rate_change, C_m_b=C_m_b)
        return nav, nav_filter.take_records()

    def _filter_track(self, k0: int, records: EpochRecords, alpha_enc: Array,
                      beta_enc: Array) -> FilterTrack:
        """A chunk's filter epochs against the truth."""
        cfg = self.config
        assert self._filter_nav is not None
        sample = records.sample
        t = sample / cfg.rate_hz
        # An epoch at the chunk's start (the fine-alignment start k_c = k0) has its encoder
        # reading in the previous chunk: the chunk's first is used (one sample later).
        index = np.maximum(sample - (k0 + 1), 0)
        true_C_b_n = cfg.scenario.C_b_n(t)
        true_lat, true_lon, _ = cfg.scenario.position(t)
        return track_from_records(
            records, self._filter_nav.layout, rate_hz=cfg.rate_hz,
            true_C_m_n=true_C_b_n @ cfg.turntable.C_p_b(t) @ cfg.C_m_p,
            true_C_b_n=true_C_b_n, true_v_n=cfg.scenario.velocity_n(t),
            true_latitude=true_lat, true_longitude=true_lon,
            C_m_b=C_p_b(alpha_enc[index], beta_enc[index]) @ cfg.C_m_p, errors=cfg.errors,
            residuals=self._residuals(records))

    def _residuals(self, records: EpochRecords) -> Array:
        """
        The residual sensor errors of the records' calibrations (for the filter track).

        A chunk's first calibration is the one the last chunk ended with (the same object),
        whose errors are kept: chunks in order (as the track is made).
        """
        assert self._filter_nav is not None
        layout, errors = self._filter_nav.layout, self.config.errors
        calibrations = records.calibrations
        last = self._last_residuals
        if last is not None and calibrations and calibrations[0] is last[0]:
            residuals = np.concatenate([last[1][None], residual_sensor_errors_of(
                layout, calibrations[1:], errors)])
        else:
            residuals = residual_sensor_errors_of(layout, calibrations, errors)
        if calibrations:
            self._last_residuals = (calibrations[-1], residuals[-1])
        return residuals

    def chunks(self, n: int = DEFAULT_CHUNK, *, threads: bool = False
               ) -> Iterator[OutputChunk]:
        """
        Advance chunk by chunk until done.

        With ``threads`` the truth of the chunk after next and the IMU errors of the next
        chunk are computed in two other threads while this one is navigated (the same bits;
        about twice as fast when a second core is free); with the filter, the navigation
        (:meth:`integrate`) runs in a third while this one makes the outputs.
        """
        if not threads:
            while not self.done:
                yield self.advance(n)
            return

        # Three stages: the truth (in a thread of its own unless it is shared), the IMU
        # errors and the navigation. The truth and the errors together take longer than the
        # navigation: apart, no stage takes more than half of the work, so two cores share
        # it evenly.
        own = self._truth if isinstance(self._truth, TruthGenerator) else None
        ahead = None
        if own is not None:
            ahead = MountedTruth([self.config], chunk=n, k0=self._measured_k)
            self._truth = ahead.view(0)

        def measured() -> Iterator[Measurements]:
            while not self.measured_all:
                yield self.measure(n)

        def integrated() -> Generator[Integrated, None, None]:
            stream = run_ahead(measured(), name='IMU errors', depth=1, nice=AHEAD_NICE)
            try:
                for m in stream:
                    yield self.integrate(m)
            finally:
                # The errors' thread first: it may be waiting for the truth's next chunk.
                stream.close()

        # With the filter, the navigation thread is the run's critical path: the outputs of
        # a chunk (its errors, its filter track) are made here while it integrates the next
        # one. Without, the stages share the cores evenly already, and one thread and a
        # chunk in flight more cost more than they give (rins compare: 1.06 CPU, 400 MiB).
        navigation = (run_ahead(integrated(), name='navigation', depth=1)
                      if self._filter_nav is not None else integrated())
        try:
            for done in navigation:
                yield self.outputs(done)
        finally:
            navigation.close()
            if ahead is not None and own is not None:
                ahead.close()
                self._truth = own


def run_batch(
    config: RunConfig, *, chunk: int = DEFAULT_CHUNK,
    on_chunk: Callable[[OutputChunk], None] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
    keep_imu: bool = False, threads: bool = False,
) -> RunResult:
    """
    Run a whole simulation and collect the error series at the output samples.

    Parameters
    ----------
    config : RunConfig
    chunk : samples per chunk (the result does not depend on it)
    on_chunk : called with every :class:`OutputChunk` (e.g. to write a bag)
    on_progress : called with (samples done, samples total) after every chunk
    keep_imu : pass the measured increments of every sample to ``on_chunk``
    threads : measure the next chunk in another thread while navigating this one (the same
        result; faster when a second core is free)
    """
    start = time.perf_counter()
    run = BatchRun(config, keep_imu=keep_imu)
    collected = _Collected()
    for out in run.chunks(chunk, threads=threads):
        collected.add(out)
        if on_chunk is not None:
            on_chunk(out)
        if on_progress is not None:
            on_progress(run.samples_done, config.n_samples)
    return collected.result(config, run.samples_done, time.perf_counter() - start)


class _Collected:
    """The error series of a run's chunks, as they come."""

    def __init__(self) -> None:
        self.times: list[Array] = []
        # Per series, so that each is joined and its pieces let go before the next: a 72 h
        # run's series (30 MB) are never held twice over.
        self.series: dict[str, list[Array]] = {n: [] for n in _ERROR_SERIES}
        self.tracks: list[FilterTrack] = []

    def add(self, out: OutputChunk) -> None:
        self.times.append(out.time)
        for name, pieces in self.series.items():
            pieces.append(getattr(out.errors, name))
        if out.filter_track is not None:
            self.tracks.append(out.filter_track)

    def result(self, config: RunConfig, samples: int, wall_s: float) -> RunResult:
        def joined(pieces: list[Array]) -> Array:
            whole = np.concatenate(pieces)
            pieces.clear()
            return whole

        errors = ErrorSeries(**{n: joined(self.series[n]) for n in _ERROR_SERIES})
        return RunResult(config=config, time=joined(self.times), errors=errors,
                         samples=samples, wall_s=wall_s,
                         filter_track=concatenate_tracks(self.tracks) if self.tracks else None)


def run_batch_mountings(
    configs: Sequence[RunConfig], *, chunk: int = DEFAULT_CHUNK,
    on_chunk: Sequence[Callable[[OutputChunk], None] | None] | None = None,
    on_progress: Callable[[int, int, int], None] | None = None, keep_imu: bool = False,
) -> list[RunResult]:
    """
    Runs that differ at most in their mounting, side by side in threads on one truth.

    The truth is computed once for all mountings (:class:`MountedTruth`) in a thread; every
    run's IMU errors and its navigation run in threads of their own (the kernels release the
    GIL, so the stages spread over the cores). Each result is bit for bit
    :func:`run_batch` of its configuration.

    Parameters
    ----------
    configs : the runs (:func:`same_truth` but for the mounting, the same duration)
    chunk : samples per chunk (the results do not depend on it)
    on_chunk : per run, called with every :class:`OutputChunk` of it (in this thread)
    on_progress : called with (run index, samples done, samples total) after every chunk
    keep_imu : pass the measured increments of every sample to ``on_chunk``

    Raises
    ------
    ConfigError
        If the runs differ in more than their mounting, or none is given.
    NonFiniteError
        If a run's navigation fails (the first failure, once every run has stopped).
    """
    callbacks = list(on_chunk) if on_chunk is not None else [None] * len(configs)
    if len(callbacks) != len(configs):
        raise ConfigError(f'on_chunk: {len(callbacks)} callbacks for {len(configs)} runs')
    start = time.perf_counter()
    truth = MountedTruth(configs, chunk=chunk)
    runs = [BatchRun(c, keep_imu=keep_imu, truth=truth.view(j)) for j, c in enumerate(configs)]
    collected = [_Collected() for _ in configs]
    streams = [run_ahead(run.chunks(chunk, threads=True), name=f'navigation {j}', depth=1)
               for j, run in enumerate(runs)]
    try:
        for outs in zip(*streams, strict=True):
            for j, out in enumerate(outs):
                collected[j].add(out)
                callback = callbacks[j]
                if callback is not None:
                    callback(out)
                if on_progress is not None:
                    on_progress(j, runs[j].samples_done, configs[j].n_samples)
    finally:
        for stream in streams:
            stream.close()
        truth.close()
    wall_s = time.perf_counter() - start
    return [collected[j].result(c, runs[j].samples_done, wall_s)
            for j, c in enumerate(configs)]


def run_batch_group(configs: Sequence[RunConfig], *, chunk: int = DEFAULT_CHUNK
                    ) -> list[RunResult | Exception]:
    """
    Runs with one truth (:func:`same_truth`; seeds and errors differ), stepped together.

    Each chunk of the truth is computed once and used by every run, so the runs cost their
    errors and navigation only; each result is bit for bit :func:`run_batch` of its
    configuration. A run that fails (:class:`NonFiniteError`) is returned as its error, and
    the others go on. ``wall_s`` of each is the group's wall time over its runs.

    Raises
    ------
    ConfigError
        If the configurations do not share their truth, or none is given.
    """
    collected = [_Collected() for _ in configs]
    runs, failed, wall_s = _step_group(configs, chunk, [c.add for c in collected])
    return [failed[i] if i in failed else collected[i].result(c, runs[i].samples_done, wall_s)
            for i, c in enumerate(configs)]


def _step_group(configs: Sequence[RunConfig], chunk: int,
                take: Sequence[Callable[[OutputChunk], None]]
                ) -> tuple[list[BatchRun], dict[int, Exception], float]:
    """The runs of a group chunk by chunk on one truth; (runs, failures, wall s per run)."""
    if not configs:
        raise ConfigError('run_batch_group: allowed: at least one configuration')
    shared = SharedTruth(configs[0])
    start = time.perf_counter()
    runs = [BatchRun(c, truth=shared) for c in configs]
    failed: dict[int, Exception] = {}
    while True:
        active = [i for i, run in enumerate(runs) if i not in failed and not run.done]
        if not active:
            break
        for i in active:
            try:
                take[i](runs[i].advance(chunk))
            except NonFiniteError as exc:
                failed[i] = exc
    return runs, failed, (time.perf_counter() - start) / len(configs)


@dataclass(frozen=True)
class ReducedResult:
    """
    A run's outcome without its error series: their summary and the samples it kept.

    Attributes
    ----------
    config, samples, wall_s : as :class:`RunResult`
    reduced : ReducedSeries, the summary (bit for bit :attr:`RunResult.summary`), the
        horizontal velocity RMS and the kept samples of the latitude and longitude errors
    """

    config: RunConfig
    reduced: ReducedSeries
    samples: int
    wall_s: float
    filter_track: None = None

    @property
    def summary(self) -> ErrorSummary:
        """The error summary, bit for bit that of the whole series."""
        return self.reduced.summary

    @property
    def horizontal_velocity_rms(self) -> float:
        """m/s, bit for bit :attr:`RunResult.horizontal_velocity_rms`."""
        return self.reduced.horizontal_velocity_rms


def run_batch_group_reduced(configs: Sequence[RunConfig],
                            keep: Callable[[int, float], IntArray], *,
                            chunk: int = DEFAULT_CHUNK) -> list[ReducedResult | Exception]:
    """
    :func:`run_batch_group`, each run's error series reduced as its chunks come.

    A run keeps a few hundred numbers per series instead of every output
    (:class:`~rins_core.error_reduce.ReducedErrors`), so a group's memory does not grow with
    its runs' length; the summaries are bit for bit those of :func:`run_batch`.

    Parameters
    ----------
    configs : the runs (:func:`same_truth`), strapdown runs only (``nav_filter`` None: the
        number of outputs, ``n_samples // output_every``, is known before they start)
    keep : ``keep(outputs, dt)``, the output indices of which to keep the time and the
        latitude and longitude errors (``dt``: between the first two output times)

    Raises
    ------
    ConfigError
        For a run with a filter, or as :func:`run_batch_group`.
    """
    for c in configs:
        if c.nav_filter is not None:
            raise ConfigError(f'{c.label or "run"}: nav_filter: allowed: None (a filter run '
                              'has outputs at its epochs; run_batch_group keeps its series)')
    reducers = [ReducedErrors(c.n_samples // c.output_every, keep) for c in configs]

    def taker(reducer: ReducedErrors) -> Callable[[OutputChunk], None]:
        return lambda out: reducer.add(out.time, out.errors)

    runs, failed, wall_s = _step_group(configs, chunk, [taker(r) for r in reducers])
    return [failed[i] if i in failed else
            ReducedResult(config=c, reduced=reducers[i].result(),
                          samples=runs[i].samples_done, wall_s=wall_s)
            for i, c in enumerate(configs)]
