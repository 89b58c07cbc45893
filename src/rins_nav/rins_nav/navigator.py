"""
The navigation step shared by the nav node and ``rins nav``: pairing, checks, strapdown.

No rclpy node here: messages are reduced to numbers at the edges (``rins_ros.ros_conversions``)
and fed in with :meth:`Navigator.add_imu` and :meth:`Navigator.add_joint_state`; the live
node and the offline tool then call :meth:`Navigator.step` and publish or write what comes
out, so both run exactly this code.

Pairing is by exact stamp (integer ns). The first joint state, at ``t_0``, fixes the start
(the true state there, :func:`rins_core.compensation.initial_state_from_truth`) and the
second the sample period. IMU sample ``k`` (stamp ``t_0 + k * period``, the interval
``(t_{k-1}, t_k]``) is integrated once it and the joint state at ``t_k`` are in:

- increments ``dtheta_m = w * dt``, ``dv_m = a * dt`` with ``dt`` the exact period (the
  IMU messages carry the interval means);
- the gimbal rate step from :class:`~rins_core.compensation.GimbalRateSteps` fed with
  the joint state at ``t_{k-1}``, the interval start;
- at the output samples (``k % output_every == 0``, as the batch runner) the vehicle
  attitude from the encoder angles at ``t_k`` and the vehicle rate from the IMU rate and
  the gimbal rates at ``t_k``, exactly as :meth:`rins_core.batch.BatchRun.advance`.

With the Kalman filter (``start: align``, or ``start: truth`` with ``filter_enabled``) the
strapdown is :class:`rins_core.filter_nav.FilterNavigator`'s, fed the same increments,
gimbal rate steps and encoder attitudes as a batch run, so the solution is the batch one:
with ``start: align`` it begins with the coarse and fine alignment from the first joint
state (power-on) and yields solutions from the end of the alignment on; the output samples
before it are listed (:meth:`Navigator.take_waiting`) so that the node can say "no fix
yet". Its mooring measurements (zero velocity, the known position) and any periodic
aiding of the parameters are simulated from the scenario as the batch run does
(:class:`rins_core.aiding.SimulatedAiding`, seeded with ``measurement_seed``). The filter
keeps the covariance of every epoch here (the batch run only every ``record_every_s``: the
same state, P to round-off), and each solution carries the covariance of the last epoch at
or before it, in the frames of the messages (:func:`rins_core.nav_covariance.ros_covariances`).

A gap, a duplicate or an out-of-order stamp on either stream, an IMU sample without its
joint state, or a message with a non-finite value, is reported as a :class:`StreamIssue`
naming the stamps, never repaired: a duplicate or out-of-order message is dropped (the
sample it repeats is in already), and a gap, an unpaired or a non-finite sample halts the
navigation, since the increments of the missing interval are lost and every later state
would be wrong. The samples before it are integrated first, however the input is batched
(one message at a time in the node, a thousand in ``rins nav``), so both halt at the same
sample.
"""

from collections.abc import Mapping
import copy
from dataclasses import dataclass, replace
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core.aiding import SimulatedAiding, SimulatedHeightReference
from rins_core.compensation import (
    GimbalRateSteps,
    initial_state_from_truth,
    vehicle_attitude,
    vehicle_imu_b,
    vehicle_rate_b,
)
from rins_core.config import (
    calibration_from_params,
    check_vertical_channel,
    filter_settings_from_params,
    mounting_from_params,
)
from rins_core.earth import earth_rate_n, transport_rate_n
from rins_core.filter_nav import (
    AIDING_KINDS,
    HEIGHT,
    PHASE_NAMES,
    PHASE_NAVIGATION,
    FilterNavigator,
    FilterSettings,
)
from rins_core.ins_filter import ACCEL, GYRO, FilterError
from rins_core.nav_covariance import ros_covariances
from rins_core.nav_errors import navigation_errors
from rins_core.params import ConfigError
from rins_core.rep103 import odometry_arrays
from rins_core.strapdown import DEFAULT_VERTICAL_TIME_CONSTANT_S, Calibration, Strapdown
from rins_core.trajectory import Scenario, scenario_from_params
from rins_core.turntable import C_p_b
from rins_core.units import ARCSEC, DEG, DEG_PER_H, MICRO_G
from rins_ros.topics import IMU_RAW, JOINT_STATES

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
_Issue = tuple[str, str, tuple[int, ...], str]
"""A stream issue not yet reported: kind, topic, stamps, text."""

NS_PER_S = 1_000_000_000
IMU_TOPIC = IMU_RAW.resolve()
"""The IMU stream, as named in stream issues."""
JOINT_TOPIC = JOINT_STATES.resolve()
"""The joint-state stream, as named in stream issues."""

# Issue kinds; the halting ones end the navigation.
GAP = 'gap'
DUPLICATE = 'duplicate'
OUT_OF_ORDER = 'out_of_order'
UNPAIRED = 'unpaired'
BEFORE_START = 'before_start'
BAD_RATE = 'bad_rate'
NON_FINITE = 'non_finite'
HALTING = frozenset({GAP, UNPAIRED, BAD_RATE, NON_FINITE})


