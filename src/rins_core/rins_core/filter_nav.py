"""
The navigator with its Kalman filter: self-alignment, then navigation that knows its error.

Time line of a run that starts with alignment (``start='align'``), in samples ``k`` of the
IMU from power-on (``t_k = k / rate_hz``; the turntable turns and the ship sways from
``t = 0``):

1. Coarse alignment, ``0 < t <= T_c``: the increments go to
   :class:`~rins_core.coarse_alignment.CoarseAlignment`; no navigation solution yet.
2. Fine alignment, ``T_c < t <= T_a``: the strapdown starts at ``T_c`` from the coarse
   attitude, zero velocity and the known mooring position; at every filter epoch (every
   ``1 / filter_rate_hz``) the filter's time update, then the mooring measurements (zero
   velocity and the known position), the update and the feedback.
3. Navigation, ``t > T_a``: the strapdown goes on from the aligned state and the filter's
   covariance keeps propagating (pure inertial); configured aiding measurements (position
   fix, velocity in ``n``, velocity in ``b``, height with the free vertical channel) are
   applied at their own periods.

The vertical channel (:class:`FilterSettings` ``vertical_channel``): held by default (the
7 navigation states); ``'free'`` integrates it in the strapdown and gives the filter the
``dv_U`` and ``dh`` states (:data:`~rins_core.ins_filter.DV_U`,
:data:`~rins_core.ins_filter.DH`): the mooring's zero velocity then has the Up component and
its known position the height, and a ``height`` aiding measures ``dh``.

Navigation outputs are produced from ``T_a`` on (the state at ``T_a`` itself, after the last
alignment update, is the first), so error figures cover the navigation phase; the
alignment phase is reported through the :class:`EpochRecords` (the state after each epoch's
feedback, the filter's sigma, and its covariance at some epochs): every epoch of the
alignment, then every ``record_every_s`` and every measurement epoch. With
``start='truth'`` there is no
alignment: the strapdown starts from the given state at ``k = 0`` and the filter (if
used) starts from ``P0`` with zero navigation-error variance.

Feedback (closed loop), after every measurement update: the estimated attitude, velocity
and position errors are removed from the strapdown's state
(:meth:`~rins_core.strapdown.Strapdown.correct`: ``C_m_n <- exp([phi x]) C_m_n``,
``v <- v - dv``, ``L <- L - dL``, ``lambda <- lambda - dlambda``; with the free vertical
channel also ``v_U <- v_U - dv_U``, ``h <- h - dh``), and the estimated sensor
errors are added to the strapdown's known-error compensation
(:meth:`~rins_core.strapdown.Strapdown.set_calibration`: with the compensated increment
``inv(M) (measured - b dt) = (I + E) true + e``, the new known errors are ``M <- M (I + E)``,
``b <- b + M e``). The error state is then reset to zero; its covariance stays (the reset
is the identity to first order). Between updates the error state is zero and only the
covariance propagates.

The filter's epochs are the ticks ``k = k_c + j N_f`` (``N_f`` samples per filter
interval). The interval integrals of ``C_m_n`` and of the specific force
(:class:`~rins_core.ins_filter.IntervalSums`) are accumulated inside the strapdown's loop
from its attitude before and after every sample (:meth:`Strapdown.run_with_interval_sums`),
so the transition follows the IMU's turn inside the interval (6 deg a second on the
turntable) instead of the attitudes at its ends. The strapdown runs once over each stretch
between measurement epochs (a whole chunk in pure-inertial navigation), and the covariance is
propagated over the stretch's intervals in one compiled call (split where a covariance is
kept). The fine alignment's epochs, one a second, run in one compiled loop per call
(:mod:`rins_core._fine_alignment`: the same kernels in the same order, bit for bit the
epoch-by-epoch path, which stays for the navigation phase's aiding and for
``vertical_measurement``).

Increments go in with :meth:`FilterNavigator.run` in chunks of any length (one sample for
a live node): every state is carried between calls, so chunking does not change the result.

External measurements (a live node's aiding topics) go in with
:meth:`FilterNavigator.add_measurement`, each with its own value and noise: it is applied at
the first filter epoch at or after its sample that is still to come (a measurement that
arrives after its epoch was processed waits for the next one), in the navigation phase only
(the alignment has its mooring measurements). Several measurements of one kind due at the
same epoch are applied in turn in the same update (independent noises).
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import functools
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._filter_kernels import SUM_F_N, triad_feedback_kernel
from rins_core._fine_alignment import (
    CALIBRATION_WIDTH,
    NOT_FINITE,
    NOT_POSITIVE_DEFINITE,
    fine_epochs_kernel,
)
from rins_core.coarse_alignment import CoarseAlignment
from rins_core.earth import OMEGA_IE, normal_gravity, radii_kernel, radii_of_curvature
from rins_core.imu_model import INSTALLATION_COLUMNS, INSTALLATION_ROWS
from rins_core.ins_filter import (
    ACCEL,
    DH,
    DLAT,
    DLON,
    DV_E,
    DV_N,
    DV_U,
    GYRO,
    PHI,
    VERTICAL_VELOCITY,
    ErrorStateFilter,
    FilterError,
    ProcessNoise,
    StateBlock,
    StateLayout,
    bias_block,
    height_measurement,
    installation_block,
    nonorthogonality_block,
    position_measurement,
    position_noise_diagonal,
    scale_factor_block,
    velocity_b_measurement,
    velocity_n_measurement,
    vertical_velocity_block,
    vertical_velocity_rows,
)
from rins_core.strapdown import (
    NO_HEIGHT_REFERENCE,
    Calibration,
    EpochSums,
    NavOutput,
    NavState,
    Strapdown,
)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

START_MODES = ('truth', 'align')
VERTICAL_CHANNELS = ('held', 'free')
"""The vertical channels the filter navigator allows (:class:`FilterSettings`)."""

PHASE_COARSE = 0
PHASE_FINE = 1
PHASE_NAVIGATION = 2
PHASE_NAMES = {PHASE_COARSE: 'coarse', PHASE_FINE: 'fine', PHASE_NAVIGATION: 'navigation'}

# Measurement kinds: the mooring ones during fine alignment, the aiding ones afterwards.
ZERO_VELOCITY = 'zero_velocity'
MOORING_POSITION = 'mooring_position'
POSITION_FIX = 'position'
VELOCITY_N = 'velocity_n'
VELOCITY_B = 'velocity_b'
HEIGHT = 'height'
ZERO_VERTICAL_VELOCITY = 'zero_vertical_velocity'
AIDING_KINDS = (POSITION_FIX, VELOCITY_N, VELOCITY_B, HEIGHT)
MEASUREMENT_KINDS = (ZERO_VELOCITY, MOORING_POSITION, ZERO_VERTICAL_VELOCITY) + AIDING_KINDS
STATE_FREE_ROWS = (ZERO_VELOCITY, MOORING_POSITION, POSITION_FIX, VELOCITY_N, HEIGHT)
"""The kinds whose rows of ``H`` do not depend on the state (``FilterNavigator._measure``)."""


@dataclass(frozen=True)
class Aiding:
    """
    One aiding measurement of the navigation phase.

    Attributes
    ----------
    kind : 'position' (latitude / longitude fix), 'velocity_n' (E N), 'velocity_b'
        (3 components in the vehicle frame ``b``: a log or DVL), 'height' (a height
        reference; the vertical channel integrated, ``vertical_channel='free'``)
    period_s : float, s, a whole multiple of the filter interval; the measurements fall on
        the epochs ``k_c + j period`` (from the start of the fine alignment; from power-on
        with ``start='truth'``) after the alignment
    sigma : float, m (position, each of North and East; height) or m/s (each component)
    """

    kind: str
    period_s: float
    sigma: float

    def __post_init__(self) -> None:
        if self.kind not in AIDING_KINDS:
            raise FilterError(f'aiding kind {self.kind!r}: allowed: ' + ', '.join(AIDING_KINDS))
        if not (math.isfinite(self.period_s) and self.period_s > 0.0):
            raise FilterError(f'{self.kind} period = {self.period_s!r} s: allowed: > 0')
        if not (math.isfinite(self.sigma) and self.sigma > 0.0):
            raise FilterError(f'{self.kind} sigma = {self.sigma!r}: allowed: > 0')


def _whole(value: float, per_unit: float, what: str) -> int:
    """``value * per_unit`` if it is a whole number >= 1 (within round-off), else FilterError."""
    n = round(value * per_unit)
    if n < 1 or abs(n - value * per_unit) > 1e-6:
        raise FilterError(what)
    return int(n)


@dataclass(frozen=True)
class FilterSchedule:
    """
    The settings' times in samples and filter epochs at one IMU rate.

    Attributes
    ----------
    interval : int, IMU samples per filter interval
    coarse_end, align_end : int, samples ``k_c`` and ``k_a`` (0 for ``start='truth'``)
    aiding_every : dict kind -> int, filter intervals between measurements of each aiding
    covariance_every : int, filter intervals between kept covariances (navigation phase)
    record_every : int, filter intervals between records (navigation phase)
    """

    interval: int
    coarse_end: int
    align_end: int
    aiding_every: dict[str, int]
    covariance_every: int
    record_every: int


@dataclass(frozen=True)
class FilterSettings:
    """
    Everything the filter and the alignment need, SI units.

    Attributes
    ----------
    start : 'truth' or 'align'
    coarse_align_duration_s, align_duration_s : float, s, ends of the coarse and of the whole
        alignment, from power-on (``start='align'`` only)
    filter_rate_hz : float, rate of the filter epochs
    gyro_arw, accel_vrw : (3,) arrays, rad/sqrt(s) and (m/s)/sqrt(s), process noise
    gyro_bias_sigma, accel_bias_sigma : (3,) arrays, rad/s and m/s^2, prior of the biases
    gyro_bias_random_walk, accel_bias_random_walk : (3,) arrays, rad/s/sqrt(s) and
        m/s^2/sqrt(s), 0 for random constants
    scale_factor_states : bool, add the scale-factor blocks of both triads
    gyro_scale_factor_sigma, accel_scale_factor_sigma : float, prior (dimensionless)
    coarse_level_sigma, coarse_heading_sigma : float, rad, attitude prior after coarse
        alignment (about East and North, and about Up)
    initial_velocity_sigma : float, m/s, velocity prior after coarse alignment
    zero_velocity_sigma : float, m/s, noise of the zero-velocity measurement at mooring
    mooring_position_sigma : float, m, noise of the known-position measurement (also the
        position prior after coarse alignment)
    vertical_measurement : bool, also integrate the vertical channel beside the held one and
        measure its velocity against zero at every epoch of the fine alignment, with the
        state of :func:`~rins_core.ins_filter.vertical_velocity_block`: what makes the
        accelerometer scale factors observable (calibration)
    vertical_velocity_sigma : float, m/s, noise of that measurement (the vehicle's vertical
        residual motion, white), also the prior of the vertical velocity state
    aiding : tuple of Aiding, the navigation-phase measurements
    vertical_channel : 'held' (default: the strapdown holds the height, the layout has no
        vertical state and is that of before) or 'free': the strapdown integrates the
        vertical channel and the filter has the ``dv_U`` and ``dh`` states
        (:data:`~rins_core.ins_filter.DV_U`, :data:`~rins_core.ins_filter.DH`); the filter
        damps it with the zero-velocity and mooring-height measurements of the alignment and
        the ``height`` aiding afterwards. ``'damped'`` (the strapdown's fixed-gain loop) is
        refused: it would feed the same height reference back a second time, outside the
        filter's model
    covariance_every_s : float, s, period of the full covariance kept in the records of
        the navigation phase (every epoch during alignment)
    record_every_s : float, s, period of the epoch records of the navigation phase (every
        epoch during alignment, and every measurement epoch); a multiple of the filter
        interval
    """

    start: str = 'align'
    coarse_align_duration_s: float = 120.0
    align_duration_s: float = 1800.0
    filter_rate_hz: float = 1.0
    gyro_arw: Array = field(default_factory=lambda: np.zeros(3))
    accel_vrw: Array = field(default_factory=lambda: np.zeros(3))
    gyro_bias_sigma: Array = field(default_factory=lambda: np.zeros(3))
    accel_bias_sigma: Array = field(default_factory=lambda: np.zeros(3))
    gyro_bias_random_walk: Array = field(default_factory=lambda: np.zeros(3))
    accel_bias_random_walk: Array = field(default_factory=lambda: np.zeros(3))
    scale_factor_states: bool = False
    gyro_scale_factor_sigma: float = 0.0
    accel_scale_factor_sigma: float = 0.0
    installation_states: bool = False
    gyro_installation_sigma: float = 0.0
    accel_installation_sigma: float = 0.0
    coarse_level_sigma: float = 0.0
    coarse_heading_sigma: float = 0.0
    initial_velocity_sigma: float = 0.1
    zero_velocity_sigma: float = 0.01
    mooring_position_sigma: float = 1.0
    vertical_measurement: bool = False
    vertical_velocity_sigma: float = 0.01
    aiding: tuple[Aiding, ...] = ()
    vertical_channel: str = 'held'
    covariance_every_s: float = 60.0
    record_every_s: float = 10.0

    def __post_init__(self) -> None:
        if self.start not in START_MODES:
            raise FilterError(f'start = {self.start!r}: allowed: ' + ', '.join(START_MODES))
        if self.vertical_channel not in VERTICAL_CHANNELS:
            raise FilterError(f'vertical_channel = {self.vertical_channel!r}: allowed with the '
                              'Kalman filter: ' + ', '.join(VERTICAL_CHANNELS) + ' (damped: the '
                              'filter damps the free channel with the height measurements)')
        if self.vertical_channel == 'free' and self.vertical_measurement:
            raise FilterError("vertical_measurement = True: allowed only with vertical_channel "
                              "'held' (with 'free' the filter's dv_U state replaces it)")
        if self.vertical_channel == 'held' and any(a.kind == HEIGHT for a in self.aiding):
            raise FilterError("height aiding: allowed only with vertical_channel 'free' (the "
                              'held channel has no height error state)')
        for key in ('gyro_arw', 'accel_vrw', 'gyro_bias_sigma', 'accel_bias_sigma',
                    'gyro_bias_random_walk', 'accel_bias_random_walk'):
            value = np.array(getattr(self, key), dtype=np.float64).reshape(-1)
            if value.size == 1:
                value = np.full(3, value[0])
            if value.shape != (3,) or not np.all(np.isfinite(value)) or np.any(value < 0.0):
                raise FilterError(f'{key} = {getattr(self, key)!r}: allowed: 1 or 3 finite '
                                  'numbers >= 0')
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        for key in ('filter_rate_hz', 'zero_velocity_sigma', 'mooring_position_sigma',
                    'covariance_every_s', 'record_every_s', 'vertical_velocity_sigma'):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0.0):
                raise FilterError(f'{key} = {value!r}: allowed: > 0')
        for key in ('gyro_scale_factor_sigma', 'accel_scale_factor_sigma',
                    'gyro_installation_sigma', 'accel_installation_sigma', 'coarse_level_sigma',
                    'coarse_heading_sigma', 'initial_velocity_sigma'):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0.0):
                raise FilterError(f'{key} = {value!r}: allowed: >= 0')
        if self.start == 'align':
            coarse = self.coarse_align_duration_s
            if not (math.isfinite(coarse) and coarse > 0.0):
                raise FilterError(f'coarse_align_duration_s = {coarse!r}: allowed: > 0')
            if not self.align_duration_s >= coarse:
                raise FilterError(f'align_duration_s = {self.align_duration_s!r}: allowed: '
                                  f'>= coarse_align_duration_s ({coarse:g} s)')

    def schedule(self, rate_hz: float) -> FilterSchedule:
        """
        The times in samples at ``rate_hz``.

        Raises
        ------
        FilterError
            Naming the parameter that is not a whole number of filter intervals (or the
            filter interval not a whole number of IMU samples).
        """
        interval = _whole(rate_hz, 1.0 / self.filter_rate_hz,
                          f'filter_rate_hz = {self.filter_rate_hz!r}: allowed: the IMU rate '
                          f'({rate_hz:g} Hz) divided by a whole number')
        interval_s = interval / rate_hz

        def epochs(value: float, name: str) -> int:
            return _whole(value, 1.0 / interval_s,
                          f'{name} = {value!r} s: allowed: a whole number of filter intervals '
                          f'({interval_s:g} s)')

        if self.start == 'align':
            coarse = epochs(self.coarse_align_duration_s, 'coarse_align_duration_s') * interval
            align = epochs(self.align_duration_s, 'align_duration_s') * interval
        else:
            coarse = align = 0
        every = {a.kind: epochs(a.period_s, f'aiding_{a.kind}_period_s') for a in self.aiding}
        covariance = epochs(self.covariance_every_s, 'covariance_every_s')
        record = epochs(self.record_every_s, 'record_every_s')
        if covariance % record:
            raise FilterError(f'covariance_every_s = {self.covariance_every_s!r}: allowed: a '
                              f'multiple of record_every_s ({self.record_every_s:g} s)')
        return FilterSchedule(interval=interval, coarse_end=coarse, align_end=align,
                              aiding_every=every, covariance_every=covariance,
                              record_every=record)

    def layout(self) -> StateLayout:
        """The state layout these settings ask for."""
        blocks: list[StateBlock] = [
            bias_block(GYRO, self.gyro_bias_sigma, self.gyro_bias_random_walk),
            bias_block(ACCEL, self.accel_bias_sigma, self.accel_bias_random_walk),
        ]
        if self.scale_factor_states:
            blocks += [scale_factor_block(GYRO, self.gyro_scale_factor_sigma),
                       scale_factor_block(ACCEL, self.accel_scale_factor_sigma)]
        if self.installation_states:
            # The accelerometers define m up to their non-orthogonality: a rotation of both
            # triads together is not observable from velocity and position measurements.
            blocks += [installation_block(GYRO, self.gyro_installation_sigma),
                       nonorthogonality_block(ACCEL, self.accel_installation_sigma)]
        if self.vertical_measurement:
            blocks.append(vertical_velocity_block(
                self.vertical_velocity_sigma, float(np.sqrt(np.mean(self.accel_vrw**2)))))
        return StateLayout(blocks, vertical=self.vertical_channel == 'free')


AidingSource = Callable[[str, int], Array]
"""``source(kind, k)``: the measured value of ``kind`` at sample ``k`` (after its interval):
``[latitude, longitude]`` (rad) for the positions, ``[v_E, v_N]`` (m/s) for the n-frame
velocities (zero velocity included) and ``v_b`` (3,) for ``velocity_b``; with the vertical
channel integrated the zero velocity is ``[v_E, v_N, v_U]``, the mooring position
``[latitude, longitude, height]`` (m) and ``height`` ``[h]`` (m)."""


@dataclass(frozen=True)
class EpochRecords:
    """
    The filter at its epochs (after each epoch's measurement update and feedback).

    All arrays have one row per epoch (``E``); ``P`` is kept at some epochs only.

    Attributes
    ----------
    sample : (E,) int, ``k``
    phase : (E,) int, PHASE_FINE or PHASE_NAVIGATION
    q_m_n : (E, 4) array, strapdown attitude
    v_n : (E, 2) array, m/s, E N
    latitude, longitude : (E,) arrays, rad
    sigma : (E, n) array, ``sqrt(diag P)``
    P_index : (E,) int, row of ``P`` kept at the epoch, -1 for none
    P : (K, n, n) array, the kept covariances: every epoch of the fine alignment, every
        measurement epoch and every ``covariance_every_s`` of the navigation
    calibration_index : (E,) int, index into ``calibrations``
    calibrations : tuple of Calibration, the strapdown's known IMU errors (the filter's
        estimates fed back so far included)
    measurements : tuple of (sample, kind, nis), every measurement applied, with its
        normalised innovation squared
    """

    sample: IntArray
    phase: IntArray
    q_m_n: Array
    v_n: Array
    latitude: Array
    longitude: Array
    sigma: Array
    P_index: IntArray
    P: Array
    calibration_index: IntArray
    calibrations: tuple[Calibration, ...]
    measurements: tuple[tuple[int, str, float], ...]

    def __len__(self) -> int:
        return int(self.sample.shape[0])


class _RecordBuffer:
    """Epoch rows collected between :meth:`FilterNavigator.take_records` calls."""

    def __init__(self, n_states: int) -> None:
        self.n = n_states
        self.parts: list[dict[str, NDArray[Any]]] = []
        self.P: list[Array] = []
        self.calibrations: list[Calibration] = []
        self.measurements: list[tuple[int, str, float]] = []

    def calibration_index(self, calibration: Calibration) -> int:
        if not self.calibrations or self.calibrations[-1] is not calibration:
            self.calibrations.append(calibration)
        return len(self.calibrations) - 1

    def add(self, **rows: NDArray[Any]) -> None:
        if len(rows['sample']):
            self.parts.append(rows)

    def last(self) -> dict[str, NDArray[Any]]:
        return self.parts[-1]

    def take(self) -> EpochRecords:
        keys = ('sample', 'phase', 'q_m_n', 'v_n', 'latitude', 'longitude', 'sigma',
                'P_index', 'calibration_index')
        if self.parts:
            cat = {k: np.concatenate([p[k] for p in self.parts]) for k in keys}
        else:
            cat = {'sample': np.zeros(0, dtype=np.int64), 'phase': np.zeros(0, dtype=np.int64),
                   'q_m_n': np.zeros((0, 4)), 'v_n': np.zeros((0, 2)),
                   'latitude': np.zeros(0), 'longitude': np.zeros(0),
                   'sigma': np.zeros((0, self.n)), 'P_index': np.zeros(0, dtype=np.int64),
                   'calibration_index': np.zeros(0, dtype=np.int64)}
        records = EpochRecords(
            **cat, P=np.array(self.P).reshape(len(self.P), self.n, self.n),
            calibrations=tuple(self.calibrations), measurements=tuple(self.measurements))
        current = self.calibrations[-1] if self.calibrations else None
        self.parts, self.P, self.measurements = [], [], []
        self.calibrations = [current] if current is not None else []
        return records


class FilterNavigator:
    """
    Alignment, strapdown and error-state Kalman filter, fed with increments in chunks.

    Parameters
    ----------
    settings : FilterSettings
    rate_hz : float, IMU sample rate
    latitude, longitude, height : float, rad and m, the known (mooring) position
    calibration : Calibration or None, known IMU errors at start
    aiding_source : AidingSource, the measured values (the batch runner simulates them
        from the truth; a live node takes them from its topics)
    initial : NavState or None, the start state for ``start='truth'``
    """

    def __init__(
        self, *, settings: FilterSettings, rate_hz: float, latitude: float, longitude: float,
        height: float, calibration: Calibration | None, aiding_source: AidingSource,
        initial: NavState | None = None,
    ) -> None:
        self.settings = settings
        self._rate_hz = float(rate_hz)
        self._dt = 1.0 / self._rate_hz
        self._position = (float(latitude), float(longitude), float(height))
        self._calibration = calibration if calibration is not None else Calibration()
        self._source = aiding_source
        self.layout = settings.layout()
        self._noise = ProcessNoise(gyro_arw=np.asarray(settings.gyro_arw),
                                   accel_vrw=np.asarray(settings.accel_vrw))
        schedule = settings.schedule(self._rate_hz)
        self._interval = schedule.interval
        self._aiding_every = schedule.aiding_every
        self._aiding_sigma = {a.kind: a.sigma for a in settings.aiding}
        self._cov_every = schedule.covariance_every
        self._record_every = schedule.record_every
        self._k_coarse = schedule.coarse_end
        self._k_align = schedule.align_end
        self._k = 0
        self._records = _RecordBuffer(self.layout.size)
        self._coarse: CoarseAlignment | None = None
        self._nav: Strapdown | None = None
        self._filter: ErrorStateFilter | None = None
        self._full_sums = self.layout.needs_full_sums
        self._vertical = self.layout.vertical
        # The vertical channel integrated beside the held one (vertical_measurement): its
        # velocity and G, the sum of vertical_velocity_rows (1 at the vertical velocity state).
        self._v_up = 0.0
        self._G = np.zeros(self.layout.size)
        if settings.vertical_measurement:
            self._G[self.layout.index(VERTICAL_VELOCITY)] = 1.0
        self._external: list[tuple[int, str, Array, Array]] = []
        """Queued external measurements: (epoch sample, kind, value, sigma), by epoch."""
        self._rows_cache: dict[tuple[str, ...], Array] = {}
        """H of each set of measurement kinds that does not depend on the state."""
        self._stops_cache: dict[tuple[str, ...], IntArray] = {}
        """The end row of each measurement's block, per set of kinds."""
        self._sigma_cache: dict[str, Array] = {}
        """The configured noise sigma of each simulated measurement kind."""
        self._fine_compiled = not settings.vertical_measurement
        """Fine-alignment epochs in one compiled loop (:mod:`rins_core._fine_alignment`);
        the integrated vertical velocity of ``vertical_measurement`` is not in it."""
        if settings.start == 'align':
            self._coarse = CoarseAlignment(latitude=latitude, height=height, rate_hz=rate_hz,
                                           calibration=calibration)
            self._phase = PHASE_COARSE
        else:
            if initial is None:
                raise FilterError("start = 'truth' needs the initial state")
            self._start_navigation(initial, np.zeros(self.layout.nav_size))
            self._phase = PHASE_NAVIGATION

    # ------------------------------------------------------------------ properties

    @property
    def sample(self) -> int:
        """Samples processed so far."""
        return self._k

    @property
    def phase(self) -> int:
        """PHASE_COARSE, PHASE_FINE or PHASE_NAVIGATION."""
        return self._phase

    @property
    def align_end_sample(self) -> int:
        """``k_a``: the sample at which navigation outputs begin."""
        return self._k_align

    @property
    def coarse_end_sample(self) -> int:
        """``k_c``: the end of coarse alignment."""
        return self._k_coarse

    @property
    def interval_samples(self) -> int:
        """IMU samples per filter interval."""
        return self._interval

    @property
    def calibration(self) -> Calibration:
        """The known IMU errors the strapdown removes (the filter's estimates included)."""
        return self._calibration

    @property
    def strapdown(self) -> Strapdown | None:
        """The strapdown (None during coarse alignment)."""
        return self._nav

    @property
    def kalman(self) -> ErrorStateFilter | None:
        """The error-state filter (None during coarse alignment)."""
        return self._filter

    def add_measurement(self, kind: str, sample: int, value: ArrayLike,
                        sigma: ArrayLike) -> int | None:
        """
        Queue an external measurement taken at sample ``sample`` (module docstring).

        Parameters
        ----------
        kind : 'position', 'velocity_n', 'velocity_b' or 'height' (the vertical channel
            integrated only)
        sample : int, the sample (from power-on) the measurement is valid at
        value : as :data:`AidingSource` gives it: ``[latitude, longitude]`` (rad), ``[v_E,
            v_N]`` (m/s), ``v_b`` (3,) (m/s) or ``[h]`` (m)
        sigma : its noise per component: ``[north, east]`` (m), ``[east, north]`` (m/s),
            ``b`` x y z (m/s) or ``[h]`` (m)

        Returns
        -------
        int or None, the epoch (sample) it will be applied at; None when it falls in the
        alignment (not used)
        """
        if kind not in AIDING_KINDS:
            raise FilterError(f'measurement {kind!r}: allowed: ' + ', '.join(AIDING_KINDS))
        if kind == HEIGHT and not self._vertical:
            raise FilterError("measurement 'height': allowed only with vertical_channel 'free'")
        size = 3 if kind == VELOCITY_B else 1 if kind == HEIGHT else 2
        v = np.asarray(value, dtype=np.float64).reshape(-1)
        sd = np.asarray(sigma, dtype=np.float64).reshape(-1)
        if v.shape != (size,) or sd.shape != (size,) or not np.all(np.isfinite(v)) or not (
                np.all(np.isfinite(sd)) and np.all(sd > 0.0)):
            raise FilterError(f'{kind} measurement {v.tolist()} sigma {sd.tolist()}: allowed: '
                              f'{size} finite values, {size} sigmas > 0')
        # The first epoch at or after the sample and after the current one.
        j = max(-(-(int(sample) - self._k_coarse) // self._interval),
                (self._k - self._k_coarse) // self._interval + 1)
        epoch = self._k_coarse + j * self._interval
        if epoch <= self._k_align:
            return None
        self._external.append((epoch, kind, v, sd))
        self._external.sort(key=lambda m: m[0])
        return epoch

    def take_records(self) -> EpochRecords:
        """The epoch records since the last call (then forgotten here)."""
        return self._records.take()

    # ------------------------------------------------------------------ set-up

    def _start_navigation(self, initial: NavState, nav_sigma: Array) -> None:
        if self._vertical:
            self._nav = Strapdown(initial=initial, rate_hz=self._rate_hz,
                                  calibration=self._calibration, vertical_channel='free')
        else:
            self._nav = Strapdown(initial=initial, rate_hz=self._rate_hz,
                                  calibration=self._calibration)
        sigma = np.zeros(self.layout.size)
        sigma[:self.layout.nav_size] = nav_sigma
        for block in self.layout.blocks:
            sigma[self.layout.index(block.name)] = block.sigma
        self._filter = ErrorStateFilter(self.layout, np.diag(sigma**2))

    def _start_fine(self) -> None:
        assert self._coarse is not None
        lat, lon, h = self._position
        s = self.settings
        R_M, R_N = radii_kernel(lat)
        pos = s.mooring_position_sigma
        nav_sigma = np.array([
            s.coarse_level_sigma, s.coarse_level_sigma, s.coarse_heading_sigma,
            s.initial_velocity_sigma, s.initial_velocity_sigma,
            pos / (R_M + h), pos / ((R_N + h) * math.cos(lat))])
        if self._vertical:
            # v_U starts at zero as the horizontal velocity, h at the known mooring height.
            nav_sigma = np.concatenate([nav_sigma, [s.initial_velocity_sigma, pos]])
        self._start_navigation(NavState(C_m_n=self._coarse.solve(), v_n=np.zeros(3),
                                        latitude=lat, longitude=lon, height=h), nav_sigma)
        self._coarse = None
        self._phase = PHASE_FINE if self._k < self._k_align else PHASE_NAVIGATION
        self._record_now(keep_P=True)

    # ------------------------------------------------------------------ processing

    def run(
        self, dtheta_m: ArrayLike, dv_m: ArrayLike, *, output_every: int = 1,
        gimbal_rate_change: ArrayLike | None = None,
        C_m_b: ArrayLike | None = None,
    ) -> NavOutput:
        """
        Process the next ``N`` samples; return the navigation outputs among them.

        Parameters
        ----------
        dtheta_m, dv_m : (N, 3) arrays, measured increments (rad, m/s) in ``m``
        output_every : int, output the state after samples ``k`` (from power-on) with
            ``k % output_every == 0`` and ``k >= k_a``; at a measurement epoch, the state
            after its feedback
        gimbal_rate_change : (N, 3) array or None, as :meth:`Strapdown.run`
        C_m_b : (N, 3, 3) array or None, IMU to vehicle at each sample end (encoders);
            needed only for ``velocity_b`` aiding

        Returns
        -------
        NavOutput with the absolute sample indices and times (from power-on)
        """
        dtheta = np.ascontiguousarray(dtheta_m, dtype=np.float64)
        dv = np.ascontiguousarray(dv_m, dtype=np.float64)
        n = dtheta.shape[0]
        if dtheta.shape != (n, 3) or dv.shape != (n, 3):
            raise FilterError(f'dtheta_m {dtheta.shape} and dv_m {dv.shape}: expected (N, 3) '
                              'each')
        steps = (np.zeros((n, 3)) if gimbal_rate_change is None
                 else np.ascontiguousarray(gimbal_rate_change, dtype=np.float64))
        C_mb = None if C_m_b is None else np.asarray(C_m_b, dtype=np.float64)
        pieces: list[_Output] = []
        i = 0
        while i < n:
            if self._phase == PHASE_COARSE:
                assert self._coarse is not None
                take = min(n - i, self._k_coarse - self._k)
                self._coarse.add(dtheta[i:i + take], dv[i:i + take])
                self._k += take
                i += take
                if self._k == self._k_coarse:
                    self._start_fine()
                    if self._k >= self._k_align and self._k % output_every == 0:
                        pieces.append(self._current_output())
                continue
            if self._phase == PHASE_FINE and self._fine_compiled:
                done = self._fine_epochs(dtheta[i:], dv[i:], steps[i:])
                if done:
                    i += done
                    # The output at the alignment's end is the state after its feedback.
                    if self._k >= self._k_align and self._k % output_every == 0:
                        pieces.append(self._current_output())
                    continue
            stop = self._next_measurement_epoch()
            take = n - i if stop is None else min(n - i, stop - self._k)
            pieces.append(self._segment(dtheta[i:i + take], dv[i:i + take],
                                        steps[i:i + take], output_every,
                                        ends_at_measurement=self._k + take == stop))
            i += take
            if self._k == stop:
                self._measurement_epoch(None if C_mb is None else C_mb[i - 1])
                if self._k >= self._k_align and self._k % output_every == 0:
                    # The output at a measurement epoch is the state after its feedback.
                    last = pieces[-1]
                    if len(last.sample) and last.sample[-1] == self._k:
                        pieces[-1] = last.without_last()
                    pieces.append(self._current_output())
        return _collect(pieces, self._rate_hz, None if self._vertical else self._position[2])

    def _next_measurement_epoch(self) -> int | None:
        """The next sample with measurements due (None: none before the end of time)."""
        epoch = (self._k - self._k_coarse) // self._interval + 1
        if self._phase == PHASE_FINE:
            return self._k_coarse + epoch * self._interval
        external = self._external[0][0] if self._external else None
        if not self._aiding_every:
            return external
        nxt = min(-(-epoch // every) * every for every in self._aiding_every.values())
        periodic = self._k_coarse + nxt * self._interval
        return periodic if external is None else min(periodic, external)

    def _current_output(self) -> '_Output':
        assert self._nav is not None
        nav = self._nav
        return _Output(np.array([self._k], dtype=np.int64), nav.q_m_n[None, :],
                       nav.v_n[None, :], np.array([nav.latitude]), np.array([nav.longitude]),
                       np.array([nav.height]))

    def _fine_epochs(self, dtheta: Array, dv: Array, steps: Array) -> int:
        """
        The fine alignment's epochs that end in these samples, in one compiled call.

        The same steps and numbers as :meth:`_segment` and :meth:`_measurement_epoch` epoch
        by epoch (:mod:`rins_core._fine_alignment`); returns the samples used (0: no epoch
        ends in them).
        """
        assert self._nav is not None and self._filter is not None
        interval = self._interval
        last_end = min(self._k + dtheta.shape[0], self._k_align)
        first = (self._k - self._k_coarse) // interval
        count = (last_end - self._k_coarse) // interval - first
        if count <= 0:
            return 0
        ends = self._k_coarse + interval * (first + 1 + np.arange(count))
        # The checks of the strapdown's own calls, on the samples the epochs use.
        span = int(ends[-1]) - self._k
        dtheta, dv, _, steps = self._nav.checked_inputs(dtheta[:span], dv[:span], 1,
                                                        steps[:span])
        values = np.array([np.concatenate([self._source(ZERO_VELOCITY, int(k)),
                                           self._source(MOORING_POSITION, int(k))])
                           for k in ends.tolist()])
        H, stops = self._mooring_rows()
        M, Q_acc, grouped, triad, term_i, term_j, random_walk = \
            self._filter.propagation_arguments()
        (state, gyro_matrix, gyro_bias_increment, accel_matrix, accel_bias_increment, dt,
         coning, sums_acc, sums_scratch, vertical_mode, vertical_gains) = \
            self._nav.kernel_arguments()
        terms, term_stops = _packed_triad_terms(self.layout)
        calibration = _calibration_rows(self._calibration)
        error_matrices = np.array(self._calibration.error_matrices())
        n = self.layout.size
        out_sample = np.empty(count, dtype=np.int64)
        out_state = np.empty((count, 8))
        out_sigma = np.empty((count, n))
        out_P = np.empty((count, n, n))
        out_calibration = np.empty((count, 2, CALIBRATION_WIDTH))
        out_changed = np.zeros(count, dtype=np.bool_)
        out_nis = np.empty((count, stops.shape[0]))
        done, status = fine_epochs_kernel(
            count, interval, math.nan if self._vertical else self._position[2],
            interval * self._dt, state, gyro_matrix, gyro_bias_increment, accel_matrix,
            accel_bias_increment, dt, dtheta, dv, steps, coning, self._full_sums, sums_acc,
            sums_scratch, vertical_mode, vertical_gains, NO_HEIGHT_REFERENCE, self._filter.P,
            M, Q_acc, self._filter.x, grouped, triad, term_i, term_j, random_walk,
            self._noise.gyro_arw, self._noise.accel_vrw, values,
            self._configured_sigma(ZERO_VELOCITY), self._configured_sigma(MOORING_POSITION),
            H, stops, terms, term_stops, calibration, error_matrices, out_sample, out_state,
            out_sigma, out_P, out_calibration, out_changed, out_nis)
        used = int(ends[done - 1]) - self._k if done else 0
        self._k += used
        assert np.array_equal(out_sample[:done] + self._k_coarse, ends[:done])
        if done:
            self._record_fine_epochs(ends[:done], out_state[:done], out_sigma[:done],
                                     out_P[:done], out_calibration[:done], out_changed[:done],
                                     out_nis[:done])
        if status == NOT_POSITIVE_DEFINITE:
            raise FilterError('update: the innovation covariance H P H^T + R is not positive '
                              f'definite at sample {int(ends[done])}: P or R is broken')
        if status == NOT_FINITE:
            raise FilterError(f'feedback: the sensor error estimates are not finite at sample '
                              f'{int(ends[done])} (x = {self._filter.x.tolist()}): the '
                              'filter has diverged')
        if self._k >= self._k_align:
            self._phase = PHASE_NAVIGATION
        return used

    def _record_fine_epochs(self, sample: IntArray, state: Array, sigma: Array, P: Array,
                            calibration: Array, changed: NDArray[np.bool_],
                            nis: Array) -> None:
        """
        The records of the compiled loop's epochs, as the epoch-by-epoch path leaves them.

        Each epoch's row and ``P`` after its feedback, the known errors it made, and the
        NIS of its two measurements.
        """
        assert self._nav is not None
        indices = np.empty(sample.shape[0], dtype=np.int64)
        for e in range(sample.shape[0]):
            if changed[e]:
                self._calibration = _calibration_of_rows(calibration[e])
            indices[e] = self._records.calibration_index(self._calibration)
        first = len(self._records.P)
        self._records.P.extend(P)
        self._records.add(
            sample=sample, phase=np.full(sample.shape[0], PHASE_FINE, dtype=np.int64),
            q_m_n=state[:, 0:4], v_n=state[:, 4:6], latitude=state[:, 6],
            longitude=state[:, 7], sigma=sigma,
            P_index=first + np.arange(sample.shape[0], dtype=np.int64),
            calibration_index=indices)
        self._records.measurements.extend(
            (int(k), kind, value) for k, row in zip(sample.tolist(), nis.tolist(), strict=True)
            for kind, value in zip((ZERO_VELOCITY, MOORING_POSITION), row, strict=True))
        if changed.any():
            # The same numbers the loop put there, with the calibration they come from. Its
            # condition is checked here, as at every feedback: the loop stops after an epoch
            # that needs the check (CHECK_CONDITION), so none runs on before it.
            self._nav.set_calibration(self._calibration)

    def _mooring_rows(self) -> tuple[Array, IntArray]:
        """``H`` of the fine alignment's measurements and the end of each one's block."""
        key = (ZERO_VELOCITY, MOORING_POSITION)
        blocks = [self._state_free_rows(kind) for kind in key]
        H = self._rows_cache.get(key)
        if H is None:
            H = np.concatenate(blocks)
            H.setflags(write=False)
            self._rows_cache[key] = H
        stops = self._stops_cache.get(key)
        if stops is None:
            stops = np.cumsum([len(b) for b in blocks], dtype=np.int64)
            self._stops_cache[key] = stops
        return H, stops

    def _state_free_rows(self, kind: str) -> Array:
        """The rows of ``H`` of a measurement kind that does not depend on the state."""
        n = self.layout.size
        if kind in (ZERO_VELOCITY, VELOCITY_N):
            # The integrated channel: the moored ship's vertical velocity is zero too.
            return velocity_n_measurement(n, vertical=self._vertical and kind == ZERO_VELOCITY)
        if kind == MOORING_POSITION and self._vertical:
            # The known mooring height too.
            return np.concatenate([position_measurement(n), height_measurement(n)])
        if kind in (MOORING_POSITION, POSITION_FIX):
            return position_measurement(n)
        assert kind == HEIGHT
        return height_measurement(n)

    def _segment(self, dtheta: Array, dv: Array, steps: Array, output_every: int, *,
                 ends_at_measurement: bool) -> '_Output':
        """
        Strapdown over the samples, with the interval sums; the covariance time updates.

        The strapdown runs over all of them in one call and accumulates the interval sums
        inside its loop (:meth:`Strapdown.run_with_interval_sums`); the covariance is then
        propagated over every interval that ended (in one compiled call between kept
        covariances).
        """
        assert self._nav is not None and self._filter is not None
        n = dtheta.shape[0]
        # The strapdown counts from its own start k_c; k counts from power-on. Its outputs
        # fall on the multiples of output_every when k_c is one (as by default), else every
        # sample is output and the multiples picked.
        aligned = self._k_coarse % output_every == 0
        out, epochs = self._nav.run_with_interval_sums(
            dtheta, dv, interval=self._interval, full=self._full_sums,
            output_every=output_every if aligned else 1, gimbal_rate_change=steps)
        if len(epochs):
            self._time_updates(epochs, ends_at_measurement)
            if self.settings.vertical_measurement:
                self._integrate_vertical(epochs)
        self._k += n
        k_abs = out.sample + self._k_coarse
        keep = (k_abs >= self._k_align) & (k_abs % output_every == 0)
        return _Output(k_abs[keep], out.q_m_n[keep], out.v_n[keep], out.latitude[keep],
                       out.longitude[keep], out.height[keep])

    @property
    def _filter_height(self) -> float:
        """The height of the slow terms of the time update: held, or the integrated one now."""
        assert self._nav is not None
        return self._nav.height if self._vertical else self._position[2]

    def _time_updates(self, epochs: EpochSums, ends_at_measurement: bool) -> None:
        """Propagate ``P`` over the intervals of ``epochs``; record them."""
        assert self._filter is not None
        T = self._interval * self._dt
        k = epochs.sample + self._k_coarse
        E = k.shape[0]
        epoch = (k - self._k_coarse) // self._interval
        fine = k <= self._k_align
        keep = fine | (epoch % self._cov_every == 0)
        # Records: every epoch of the alignment, the navigation's every record_every-th, and
        # a measurement epoch (restated after its feedback). P is brought up to date there
        # only (grouped time updates), and kept at some.
        rec = fine | (epoch % self._record_every == 0)
        rec[-1] |= ends_at_measurement
        # One compiled call; it hands back P after each epoch that keeps it.
        sigma, kept = self._filter.time_update_keeping(
            epochs.sums, duration=T, latitude=epochs.latitude, v_e=epochs.v_n[:, 0],
            v_north=epochs.v_n[:, 1], height=self._filter_height, noise=self._noise,
            apply=rec, keep=keep)
        first = len(self._records.P)
        self._records.P.extend(kept)
        cal = self._records.calibration_index(self._calibration)
        P_index = np.full(E, -1, dtype=np.int64)
        P_index[keep] = first + np.arange(kept.shape[0])
        phase = np.where(fine, PHASE_FINE, PHASE_NAVIGATION)
        self._records.add(
            sample=k[rec].astype(np.int64), phase=phase[rec].astype(np.int64),
            q_m_n=epochs.q_m_n[rec], v_n=epochs.v_n[rec], latitude=epochs.latitude[rec],
            longitude=epochs.longitude[rec], sigma=sigma[rec],
            P_index=P_index[rec], calibration_index=np.full(int(rec.sum()), cal,
                                                            dtype=np.int64))

    def _measurement_epoch(self, C_m_b: Array | None) -> None:
        """Measurements due now, the update, the feedback; the epoch's record restated."""
        assert self._nav is not None and self._filter is not None
        due = self._due()
        if due:
            nis = self._measure(due, C_m_b)
            self._records.measurements.extend((self._k, kind, value) for (kind, _, _), value
                                              in zip(due, nis, strict=True))
            self._feedback()
        # The epoch's row (written by its time update) now holds the state after feedback.
        last = self._records.last()
        assert last['sample'][-1] == self._k
        nav = self._nav
        last['q_m_n'][-1] = nav.q_m_n
        last['v_n'][-1] = nav.v_n[:2]
        last['latitude'][-1] = nav.latitude
        last['longitude'][-1] = nav.longitude
        last['sigma'][-1] = self._filter.sigma
        last['calibration_index'][-1] = self._records.calibration_index(self._calibration)
        if last['P_index'][-1] < 0:
            last['P_index'][-1] = len(self._records.P)
            self._records.P.append(self._filter.P.copy())
        else:
            self._records.P[int(last['P_index'][-1])] = self._filter.P.copy()
        if self._phase == PHASE_FINE and self._k >= self._k_align:
            self._phase = PHASE_NAVIGATION

    def _record_now(self, *, keep_P: bool) -> None:
        """A record of the current state (the start of the fine alignment)."""
        assert self._nav is not None and self._filter is not None
        s = self._nav.state
        P_index = -1
        if keep_P:
            P_index = len(self._records.P)
            self._records.P.append(self._filter.P.copy())
        self._records.add(
            sample=np.array([self._k], dtype=np.int64),
            phase=np.array([self._phase], dtype=np.int64), q_m_n=self._nav.q_m_n[None, :],
            v_n=s.v_n[None, :2].copy(), latitude=np.array([s.latitude]),
            longitude=np.array([s.longitude]), sigma=self._filter.sigma[None, :],
            P_index=np.array([P_index], dtype=np.int64),
            calibration_index=np.array([self._records.calibration_index(self._calibration)],
                                       dtype=np.int64))

    def _due(self) -> list['_Due']:
        """The measurements due now: (kind, value, sigma), None for the simulated ones."""
        epoch = (self._k - self._k_coarse) // self._interval
        if self._phase == PHASE_FINE:
            fine: list[_Due] = [(ZERO_VELOCITY, None, None), (MOORING_POSITION, None, None)]
            if self.settings.vertical_measurement:
                fine.append((ZERO_VERTICAL_VELOCITY, None, None))
            return fine
        due: list[_Due] = [(kind, None, None) for kind in AIDING_KINDS
                           if kind in self._aiding_every
                           and epoch % self._aiding_every[kind] == 0]
        while self._external and self._external[0][0] == self._k:
            _, kind, value, sigma = self._external.pop(0)
            due.append((kind, value, sigma))
        return due

    def _measure(self, due: Sequence['_Due'], C_m_b: Array | None) -> list[float]:
        """
        One update with every measurement due (their noises are independent).

        The simulated ones take their value from the aiding source and their noise from the
        settings, the external ones bring both.

        Returns each measurement's normalised innovation squared (of its own block).
        """
        assert self._filter is not None and self._nav is not None
        n = self.layout.size
        nav = self._nav
        v_n = nav.v_n
        lat, lon, h = nav.latitude, nav.longitude, self._filter_height
        vertical = self._vertical
        residuals: list[Array] = []
        rows: list[Array] = []
        noises: list[Array] = []
        # H of the measurements due is the same at every epoch (all of the fine alignment)
        # unless one depends on the state: made once per set of kinds.
        key = tuple(kind for kind, _, _ in due)
        H = self._rows_cache.get(key)
        build = H is None
        for kind, given, given_sigma in due:
            value = (np.asarray(self._source(kind, self._k), dtype=np.float64) if given is None
                     else given)
            sigma = given_sigma if given_sigma is not None else self._configured_sigma(kind)
            if build and kind in STATE_FREE_ROWS:
                rows.append(self._state_free_rows(kind))
            if kind == ZERO_VELOCITY and vertical:
                # The integrated channel: the moored ship's vertical velocity is zero too.
                residuals.append(v_n - value)
                noises.append(sigma**2)
            elif kind in (ZERO_VELOCITY, VELOCITY_N):
                residuals.append(v_n[:2] - value)
                noises.append(sigma[:2]**2)
            elif kind == MOORING_POSITION and vertical:
                # The known mooring height too, with the mooring position's sigma.
                residuals.append(np.array([lat - value[0], lon - value[1], h - value[2]]))
                noises.append(np.concatenate([
                    position_noise_diagonal(float(sigma[0]), float(sigma[1]), latitude=lat,
                                            height=h), sigma[2:3]**2]))
            elif kind in (MOORING_POSITION, POSITION_FIX):
                residuals.append(np.array([lat - value[0], lon - value[1]]))
                noises.append(position_noise_diagonal(float(sigma[0]), float(sigma[1]),
                                                      latitude=lat, height=h))
            elif kind == HEIGHT:
                residuals.append(np.array([h - value[0]]))
                noises.append(sigma[:1]**2)
            elif kind == ZERO_VERTICAL_VELOCITY:
                residuals.append(np.array([self._v_up - value[0]]))
                if build:
                    rows.append(self._G[None, :].copy())
                noises.append(sigma[:1]**2)
            else:
                if C_m_b is None:
                    raise FilterError('velocity_b aiding needs C_m_b (the encoder attitude)')
                C_b_n = nav.state.C_m_n @ C_m_b.T
                residuals.append(C_b_n.T @ v_n - value)
                if build:
                    rows.append(velocity_b_measurement(n, C_b_n, v_n, vertical=vertical))
                noises.append(sigma**2)
        if build:
            H = np.concatenate(rows)
            if not {VELOCITY_B, ZERO_VERTICAL_VELOCITY} & set(key):
                H.setflags(write=False)
                self._rows_cache[key] = H
        assert H is not None
        # Each measurement is a block of its own (their noises are independent); the
        # blocks' ends follow from the kinds, as H.
        stops = self._stops_cache.get(key)
        if stops is None:
            stops = np.cumsum([len(r) for r in residuals], dtype=np.int64)
            self._stops_cache[key] = stops
        result = self._filter.update(np.concatenate(residuals), H,
                                     np.diag(np.concatenate(noises)), block_stops=stops)
        nis: list[float] = result.block_nis.tolist()
        return nis

    def _configured_sigma(self, kind: str) -> Array:
        """The noise sigma per component the settings give a simulated measurement."""
        sigma = self._sigma_cache.get(kind)
        if sigma is None:
            if kind == ZERO_VELOCITY:
                sigma = np.full(3, self.settings.zero_velocity_sigma)
            elif kind == HEIGHT:
                sigma = np.full(1, self._aiding_sigma[kind])
            elif kind == MOORING_POSITION:
                sigma = np.full(3, self.settings.mooring_position_sigma)
            elif kind == ZERO_VERTICAL_VELOCITY:
                sigma = np.full(1, self.settings.vertical_velocity_sigma)
            else:
                sigma = np.full(3, self._aiding_sigma[kind])
            sigma.setflags(write=False)
            self._sigma_cache[kind] = sigma
        return sigma

    def _integrate_vertical(self, epochs: EpochSums) -> None:
        """
        The vertical channel over the intervals of ``epochs`` that end in the fine alignment.

        Its acceleration ``f_U - g + a_cor_U`` (specific force from the interval sums, normal
        gravity and Coriolis ``-(2 w_ie + w_en) x v`` at the navigation state, slow terms)
        integrated into the vertical velocity, and the intervals' rows into ``G``.
        """
        k = epochs.sample + self._k_coarse
        fine = k <= self._k_align
        if not np.any(fine):
            return
        sums = epochs.sums[fine]
        T = self._interval * self._dt
        h = self._position[2]
        lat = epochs.latitude[fine]
        v_e, v_north = epochs.v_n[fine, 0], epochs.v_n[fine, 1]
        R_M, R_N = radii_of_curvature(lat)
        coriolis_up = v_north**2 / (R_M + h) + (2.0 * OMEGA_IE * np.cos(lat)
                                               + v_e / (R_N + h)) * v_e
        f_up = sums[:, SUM_F_N + 2]
        self._v_up += float(np.sum(f_up + (coriolis_up - normal_gravity(lat, h)) * T))
        self._G += np.sum(vertical_velocity_rows(self.layout, sums), axis=0)

    def _feedback(self) -> None:
        """Remove the estimated errors from the strapdown, then zero the error state."""
        assert self._filter is not None and self._nav is not None
        x = self._filter.x
        if self.settings.vertical_measurement:
            # The vertical velocity as if the new known errors had been removed all along.
            self._v_up -= float(self._G @ x)
        if self._vertical:
            # v_U <- v_U - dv_U, h <- h - dh (Strapdown.correct, the integrated channel).
            self._nav.correct(attitude_error_n=x[PHI],
                              velocity_error_n=np.array([x[DV_E], x[DV_N], x[DV_U]]),
                              latitude_error=float(x[DLAT]), longitude_error=float(x[DLON]),
                              height_error=float(x[DH]))
        else:
            self._nav.correct(attitude_error_n=x[PHI],
                              velocity_error_n=np.array([x[DV_E], x[DV_N], 0.0]),
                              latitude_error=float(x[DLAT]), longitude_error=float(x[DLON]))
        if x[self.layout.nav_size:].any():
            self._calibration = _fed_back(self._calibration, self.layout, x)
            self._nav.set_calibration(self._calibration)
        self._filter.reset()


_Due = tuple[str, Array | None, Array | None]
"""A measurement due at an epoch: kind, value and sigma (None: simulated, configured)."""


@dataclass(frozen=True)
class _Output:
    sample: IntArray
    q_m_n: Array
    v_n: Array
    latitude: Array
    longitude: Array
    height: Array

    def without_last(self) -> '_Output':
        return _Output(self.sample[:-1], self.q_m_n[:-1], self.v_n[:-1], self.latitude[:-1],
                       self.longitude[:-1], self.height[:-1])


def _collect(pieces: Sequence[_Output], rate_hz: float, height: float | None) -> NavOutput:
    """The pieces as one output; ``height`` the held one (None: the integrated heights)."""
    if pieces:
        sample = np.concatenate([p.sample for p in pieces])
        q = np.concatenate([p.q_m_n for p in pieces])
        v = np.concatenate([p.v_n for p in pieces])
        lat = np.concatenate([p.latitude for p in pieces])
        lon = np.concatenate([p.longitude for p in pieces])
        h = np.concatenate([p.height for p in pieces])
    else:
        sample = np.zeros(0, dtype=np.int64)
        q, v = np.zeros((0, 4)), np.zeros((0, 3))
        lat, lon, h = np.zeros(0), np.zeros(0), np.zeros(0)
    return NavOutput(sample=sample, time=sample / rate_hz, q_m_n=q, v_n=v, latitude=lat,
                     longitude=lon, height=h if height is None else np.full(sample.shape[0],
                                                                           height))


@dataclass(frozen=True)
class _TriadTerms:
    """Where a layout's sensor-error states enter one triad's ``E`` and ``e`` (see below)."""

    bias_state: IntArray
    bias_axis: IntArray
    matrix_state: IntArray
    matrix_row: IntArray
    matrix_column: IntArray


@functools.lru_cache(maxsize=16)
def _triad_terms(layout: StateLayout, triad: str) -> _TriadTerms:
    """The pairs ``(i, j)`` of the triad's states, flattened in state order."""
    bias: list[tuple[int, int]] = []
    matrix: list[tuple[int, int, int]] = []
    for block in layout.blocks:
        if block.triad != triad:
            continue
        first = layout.index(block.name).start
        for s, term in enumerate(block.terms, start=first):
            for i, j in term:
                if j is None:
                    bias.append((s, i))
                else:
                    matrix.append((s, i, j))

    def column(rows: Sequence[tuple[int, ...]], c: int) -> IntArray:
        return np.array([r[c] for r in rows], dtype=np.int64)

    return _TriadTerms(column(bias, 0), column(bias, 1), column(matrix, 0), column(matrix, 1),
                       column(matrix, 2))


def _fed_back(calibration: Calibration, layout: StateLayout, x: Array) -> Calibration:
    """The known errors with the filter's sensor-error estimates ``x`` added (see above)."""
    values: dict[str, Array] = {}
    for triad, M in zip((GYRO, ACCEL), calibration.error_matrices(), strict=True):
        terms = _triad_terms(layout, triad)
        bias, scale_factor, installation = np.empty(3), np.empty(3), np.empty(6)
        if not triad_feedback_kernel(
                x, terms.bias_state, terms.bias_axis, terms.matrix_state, terms.matrix_row,
                terms.matrix_column, M, getattr(calibration, f'{triad}_bias'),
                getattr(calibration, f'{triad}_scale_factor'),
                getattr(calibration, f'{triad}_installation'), INSTALLATION_ROWS,
                INSTALLATION_COLUMNS, bias, scale_factor, installation):
            raise FilterError(f'feedback: the {triad} error estimates are not finite (x = '
                              f'{x.tolist()}): the filter has diverged')
        values[f'{triad}_bias'] = bias
        values[f'{triad}_scale_factor'] = scale_factor
        values[f'{triad}_installation'] = installation
    return Calibration.of_checked(**values)


@functools.lru_cache(maxsize=16)
def _packed_triad_terms(layout: StateLayout) -> tuple[IntArray, IntArray]:
    """
    The layout's feedback terms for :func:`rins_core._fine_alignment.fine_epochs_kernel`.

    Columns: the gyro's bias terms (state, axis), its matrix terms (state, row, column),
    then the accelerometers' likewise; and where each of those groups starts, and the end.
    """
    columns: list[tuple[int, int, int]] = []
    stops = [0]
    for triad in (GYRO, ACCEL):
        terms = _triad_terms(layout, triad)
        columns += [(int(s), int(a), 0) for s, a in zip(terms.bias_state, terms.bias_axis,
                                                        strict=True)]
        stops.append(len(columns))
        columns += [(int(s), int(r), int(c)) for s, r, c in zip(
            terms.matrix_state, terms.matrix_row, terms.matrix_column, strict=True)]
        stops.append(len(columns))
    packed = np.array(columns, dtype=np.int64).reshape(-1, 3).T.copy()
    packed.setflags(write=False)
    ends = np.array(stops, dtype=np.int64)
    ends.setflags(write=False)
    return packed, ends


def _calibration_rows(calibration: Calibration) -> Array:
    """The known errors as the compiled loop holds them: per triad bias, scale, installation."""
    return np.array([np.concatenate([getattr(calibration, f'{triad}_bias'),
                                     getattr(calibration, f'{triad}_scale_factor'),
                                     getattr(calibration, f'{triad}_installation')])
                     for triad in (GYRO, ACCEL)])


def _calibration_of_rows(rows: Array) -> Calibration:
    """The calibration of :func:`_calibration_rows`'s layout (values checked by the loop)."""
    return Calibration.of_checked(
        gyro_bias=rows[0, 0:3].copy(), gyro_scale_factor=rows[0, 3:6].copy(),
        gyro_installation=rows[0, 6:12].copy(), accel_bias=rows[1, 0:3].copy(),
        accel_scale_factor=rows[1, 3:6].copy(), accel_installation=rows[1, 6:12].copy())