@dataclass(frozen=True)
class StreamIssue:
    """
    One problem of the input streams.

    Attributes
    ----------
    kind : one of gap, duplicate, out_of_order, unpaired, before_start, bad_rate,
        non_finite
    topic : the stream it was found on
    stamps_ns : the stamps involved (ns)
    text : human description naming the stamps
    """

    kind: str
    topic: str
    stamps_ns: tuple[int, ...]
    text: str

    @property
    def halts(self) -> bool:
        """True when the navigation stops because of it."""
        return self.kind in HALTING


@dataclass(frozen=True)
class NavSolution:
    """
    The vehicle solution at ``M`` output samples (all arrays length ``M``).

    Attributes
    ----------
    sample : sample index ``k``
    stamp_ns : int ns, ``t_0 + k * period``
    latitude, longitude : rad
    height : m
    C_b_n : (M, 3, 3), vehicle attitude from the encoder angles at ``t_k``
    v_n : (M, 3) m/s, E N U
    w_nb_b : (M, 3) rad/s, vehicle rate (mean over the interval ending at ``t_k``)
    output : (M,) bool, the samples at the output rate (all of them unless the navigator
        returns every sample)
    w_ib_b, f_b : (M, 3) rad/s and m/s^2, what an IMU fixed to the vehicle would read over
        the interval (interval means), for ``imu/data``
    C_m_b : (M, 3, 3), the IMU's axes in the vehicle frame (encoder angles at ``t_k``)
    pose_covariance, twist_covariance : (M, 6, 6), of ``/nav/odometry`` (odom ENU; base_link)
    fix_covariance : (M, 3, 3), m^2, ENU, of ``/nav/fix``; the three NaN without a filter
        and at samples off the output rate
    P : (M, n, n), the filter's covariance they come from (``n = 0`` without a filter)
    P_sample : (M,) int, the filter epoch of ``P`` (-1 without a filter)
    """

    sample: IntArray
    stamp_ns: IntArray
    latitude: Array
    longitude: Array
    height: Array
    C_b_n: Array
    v_n: Array
    w_nb_b: Array
    output: NDArray[np.bool_]
    w_ib_b: Array
    f_b: Array
    C_m_b: Array
    pose_covariance: Array
    twist_covariance: Array
    fix_covariance: Array
    P: Array
    P_sample: IntArray

    def outputs(self) -> 'NavSolution':
        """Only the samples at the output rate."""
        keep = self.output
        return NavSolution(**{name: getattr(self, name)[keep]
                              for name in self.__dataclass_fields__})

    def __len__(self) -> int:
        return int(self.sample.shape[0])


def output_every_of(rate_hz: float, output_rate_hz: float) -> int | None:
    """The decimation ``rate_hz / output_rate_hz`` if it is a whole number, else None."""
    every = round(rate_hz / output_rate_hz)
    if every < 1 or abs(every * output_rate_hz - rate_hz) > 1e-9 * rate_hz:
        return None
    return int(every)


class Navigator:
    """
    Pair IMU samples with joint states by stamp and navigate them.

    Parameters
    ----------
    scenario : Scenario, the vehicle truth; its state at the first joint state starts the
        navigation
    C_m_p : (3, 3) array, IMU mounting
    calibration : Calibration or None, the known IMU errors to remove
    output_rate_hz : float, rate of the solutions (a whole fraction of the IMU rate)
    every_sample : bool, return the solution of every sample (flagged ``output`` at the
        output rate), e.g. for ``imu/data`` at the IMU rate
    filter_settings : FilterSettings or None, the Kalman filter (and the alignment with
        ``start='align'``); None: the plain strapdown from the truth
    measurement_seed : int, seed of the simulated mooring and periodic aiding measurements
    held_height_sigma, held_vertical_velocity_sigma : m and m/s, published for the held
        vertical channel
    vertical_channel : 'held', 'free' or 'damped', the plain strapdown's vertical channel
    vertical_time_constant_s : float, s, the damped loop's time constant
    height_reference_period_s, height_reference_sigma : s and m, the simulated height
        references of the damped channel (truth plus white noise from ``measurement_seed``,
        as a batch run simulates them); period 0: none (the ``aiding/height`` topic may
        give them: :meth:`add_height_reference`)
    """

    def __init__(self, *, scenario: Scenario, C_m_p: ArrayLike,
                 calibration: Calibration | None, output_rate_hz: float,
                 every_sample: bool = False, filter_settings: FilterSettings | None = None,
                 measurement_seed: int = 1, held_height_sigma: float = 1.0,
                 held_vertical_velocity_sigma: float = 0.01, vertical_channel: str = 'held',
                 vertical_time_constant_s: float = DEFAULT_VERTICAL_TIME_CONSTANT_S,
                 height_reference_period_s: float = 0.0,
                 height_reference_sigma: float = 1.0) -> None:
        if filter_settings is not None and vertical_channel != filter_settings.vertical_channel:
            raise ConfigError(f'vertical_channel = {vertical_channel!r}: allowed: that of the '
                              f'Kalman filter ({filter_settings.vertical_channel!r})')
        self._vertical = (str(vertical_channel), float(vertical_time_constant_s))
        self._height_period = (float(height_reference_period_s),
                               float(height_reference_sigma))
        self._simulated_height: SimulatedHeightReference | None = None
        self._height_references: dict[int, float] = {}
        """Height references from the topic, by the sample they are applied at."""
        self.height_references_received = 0
        """Height references given to :meth:`add_height_reference`."""
        self._every_sample = every_sample
        self._settings = filter_settings
        self._measurement_seed = int(measurement_seed)
        self._held_sigma = (float(held_height_sigma), float(held_vertical_velocity_sigma))
        self._n_states = 0 if filter_settings is None else filter_settings.layout().size
        self._filter: FilterNavigator | None = None
        self._last_P = np.full((self._n_states, self._n_states), np.nan)
        self._last_P_sample = -1
        self._waiting: list[int] = []
        self._scenario = scenario
        self._C_m_p = np.array(C_m_p, dtype=np.float64)
        self._calibration = calibration
        self._output_rate_hz = float(output_rate_hz)
        self._imu: dict[int, tuple[list[float], list[float]]] = {}
        self._joints: dict[int, tuple[float, float, float, float]] = {}
        self._last_stamp: dict[str, int | None] = {IMU_TOPIC: None, JOINT_TOPIC: None}
        self._t0: int | None = None
        self._period_ns: int | None = None
        self._every = 1
        self._nav: Strapdown | FilterNavigator | None = None
        self._rate_hz = 0.0
        self._rate_steps: GimbalRateSteps | None = None
        self._origin: tuple[float, float, float] | None = None
        self._next_k = 1
        self._issues: list[StreamIssue] = []
        self._non_finite: dict[int, str] = {}
        """Stamps of messages with a non-finite value, and their topic: the navigation halts
        there."""
        self.halted = False
        self.messages = 0
        """Messages fed (either stream), dropped ones included."""
        self.dropped = 0
        """Messages dropped: duplicates, out of order, or after a halt."""
        self.aiding_received = 0
        """Aiding measurements given to :meth:`add_aiding`."""
        self.aiding_queued = 0
        """Those the filter will use (the rest came before the navigation phase)."""
        self.aiding_applied = 0
        """Aiding measurements applied so far (the configured periodic ones included)."""

    @property
    def samples(self) -> int:
        """IMU samples integrated so far."""
        return self._next_k - 1

    @property
    def period_ns(self) -> int | None:
        """The sample period (ns), once two joint states are in."""
        return self._period_ns

    @property
    def done_ns(self) -> int | None:
        """Stamp of the last sample integrated (``t_0`` before the first; None before it)."""
        return self._stamp(self.samples)

    @property
    def origin(self) -> tuple[float, float, float] | None:
        """(latitude rad, longitude rad, height m) of the start: the ``odom`` origin."""
        return self._origin

    @property
    def has_filter(self) -> bool:
        """True when the navigator runs the Kalman filter (aiding topics are used)."""
        return self._settings is not None

    @property
    def filter(self) -> FilterNavigator | None:
        """The filter navigator (None without a filter, or before the sample rate is known)."""
        return self._filter

    @property
    def aligned(self) -> bool:
        """True once solutions are produced (always without ``start: align``)."""
        return self._filter is None or self._filter.phase == PHASE_NAVIGATION

    def take_waiting(self) -> list[int]:
        """The stamps (ns) of the output samples aligned through since the last call."""
        waiting, self._waiting = self._waiting, []
        return waiting

    def filter_status(self) -> dict[str, object]:
        """
        For ``/diagnostics``: the alignment phase and the estimated biases with their sigma.

        The biases are the strapdown's known ones (the calibration given plus the filter's
        estimates fed back), gyro in deg/h and accelerometer in micro-g, x y z of ``m``; the
        sigma from the covariance of the last filter epoch. Empty without a filter.
        """
        settings = self._settings
        if settings is None:
            return {}
        nav = self._filter
        if nav is None:
            return {'phase': PHASE_NAMES[0] if settings.start == 'align' else
                    PHASE_NAMES[PHASE_NAVIGATION]}
        status: dict[str, object] = {'phase': PHASE_NAMES[nav.phase],
                                     'align_end_s': nav.align_end_sample / self._rate_hz,
                                     'aiding_received': self.aiding_received,
                                     'aiding_applied': self.aiding_applied}
        if nav.kalman is None:
            return status
        sigma = np.sqrt(np.diagonal(self._last_P))
        for triad, unit, scale in ((GYRO, 'deg_per_h', DEG_PER_H), (ACCEL, 'ug', MICRO_G)):
            bias = np.asarray(getattr(nav.calibration, f'{triad}_bias')) / scale
            status[f'{triad}_bias_{unit}'] = [float(b) for b in bias]
            block = nav.layout.index(f'{triad}_bias')
            status[f'{triad}_bias_sigma_{unit}'] = [float(x) / scale for x in sigma[block]]
        return status

    def add_aiding(self, kind: str, stamp_ns: int, value: ArrayLike,
                   sigma: ArrayLike) -> int | None:
        """
        An aiding measurement from a topic for the filter (``FilterNavigator.add_measurement``).

        Parameters
        ----------
        kind : 'position', 'velocity_n', 'velocity_b' or 'height' (the free channel)
        stamp_ns : int, when it was valid; it is applied at the first filter epoch at or
            after it that is still to come
        value, sigma : as :meth:`FilterNavigator.add_measurement` (SI, ``b`` for
            ``velocity_b``)

        Returns
        -------
        The stamp (ns) of the epoch it will be applied at, or None when it is not used
        (no filter, no sample rate yet, halted, or during the alignment).
        """
        self.aiding_received += 1
        nav = self._filter
        if nav is None or self.halted or self._t0 is None or self._period_ns is None:
            return None
        sample = -(-(int(stamp_ns) - self._t0) // self._period_ns)
        epoch = nav.add_measurement(kind, sample, value, sigma)
        if epoch is None:
            return None
        self.aiding_queued += 1
        return self._t0 + epoch * self._period_ns

    def add_height_reference(self, stamp_ns: int, height: float,
                             sigma: float | None = None) -> int | None:
        """
        A height reference (m above the ellipsoid, noise ``sigma`` m) from a topic.

        For the damped channel it is given to the strapdown with the first sample at or
        after ``stamp_ns`` that is still to come, and the loop compares the height with it
        from the sample after that on (:meth:`rins_core.strapdown.Strapdown.run`; ``sigma``
        unused). With the filter and the free channel it is the filter's ``height``
        measurement at the first filter epoch at or after it still to come
        (:meth:`add_aiding`).

        Returns
        -------
        The stamp (ns) of the sample or epoch it goes with, or None when it is not used
        (neither damped nor the filter's free channel, no sample rate yet, halted, or
        during the alignment).
        """
        if self._settings is not None and self._settings.vertical_channel == 'free':
            if sigma is None or not (np.isfinite(sigma) and sigma > 0.0) \
                    or not np.isfinite(height):
                raise ValueError(f'height reference at {stamp_ns} ns: {height!r} m, sigma '
                                 f'{sigma!r} m: allowed: finite, sigma > 0 (the filter weighs '
                                 'the measurement with it)')
            self.height_references_received += 1
            return self.add_aiding(HEIGHT, stamp_ns, [height], [float(sigma)])
        self.height_references_received += 1
        if (self._vertical[0] != 'damped' or self.halted or self._t0 is None
                or self._period_ns is None or not isinstance(self._nav, Strapdown)):
            return None
        if not np.isfinite(height):
            raise ValueError(f'height reference at {stamp_ns} ns: {height!r}: allowed: finite')
        sample = max(-(-(int(stamp_ns) - self._t0) // self._period_ns), self._next_k)
        self._height_references[sample] = float(height)
        return self._t0 + sample * self._period_ns

    def _height_reference_rows(self, k0: int, n: int) -> NDArray[np.float64] | None:
        """The height references of samples ``k0 .. k0 + n - 1`` for the strapdown."""
        if self._vertical[0] != 'damped':
            return None
        rows = (self._simulated_height.references(k0 - 1, k0 + n - 1)
                if self._simulated_height is not None else np.full(n, np.nan))
        for k, h in self._height_references.items():
            if k0 <= k < k0 + n:
                rows[k - k0] = h  # the topic's wins over a simulated one at its sample
        return rows

    def take_issues(self) -> list[StreamIssue]:
        """The issues found since the last call."""
        issues, self._issues = self._issues, []
        return issues

    def _report(self, kind: str, topic: str, stamps: tuple[int, ...], text: str) -> None:
        self._issues.append(StreamIssue(kind, topic, stamps, text))
        if kind in HALTING and not self.halted:
            self.halted = True
            self._issues.append(StreamIssue(
                kind, topic, stamps,
                f'navigation halted after sample {self.samples} '
                f'(stamp {self._stamp(self.samples)} ns): the lost interval cannot be '
                'recovered'))
            self._imu.clear()
            self._joints.clear()

    def _stamp(self, k: int) -> int | None:
        if self._t0 is None or self._period_ns is None:
            return self._t0 if k == 0 else None
        return self._t0 + k * self._period_ns

    def _accept(self, topic: str, stamp_ns: int) -> bool:
        """Per-stream order checks; False for a message to drop."""
        self.messages += 1
        if self.halted:
            self.dropped += 1
            return False
        last = self._last_stamp[topic]
        if last is not None and stamp_ns <= last:
            kind = DUPLICATE if stamp_ns == last else OUT_OF_ORDER
            what = 'duplicate stamp' if kind == DUPLICATE else 'out-of-order stamp'
            self._report(kind, topic, (last, stamp_ns),
                         f'{topic}: {what} {stamp_ns} ns after {last} ns; message dropped')
            self.dropped += 1
            return False
        self._last_stamp[topic] = stamp_ns
        return True

    def add_joint_state(self, stamp_ns: int, alpha: float, beta: float, alpha_rate: float,
                        beta_rate: float) -> None:
        """One joint state: encoder angles (rad) and gimbal rates (rad/s) at ``stamp_ns``."""
        stamp_ns = int(stamp_ns)
        if not self._accept(JOINT_TOPIC, stamp_ns):
            return
        if not all(map(math.isfinite, (alpha, beta, alpha_rate, beta_rate))):
            if self._t0 is None:  # nothing to start from, nothing integrated to keep
                self._report(*self._non_finite_issue(JOINT_TOPIC, stamp_ns))
                return
            self._non_finite[stamp_ns] = JOINT_TOPIC
        if self._t0 is None:
            self._start(stamp_ns, float(alpha), float(beta))
        elif self._period_ns is None:
            self._set_period(stamp_ns - self._t0)
        self._joints[stamp_ns] = (float(alpha), float(beta), float(alpha_rate),
                                  float(beta_rate))

    def add_imu(self, stamp_ns: int, angular_velocity_m: ArrayLike,
                linear_acceleration_m: ArrayLike) -> None:
        """One IMU sample: interval-mean rate (rad/s) and specific force (m/s^2) in ``m``."""
        stamp_ns = int(stamp_ns)
        if not self._accept(IMU_TOPIC, stamp_ns):
            return
        if self._t0 is not None and stamp_ns <= self._t0:
            self._report(BEFORE_START, IMU_TOPIC, (stamp_ns, self._t0),
                         f'{IMU_TOPIC}: sample {stamp_ns} ns ends at or before the first '
                         f'joint state ({self._t0} ns); ignored')
            return
        w, a = _vector3(angular_velocity_m), _vector3(linear_acceleration_m)
        if not all(map(math.isfinite, w + a)):
            self._non_finite[stamp_ns] = IMU_TOPIC
        self._imu[stamp_ns] = (w, a)

    @staticmethod
    def _non_finite_issue(topic: str, stamp_ns: int) -> _Issue:
        return (NON_FINITE, topic, (stamp_ns,),
                f'{topic}: non-finite value in the message at {stamp_ns} ns; the sample '
                'cannot be integrated')

    def _start(self, t0: int, alpha: float, beta: float) -> None:
        """The true state at the first joint state, with its encoder angles (ideal axes)."""
        self._t0 = t0
        t = t0 / NS_PER_S
        self._initial = initial_state_from_truth(self._scenario, C_p_b=C_p_b(alpha, beta),
                                                 C_m_p=self._C_m_p, t=t)
        latitude, longitude, height = self._scenario.position(t)
        self._origin = (float(latitude), float(longitude), float(height))
        for stamp in [s for s in self._imu if s <= t0]:
            del self._imu[stamp]
            self._report(BEFORE_START, IMU_TOPIC, (stamp, t0),
                         f'{IMU_TOPIC}: sample {stamp} ns ends at or before the first joint '
                         f'state ({t0} ns); ignored')

    def _set_period(self, period_ns: int) -> None:
        rate_hz = NS_PER_S / period_ns
        every = output_every_of(rate_hz, self._output_rate_hz)
        self._period_ns = period_ns
        if every is None:
            t0 = self._t0 or 0
            self._report(BAD_RATE, JOINT_TOPIC, (t0, t0 + period_ns),
                         f'output_rate_hz = {self._output_rate_hz:g}: the sample rate '
                         f'{rate_hz:g} Hz (joint states {t0} and {t0 + period_ns} ns) is not '
                         'a whole multiple of it')
            return
        if self._settings is not None:
            # Every epoch recorded with its covariance: the published one is never older
            # than a filter interval (and the state is the batch run's).
            interval_s = 1.0 / self._settings.filter_rate_hz
            settings = replace(self._settings, record_every_s=interval_s,
                               covariance_every_s=interval_s)
            try:
                settings.schedule(rate_hz)
            except FilterError as exc:
                t0 = self._t0 or 0
                self._report(BAD_RATE, JOINT_TOPIC, (t0, t0 + period_ns),
                             f'{exc} (the sample rate of joint states {t0} and '
                             f'{t0 + period_ns} ns)')
                return
        self._every = every
        self._rate_hz = rate_hz
        if self._settings is None:
            self._nav = Strapdown(
                initial=self._initial, rate_hz=rate_hz, calibration=self._calibration,
                vertical_channel=self._vertical[0],
                vertical_time_constant_s=self._vertical[1])
            period_s, sigma = self._height_period
            if self._vertical[0] == 'damped' and period_s > 0.0:
                assert self._t0 is not None
                every_ref = round(period_s * rate_hz)
                if every_ref < 1 or abs(every_ref - period_s * rate_hz) > 1e-9 * rate_hz:
                    t0 = self._t0
                    self._report(BAD_RATE, JOINT_TOPIC, (t0, t0 + period_ns),
                                 f'aiding_height_period_s = {period_s:g}: not a whole number '
                                 f'of samples at {rate_hz:g} Hz')
                    return
                self._simulated_height = SimulatedHeightReference(
                    self._scenario, rate_hz, self._measurement_seed, period=every_ref,
                    sigma=sigma, t0=self._t0 / NS_PER_S)
        else:
            assert self._origin is not None and self._t0 is not None
            latitude, longitude, height = self._origin
            self._filter = FilterNavigator(
                settings=settings, rate_hz=rate_hz, latitude=latitude, longitude=longitude,
                height=height, calibration=self._calibration,
                aiding_source=SimulatedAiding(self._scenario, settings, rate_hz,
                                              self._measurement_seed,
                                              t0=self._t0 / NS_PER_S),
                initial=self._initial)
            self._nav = self._filter
        self._rate_steps = GimbalRateSteps(self._C_m_p, rate_hz)

    def _ready(self) -> tuple[int, _Issue | None]:
        """
        How many samples from ``next_k`` on can be integrated, and what stops them.

        Returns the count of paired samples before the first halting issue (a gap, an
        unpaired or a non-finite sample), and that issue (None while none is found).
        """
        if self.halted or self._period_ns is None or self._t0 is None:
            return 0, None
        period = self._period_ns
        n = 0
        while True:
            stamp = self._t0 + (self._next_k + n) * period
            if stamp in self._non_finite:
                return n, self._non_finite_issue(self._non_finite[stamp], stamp)
            have_imu, have_joint = stamp in self._imu, stamp in self._joints
            if have_imu and have_joint:
                n += 1
                continue
            previous = stamp - period
            for topic, pending, have in ((IMU_TOPIC, self._imu, have_imu),
                                         (JOINT_TOPIC, self._joints, have_joint)):
                stray = [s for s in pending if (s - self._t0) % period]
                if stray:
                    what = ('IMU sample without its joint state' if topic == IMU_TOPIC
                            else 'joint state off the IMU sample grid')
                    first = min(stray)
                    grid = self._t0 + (first - self._t0) // period * period
                    # Only the paired samples before it: the node, fed one message at a
                    # time, has integrated those when it arrives.
                    before = min(n, max(0, (grid - self._t0) // period - self._next_k + 1))
                    return before, (UNPAIRED, topic, (first, grid, grid + period),
                                    f'{topic}: {what}: stamp {first} ns between samples '
                                    f'{grid} and {grid + period} ns')
                last = self._last_stamp[topic]
                if not have and last is not None and last > stamp:
                    # The first message after the hole (later ones may be in as well when
                    # the input is read in batches, as rins nav does).
                    after = min((s for s in pending if s > stamp), default=last)
                    return n, (GAP, topic, (previous, stamp, after),
                               f'{topic}: gap: no message at {stamp} ns (after {previous} '
                               f'ns, next received {after} ns)')
            return n, None

    def step(self) -> NavSolution:
        """Integrate every paired sample not yet integrated; the solutions at output samples."""
        n, stop = self._ready()
        solution = self._integrate(n)
        if stop is not None and not self.halted:
            self._report(*stop)
        return solution

    def _integrate(self, n: int) -> NavSolution:
        """Integrate the next ``n`` paired samples, up to one that makes the state non-finite."""
        if n == 0 or self._nav is None or self._t0 is None or self._period_ns is None:
            return _empty_solution(self._n_states)
        if n == 1:
            solution = self._run(1, halt=True)
            assert solution is not None
            return solution
        saved = copy.deepcopy((self._nav, self._last_P, self._last_P_sample, self._waiting))
        solution = self._run(n, halt=False)
        if solution is not None:
            return solution
        # Non-finite somewhere in the chunk: again one sample at a time, as the node steps,
        # so that it halts at the same sample and names the same stamp.
        self._nav, self._last_P, self._last_P_sample, self._waiting = saved
        if self._filter is not None:
            assert isinstance(self._nav, FilterNavigator)
            self._filter = self._nav
        parts = []
        while n and not self.halted:
            part = self._run(1, halt=True)
            assert part is not None
            parts.append(part)
            n -= 1
        return _concatenate(parts, self._n_states)

    def _run(self, n: int, *, halt: bool) -> NavSolution | None:
        """
        Integrate the next ``n`` samples; the solutions at the output samples among them.

        When the state becomes non-finite: with ``halt`` (one sample only) the navigation
        halts before that sample; without, None is returned and the inputs are left in
        place (the strapdown state is spoiled: the caller restores it).
        """
        assert self._nav is not None and self._t0 is not None and self._period_ns is not None
        period, k0 = self._period_ns, self._next_k
        stamps = [self._t0 + k * period for k in range(k0, k0 + n)]
        dt = period / NS_PER_S
        imu = [self._imu[s] for s in stamps]
        dtheta_m = np.array([w for w, _ in imu]) * dt
        dv_m = np.array([a for _, a in imu]) * dt
        # Joint states at t_{k-1} .. t_{k+n-1}: they give the gimbal rate steps.
        joints = np.array([self._joints[s - period] for s in stamps] + [self._joints[stamps[-1]]])
        assert self._rate_steps is not None  # made with self._nav
        changes = self._rate_steps.changes(joints[:-1, 1], joints[:, 2:4])
        output_every = 1 if self._every_sample else self._every
        records = None
        if isinstance(self._nav, FilterNavigator):
            # Encoder attitudes for velocity_b, configured or from a topic at any epoch.
            C_m_b = C_p_b(joints[1:, 0], joints[1:, 1]) @ self._C_m_p
            nav = self._nav.run(dtheta_m, dv_m, output_every=output_every,
                                gimbal_rate_change=changes, C_m_b=C_m_b)
            records = self._nav.take_records()
            strapdown, kalman = self._nav.strapdown, self._nav.kalman
            state_finite = ((strapdown is None or strapdown.finite)
                            and (kalman is None or bool(np.all(np.isfinite(kalman.P)))))
        else:
            nav = self._nav.run(dtheta_m, dv_m, output_every=output_every,
                                gimbal_rate_change=changes,
                                height_reference=self._height_reference_rows(k0, n))
            state_finite = self._nav.finite
        finite = state_finite and all(bool(np.all(np.isfinite(a))) for a in (
            nav.latitude, nav.longitude, nav.v_n, nav.q_m_n))
        if not finite and not halt:
            return None
        for s in stamps:  # keep the last joint state: the next sample's interval start
            del self._imu[s]
            del self._joints[s - period]
        for k in [k for k in self._height_references if k < k0 + n]:
            del self._height_references[k]
        self._next_k = k0 + n
        if not finite:
            assert n == 1
            # Once NaN, always NaN: the sample that made it is not counted as integrated.
            self._next_k = k0
            self._report(NON_FINITE, IMU_TOPIC, (stamps[0],),
                         f'the navigation solution became non-finite at the sample stamped '
                         f'{stamps[0]} ns; the inputs are beyond what the navigator can '
                         'integrate')
            return _empty_solution(self._n_states)
        if isinstance(self._nav, FilterNavigator):
            k_align = self._nav.align_end_sample
            self._waiting += [self._t0 + k * period for k in range(k0, k0 + n)
                              if k < k_align and k % self._every == 0]
        index = nav.sample - k0
        at_end = joints[1:][index]  # joint states at t_k of the output samples
        alpha, beta = at_end[:, 0], at_end[:, 1]
        # The IMU rate is the mean over (t_{k-1}, t_k]; so is the gimbal rate of the tick that
        # starts the interval (profiles change rate on ticks; the one at t_k is the next's).
        alpha_rate, beta_rate = joints[:-1][index, 2], joints[:-1][index, 3]
        C_m_n = nav.C_m_n
        w_in_n = earth_rate_n(nav.latitude) + transport_rate_n(nav.latitude, nav.height,
                                                                 nav.v_n)
        w_im_m = dtheta_m[index] * self._rate_hz
        w_nb_b = vehicle_rate_b(w_im_m, C_m_n, w_in_n, alpha, beta, alpha_rate, beta_rate,
                                self._C_m_p)
        w_ib_b, f_b = vehicle_imu_b(w_im_m, dv_m[index] * self._rate_hz, alpha, beta,
                                    alpha_rate, beta_rate, self._C_m_p)
        C_b_n = vehicle_attitude(C_m_n, alpha, beta, self._C_m_p)
        C_m_b_out = C_p_b(alpha, beta) @ self._C_m_p
        output = nav.sample % self._every == 0
        M, n_states = len(nav.sample), self._n_states
        covariances = [np.full((M, 6, 6), np.nan), np.full((M, 6, 6), np.nan),
                       np.full((M, 3, 3), np.nan)]
        P = np.zeros((M, n_states, n_states))
        P_sample = np.full(M, -1, dtype=np.int64)
        if records is not None:
            assert self._filter is not None and self._settings is not None
            # The covariance of the last filter epoch at or before each solution (every
            # epoch is recorded with its P here, see _set_period).
            for i in range(M):
                k = int(nav.sample[i])
                last = int(np.searchsorted(records.sample, k, side='right')) - 1
                if last >= 0:
                    P[i] = records.P[records.P_index[last]]
                    P_sample[i] = records.sample[last]
                else:
                    P[i], P_sample[i] = self._last_P, self._last_P_sample
                if output[i]:
                    for out, value in zip(covariances, ros_covariances(
                            P[i], self._filter.layout, latitude=float(nav.latitude[i]),
                            height=float(nav.height[i]), origin=self._origin,
                            C_b_n=C_b_n[i], v_n=nav.v_n[i], C_m_b=C_m_b_out[i],
                            w_im_m=w_im_m[i], gyro_arw=self._settings.gyro_arw,
                            dt=1.0 / self._rate_hz, height_sigma=self._held_sigma[0],
                            vertical_velocity_sigma=self._held_sigma[1]), strict=True):
                        out[i] = value
            self.aiding_applied += sum(kind in AIDING_KINDS for _, kind, _ in
                                       records.measurements)
            if len(records):
                self._last_P = records.P[records.P_index[-1]]
                self._last_P_sample = int(records.sample[-1])
        return NavSolution(
            sample=nav.sample, stamp_ns=self._t0 + nav.sample * period,
            latitude=nav.latitude, longitude=nav.longitude, height=nav.height,
            C_b_n=C_b_n, v_n=nav.v_n, w_nb_b=w_nb_b, output=output, w_ib_b=w_ib_b, f_b=f_b,
            C_m_b=C_m_b_out, pose_covariance=covariances[0],
            twist_covariance=covariances[1], fix_covariance=covariances[2], P=P,
            P_sample=P_sample,
        )

    def odometry(self, solution: NavSolution) -> tuple[Array, Array, Array, Array]:
        """Position (ENU, m), orientation, linear and angular velocity of ``/nav/odometry``."""
        if self._origin is None:
            raise RuntimeError('no origin before the first joint state')
        return odometry_arrays(solution.latitude, solution.longitude, solution.height,
                               solution.C_b_n, solution.v_n, solution.w_nb_b,
                               origin=self._origin)


def _vector3(value: ArrayLike) -> list[float]:
    """Three floats of a 3-vector; a tuple or list of three without numpy (per live sample)."""
    if isinstance(value, (tuple, list)) and len(value) == 3:
        try:
            return [float(x) for x in value]
        except TypeError:  # nested ([[x], [y], [z]]): numpy's reshape below takes it
            pass
    return [float(x) for x in np.asarray(value, dtype=np.float64).reshape(3)]


def navigator_from_params(params: Mapping[str, Any], *, section: str = 'nav_node',
                          every_sample: bool = False) -> Navigator:
    """
    The navigator of validated ``NAV_NODE_PARAMS``: one construction for nav_node and rins nav.

    Raises
    ------
    ConfigError
        For filter settings that do not fit together, naming the parameter.
    """
    _, C_m_p = mounting_from_params(params)
    try:
        check_vertical_channel(params)
        settings = filter_settings_from_params(params)
    except ConfigError as exc:
        raise ConfigError(f'{section}.{exc}') from exc
    return Navigator(scenario=scenario_from_params(params, section=section), C_m_p=C_m_p,
                     calibration=calibration_from_params(params),
                     output_rate_hz=float(params['output_rate_hz']), every_sample=every_sample,
                     filter_settings=settings,
                     measurement_seed=int(params['measurement_seed']),
                     held_height_sigma=float(params['held_height_sigma_m']),
                     held_vertical_velocity_sigma=float(
                         params['held_vertical_velocity_sigma_mps']),
                     vertical_channel=str(params['vertical_channel']),
                     vertical_time_constant_s=float(params['vertical_time_constant_s']),
                     height_reference_period_s=float(params['aiding_height_period_s']),
                     height_reference_sigma=float(params['aiding_height_sigma_m']))


def _concatenate(parts: list[NavSolution], n_states: int) -> NavSolution:
    """The solutions of consecutive steps as one."""
    if not parts:
        return _empty_solution(n_states)
    return NavSolution(**{name: np.concatenate([getattr(p, name) for p in parts])
                          for name in NavSolution.__dataclass_fields__})


def _empty_solution(n_states: int) -> NavSolution:
    zeros = np.zeros(0)
    return NavSolution(sample=np.zeros(0, dtype=np.int64), stamp_ns=np.zeros(0, dtype=np.int64),
                       latitude=zeros, longitude=zeros, height=zeros,
                       C_b_n=np.zeros((0, 3, 3)), v_n=np.zeros((0, 3)),
                       w_nb_b=np.zeros((0, 3)), output=np.zeros(0, dtype=bool),
                       w_ib_b=np.zeros((0, 3)), f_b=np.zeros((0, 3)),
                       C_m_b=np.zeros((0, 3, 3)), pose_covariance=np.zeros((0, 6, 6)),
                       twist_covariance=np.zeros((0, 6, 6)), fix_covariance=np.zeros((0, 3, 3)),
                       P=np.zeros((0, n_states, n_states)),
                       P_sample=np.zeros(0, dtype=np.int64))


def degrees(angle: Array) -> Array:
    """Radians to degrees for ``/nav/fix``: division by ``DEG``, as the batch bag writer."""
    result: Array = angle / DEG
    return result


class TruthComparer:
    """
    Error figures of the solutions against the truth, paired by exact stamp.

    The truth comes as ``/truth/fix`` (position) and ``/truth/odometry`` (attitude and
    velocity) at the output samples; the figures of a stamp are produced once its solution
    and both truth parts are in. Unpaired entries older than ``keep`` stamps are dropped.
    """

    def __init__(self, *, keep: int = 1000) -> None:
        self._keep = keep
        self._parts: dict[int, dict[str, object]] = {}
        self._ready: list[tuple[int, dict[str, float]]] = []

    def _add(self, stamp_ns: int, key: str, value: object) -> None:
        parts = self._parts.setdefault(int(stamp_ns), {})
        parts[key] = value
        if len(parts) == 3:
            del self._parts[int(stamp_ns)]
            self._ready.append((int(stamp_ns), self._figures(parts)))
        while len(self._parts) > self._keep:
            del self._parts[min(self._parts)]

    def add_fix(self, stamp_ns: int, latitude: float, longitude: float) -> None:
        """True latitude and longitude (rad) at ``stamp_ns``."""
        self._add(stamp_ns, 'fix', (float(latitude), float(longitude)))

    def add_pose(self, stamp_ns: int, C_b_n: ArrayLike, v_n: ArrayLike) -> None:
        """True vehicle attitude and velocity (m/s, E N U) at ``stamp_ns``."""
        self._add(stamp_ns, 'pose', (np.asarray(C_b_n, dtype=np.float64),
                                     np.asarray(v_n, dtype=np.float64)))

    def add_solution(self, solution: NavSolution) -> None:
        """The navigator's solutions (those at the output rate)."""
        solution = solution.outputs()
        for i, stamp in enumerate(solution.stamp_ns.tolist()):
            self._add(stamp, 'nav', (float(solution.latitude[i]),
                                     float(solution.longitude[i]), solution.C_b_n[i],
                                     solution.v_n[i]))

    def take(self) -> list[tuple[int, dict[str, float]]]:
        """The figures completed since the last call: (stamp ns, figures)."""
        ready, self._ready = self._ready, []
        return ready

    @staticmethod
    def _figures(parts: dict[str, object]) -> dict[str, float]:
        lat_nav, lon_nav, C_nav, v_nav = parts['nav']  # type: ignore[misc]
        lat_true, lon_true = parts['fix']  # type: ignore[misc]
        C_true, v_true = parts['pose']  # type: ignore[misc]
        e = navigation_errors(
            C_b_n_nav=C_nav[None], v_n_nav=v_nav[None], latitude_nav=[lat_nav],
            longitude_nav=[lon_nav], C_b_n_true=C_true[None], v_n_true=v_true[None],
            latitude_true=[lat_true], longitude_true=[lon_true])
        return {
            'lat_error_nmi': float(e.lat_nmi[0]), 'lon_error_nmi': float(e.lon_nmi[0]),
            'attitude_error_arcsec': float(np.linalg.norm(e.attitude[0]) / ARCSEC),
            'heading_error_arcsec': float(e.heading[0] / ARCSEC),
            'velocity_error_mps': float(np.linalg.norm(e.velocity[0])),
        }
