"""
Error-state Kalman filter of the strapdown navigator: state layout, error dynamics, updates.

Error convention (that of :mod:`rins_core.nav_errors` and
:func:`rins_core.strapdown.perturbed_state`): every error is navigation minus truth, and the
attitude error ``phi`` (E N U, rad) is the small rotation with
``C_m_n_nav = exp(-[phi x]) C_m_n_true ~ (I - [phi x]) C_m_n_true``. The IMU errors are the
residuals left in the strapdown's compensated increments, in ``m``:
``compensated = true + bias + (K + A) true + noise``.

State
-----
Blocks of the state vector are data (:class:`StateBlock`), so that IMU calibration can add
error terms of either triad without a rewrite. The navigation blocks come first and their
indices are fixed (the constants below); sensor-error blocks follow, each a set of terms
of one triad, ``delta_w_m[i] += x * (1 if j is None else w_m[j])`` for each of the state's
pairs ``(i, j)``:

======================  ====  =========  ============================================
block                   size  unit       meaning
======================  ====  =========  ============================================
attitude                3     rad        ``phi`` E N U
velocity                2     m/s        ``v_nav - v_true``, E N
position                2     rad        latitude and longitude error
vertical                0, 2  m/s, m     ``dv_U``, ``dh``: only with the vertical channel
                                         integrated (``StateLayout(vertical=True)``)
gyro_bias               3     rad/s      residual gyro bias, ``m`` axes
accel_bias              3     m/s^2      residual accelerometer bias, ``m`` axes
gyro_scale              3                residual gyro scale factor, ``K[i, i]``
accel_scale             3                residual accelerometer scale factor
gyro_installation       6     rad        gyro ``k12 k13 k21 k23 k31 k32``
accel_nonorthogonality  3     rad        accelerometer ``k12 = k21``, ``k13 = k31``,
                                         ``k23 = k32``
======================  ====  =========  ============================================

The last four are options (:class:`rins_core.filter_nav.FilterSettings`). The
accelerometer installation enters through its symmetric part only: a rotation of both
triads together changes no velocity or position, so it is not observable from the
measurements here and the accelerometers define ``m`` up to their non-orthogonality.

Error dynamics (continuous; with the vertical channel held ``v_U = 0`` and ``h`` held, as
the strapdown, and the first four lines are all; Titterton & Weston 2004 section 12.3,
Groves 2013 section 14.2.4 in the phi form of Yan's PSINS):

    phi'  = -w_in_n x phi + delta_w_in_n - C_m_n delta_w_im_m
    dv'   = f_n x phi + C_m_n delta_f_m - (2 w_ie_n + w_en_n) x dv - (2 dw_ie + dw_en) x v_n
    dL'   = dv_N / (R_M + h)
    dlon' = dv_E / ((R_N + h) cos L) + v_E tan L / ((R_N + h) cos L) dL

with ``delta_w_in_n = [-dv_N / (R_M + h), -Omega sin L dL + dv_E / (R_N + h),
Omega cos L dL + dv_E tan L / (R_N + h) + v_E sec^2 L dL / (R_N + h)]``, horizontal
velocity rows only. With the vertical channel integrated (:data:`DV_U`, :data:`DH`) the
same model keeps its Up row and gains the height:

    dv_U' = (f_n x phi)_U + (C_m_n delta_f_m)_U + (2 Omega cos L + 2 v_E / (R_N + h)) dv_E
            + 2 v_N / (R_M + h) dv_N - 2 Omega sin L v_E dL + omega_s^2 dh
    dh'   = dv_U

the horizontal rows gain the Coriolis terms of ``dv_U``, ``-(2 Omega cos L + v_E / (R_N +
h)) dv_U`` (East) and ``-v_N / (R_M + h) dv_U`` (North), and the radii's ``R + h`` their
height terms (``-v_N / (R_M + h)^2 dh`` in ``dL'`` and the like). ``omega_s^2 = -dg/dh``
(:func:`rins_core.earth.vertical_gravity_gradient`, about ``2 g / R``) is what makes the free
channel grow as ``cosh(omega_s t)``. Left out: ``v_U`` in the slow terms (a ship's is below
1 m/s, its terms ``v_U / R``) and gravity's change with latitude (5e-8 (m/s^2) per metre
North). Sensor errors are random constants, optionally random walks.

Time update over an interval ``T`` (1 s by default) while the strapdown runs at the full
rate: ``Phi = I + A + A^2 / 2`` with ``A = integral F dt``, but in the sensor-error columns
``Phi_ns = A_ns + A_nn B_ns / T`` with ``B = integral (T - s) F(s) ds``
(:func:`sensor_moments`): the second-order term ``integral F_nn(t) integral_0^t F_ns(s) ds
dt`` with the slow ``F_nn`` constant. ``A_nn A_ns / 2`` would take the IMU at its mean
attitude over the interval, 21 % off at 90 deg of turn per interval and 1.7 % at 6 deg
(``scripts/calibration_rate_study.py``, table 1). The terms that turn with the IMU
(``C_m_n``, 6 deg in a second on the turntable) and the specific force are integrated at
the full rate into :class:`IntervalSums` (``integral C_m_n dt``, ``integral C_m_n[:, i]
w_m[j] dt``, ``integral C_m_n[:, i] f_m[j] dt`` by the midpoint rule, and the first moments
``integral (t - t0) X dt`` of each; ``integral f_n dt``, which ``f_n x phi`` and a vertical
channel need to the micro-g, is the strapdown velocity update's own) rather than taken at
the interval ends;
the slow terms (Earth and transport rate, radii) come from the navigation state. Process
noise: the gyro angle random walk ``N_g`` and accelerometer velocity random walk ``N_a``
(the interval mean of ``C_m_n diag(N^2) C_m_n^T``: exact for the isotropic part) and the
random walks of the sensor-error blocks, ``Q_d = (Phi Q Phi^T + Q) T / 2``. The
compiled time update (:mod:`rins_core._filter_kernels`) uses the structure: sensor-error
rows of ``A`` are zero, so ``Phi = [[Phi_nn, Phi_ns], [0, I]]``.

Measurement update: Joseph form, symmetrised. Feedback (closed loop) is done by the caller
(:mod:`rins_core.filter_nav`), after which the error state is reset to zero.

References
----------
Titterton & Weston 2004, Strapdown Inertial Navigation Technology, 2nd ed., ch. 12-13.
Groves 2013, section 14.2 (state-space error models) and 3.2 (Kalman filter, Joseph form).
Yan Gongmin, PSINS toolbox (``kfft15``, ``alignvn``): the phi-angle error model in ENU.
"""

from collections.abc import Sequence
from dataclasses import dataclass
import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._filter_kernels import (
    SUM_C,
    SUM_C_DTHETA,
    SUM_C_DV,
    SUM_F_N,
    SUM_MOMENT,
    SUMS_SIZE,
    error_dynamics_kernel,
    interval_sums_kernel,
    position_noise_kernel,
    process_noise_kernel,
    propagate_epochs_kernel,
    propagate_grouped_kernel,
    sensor_moments_kernel,
    update_kernel,
)
from rins_core.params import ConfigError
from rins_core.rotation import skew

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Navigation blocks: fixed positions at the front of every layout.
PHI = slice(0, 3)
"""Attitude error ``phi`` E N U (rad)."""
PHI_E, PHI_N, PHI_U = 0, 1, 2
DV = slice(3, 5)
"""Horizontal velocity error E N (m/s)."""
DV_E, DV_N = 3, 4
DLAT = 5
"""Latitude error (rad)."""
DLON = 6
"""Longitude error (rad)."""
NAV_SIZE = 7
"""Size of the navigation blocks with the vertical channel held."""
DV_U = 7
"""Vertical velocity error (m/s), in a layout with the vertical channel integrated."""
DH = 8
"""Height error (m), in a layout with the vertical channel integrated."""
VERTICAL = slice(DV_U, DH + 1)
"""The vertical states ``dv_U, dh``."""
NAV_SIZE_VERTICAL = 9
"""Size of the navigation blocks with the vertical channel integrated."""

GYRO = 'gyro'
ACCEL = 'accel'


class FilterError(ConfigError):
    """Bad filter configuration or input; the message names it."""


@dataclass(frozen=True)
class StateBlock:
    """
    A block of sensor-error states of one triad.

    Each state ``x`` has one or more pairs ``(i, j)``; for each it adds ``x`` (``j`` None)
    or ``x * w_m[j]`` (``j`` an axis) to the residual error of axis ``i`` of the triad,
    where ``w_m`` is the true rate (gyro) or specific force (accelerometer) in ``m``:
    ``delta_w_m[i] = x`` is a bias, ``delta_w_m[i] = x w_m[i]`` a scale-factor error,
    ``x w_m[j]`` (``j != i``) the installation angle ``k_ij`` of
    :func:`rins_core.strapdown.error_matrix`, and a state with the pairs ``(i, j)`` and
    ``(j, i)`` a symmetric (non-orthogonality) pair ``k_ij = k_ji``. A state with no pairs
    enters no sensor: it is carried by measurements only (the vertical velocity error of
    :func:`vertical_velocity_block`).

    Attributes
    ----------
    name : str, unique in a layout
    triad : 'gyro' or 'accel'
    terms : tuple, per state a tuple of its pairs ``(i, j or None)``
    sigma : (size,) array, prior standard deviation (SI: rad/s, m/s^2, dimensionless)
    random_walk : (size,) array, random-walk density of each state (unit per sqrt(s)),
        0 for a random constant
    """

    name: str
    triad: str
    terms: tuple[tuple[tuple[int, int | None], ...], ...]
    sigma: Array
    random_walk: Array

    def __post_init__(self) -> None:
        if self.triad not in (GYRO, ACCEL):
            raise FilterError(f'block {self.name}: triad = {self.triad!r}: allowed: gyro, accel')
        n = len(self.terms)
        for key in ('sigma', 'random_walk'):
            value = np.array(getattr(self, key), dtype=np.float64).reshape(-1)
            if value.size == 1:
                value = np.full(n, value[0])
            if value.shape != (n,) or not np.all(np.isfinite(value)) or np.any(value < 0.0):
                raise FilterError(f'block {self.name}: {key} = {getattr(self, key)!r}: '
                                  f'allowed: 1 or {n} finite numbers >= 0')
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        for term in self.terms:
            if not len(term) <= MAX_PAIRS or any(
                    i not in (0, 1, 2) or j not in (None, 0, 1, 2) for i, j in term):
                raise FilterError(f'block {self.name}: term {term}: allowed: 0 to {MAX_PAIRS} '
                                  'pairs (i, j) of axes 0-2 (j None for a bias)')

    @property
    def size(self) -> int:
        """Number of states."""
        return len(self.terms)


MAX_PAIRS = 2
"""Most ``(i, j)`` pairs one state acts through (the compiled layout's width)."""

BIAS_TERMS = (((0, None),), ((1, None),), ((2, None),))
SCALE_FACTOR_TERMS = (((0, 0),), ((1, 1),), ((2, 2),))
INSTALLATION_TERMS = (((0, 1),), ((0, 2),), ((1, 0),), ((1, 2),), ((2, 0),), ((2, 1),))
"""``k12 k13 k21 k23 k31 k32``, the order of :func:`rins_core.strapdown.error_matrix`."""
NONORTHOGONALITY_TERMS = (((0, 1), (1, 0)), ((0, 2), (2, 0)), ((1, 2), (2, 1)))
"""The symmetric part of the installation matrix: ``k12 = k21``, ``k13 = k31``,
``k23 = k32``."""


def bias_block(triad: str, sigma: ArrayLike, random_walk: ArrayLike = 0.0) -> StateBlock:
    """The bias block of a triad (``gyro_bias`` or ``accel_bias``)."""
    return StateBlock(f'{triad}_bias', triad, BIAS_TERMS, np.asarray(sigma, dtype=np.float64),
                      np.asarray(random_walk, dtype=np.float64))


def scale_factor_block(triad: str, sigma: ArrayLike) -> StateBlock:
    """The scale-factor block of a triad (``gyro_scale`` or ``accel_scale``)."""
    return StateBlock(f'{triad}_scale', triad, SCALE_FACTOR_TERMS,
                      np.asarray(sigma, dtype=np.float64), np.zeros(1))


def installation_block(triad: str, sigma: ArrayLike) -> StateBlock:
    """The installation block of a triad (``gyro_installation``, six angles ``k_ij``)."""
    return StateBlock(f'{triad}_installation', triad, INSTALLATION_TERMS,
                      np.asarray(sigma, dtype=np.float64), np.zeros(1))


def nonorthogonality_block(triad: str, sigma: ArrayLike) -> StateBlock:
    """
    The symmetric installation block of a triad (``accel_nonorthogonality``, 3 states).

    ``sigma`` is that of each of the angles ``k_ij``, ``k_ji``; the state's prior is
    the sigma of their mean, ``sigma / sqrt(2)``.
    """
    return StateBlock(f'{triad}_nonorthogonality', triad, NONORTHOGONALITY_TERMS,
                      np.asarray(sigma, dtype=np.float64) / math.sqrt(2.0), np.zeros(1))


VERTICAL_VELOCITY = 'vertical_velocity'
"""Name of the vertical velocity block (:func:`vertical_velocity_block`)."""


def vertical_velocity_block(sigma: float, random_walk: float) -> StateBlock:
    """
    The vertical velocity error not explained by the sensor-error states (one state, m/s).

    The strapdown holds the vertical channel; the filter navigator integrates the vertical
    specific force beside it (:class:`rins_core.filter_nav.FilterNavigator`), and the error
    of that vertical velocity is ``sum_s G_s x_s + w`` with ``G_s`` the integral since the
    start of the vertical channel of each accelerometer state's vertical effect
    (:func:`vertical_velocity_rows`) and ``w`` this state: its start value and the
    accelerometers' white noise along Up integrated (a random walk). It enters no sensor (no
    pairs), so its row of ``F`` is zero; only the vertical zero-velocity measurement sees it.

    Parameters
    ----------
    sigma : float, m/s, prior (the vehicle's vertical velocity at the start)
    random_walk : float, (m/s)/sqrt(s), the accelerometer noise density along Up
    """
    return StateBlock(VERTICAL_VELOCITY, ACCEL, ((),), np.array([sigma]),
                      np.array([random_walk]))


class StateLayout:
    """
    The navigation blocks followed by sensor-error blocks; indices by block name.

    Parameters
    ----------
    blocks : sequence of StateBlock, the sensor-error blocks in state order
    vertical : bool, the vertical channel is integrated: the navigation blocks gain the
        vertical velocity and height errors (:data:`DV_U`, :data:`DH`, block ``vertical``)
        after the position, and the sensor-error blocks start at :data:`NAV_SIZE_VERTICAL`
        instead of :data:`NAV_SIZE`
    """

    def __init__(self, blocks: Sequence[StateBlock], *, vertical: bool = False) -> None:
        names = [b.name for b in blocks]
        reserved = {'attitude', 'velocity', 'position', 'vertical'}
        if len(set(names)) != len(names) or reserved & set(names):
            raise FilterError(f'state blocks {names}: names must be unique and not attitude, '
                              'velocity, position or vertical')
        if vertical and VERTICAL_VELOCITY in names:
            raise FilterError(f'state block {VERTICAL_VELOCITY!r}: not with the vertical '
                              'channel integrated in the filter (its dv_U state replaces it)')
        self.blocks = tuple(blocks)
        self.vertical = bool(vertical)
        self._slices: dict[str, slice] = {
            'attitude': PHI, 'velocity': DV, 'position': slice(DLAT, DLON + 1)}
        if self.vertical:
            self._slices['vertical'] = VERTICAL
        start = self.nav_size
        for b in self.blocks:
            self._slices[b.name] = slice(start, start + b.size)
            start += b.size
        self.size = start

    @property
    def nav_size(self) -> int:
        """Number of navigation states (7 held, 9 with the vertical channel integrated)."""
        return NAV_SIZE_VERTICAL if self.vertical else NAV_SIZE

    def index(self, name: str) -> slice:
        """The slice of block ``name`` in the state vector."""
        if name not in self._slices:
            raise FilterError(f'state block {name!r}: not in this layout; allowed: '
                              + ', '.join(self._slices))
        return self._slices[name]

    def has(self, name: str) -> bool:
        """True when the layout has block ``name``."""
        return name in self._slices

    @property
    def needs_full_sums(self) -> bool:
        """True when a state scales with the rate or specific force (not only biases)."""
        return any(j is not None for b in self.blocks for term in b.terms for _, j in term)

    def labels(self) -> list[str]:
        """One label per state, e.g. ``phi_E``, ``gyro_bias[0]``."""
        out = ['phi_E', 'phi_N', 'phi_U', 'dv_E', 'dv_N', 'dlat', 'dlon']
        if self.vertical:
            out += ['dv_U', 'dh']
        for b in self.blocks:
            out += [f'{b.name}[{k}]' for k in range(b.size)]
        return out


@dataclass(frozen=True)
class IntervalSums:
    """
    Integrals over one filter interval of the quantities that turn with the IMU.

    Attributes
    ----------
    duration : float, s
    C_dt : (3, 3) array, s: ``integral C_m_n dt``
    C_dtheta : (3, 3, 3) array, rad: ``[a, i, j] = integral C_m_n[a, i] w_m[j] dt``
    C_dv : (3, 3, 3) array, m/s: ``[a, i, j] = integral C_m_n[a, i] f_m[j] dt``
    C_dt_moment, C_dtheta_moment, C_dv_moment : the same integrals weighted by the time
        since the interval's start, ``integral (t - t0) X dt`` (units times s): the
        transition's second-order term of the sensor-error states (module docstring)
    dv_n : (3,) array, m/s: ``integral f_n dt`` (E N U), the specific-force increment in
        ``n`` of the strapdown's velocity update (third order); the trace of ``C_dv`` over
        ``i = j`` is the same integral to second order (:func:`interval_sums` takes it)
    """

    duration: float
    C_dt: Array
    C_dtheta: Array
    C_dv: Array
    C_dt_moment: Array
    C_dtheta_moment: Array
    C_dv_moment: Array
    dv_n: Array

    def flat(self) -> Array:
        """The row of :mod:`rins_core._filter_kernels` (``SUMS_SIZE`` numbers)."""
        return np.concatenate([self.C_dt.reshape(-1), self.C_dtheta.reshape(-1),
                               self.C_dv.reshape(-1), self.C_dt_moment.reshape(-1),
                               self.C_dtheta_moment.reshape(-1),
                               self.C_dv_moment.reshape(-1), self.dv_n.reshape(3)])

    @classmethod
    def from_flat(cls, row: ArrayLike, duration: float) -> 'IntervalSums':
        """The inverse of :meth:`flat`."""
        r = np.asarray(row, dtype=np.float64)
        m = r[SUM_MOMENT:SUM_F_N]
        return cls(duration=duration, C_dt=r[SUM_C:SUM_C_DTHETA].reshape(3, 3),
                   C_dtheta=r[SUM_C_DTHETA:SUM_C_DV].reshape(3, 3, 3),
                   C_dv=r[SUM_C_DV:SUM_MOMENT].reshape(3, 3, 3),
                   C_dt_moment=m[SUM_C:SUM_C_DTHETA].reshape(3, 3),
                   C_dtheta_moment=m[SUM_C_DTHETA:SUM_C_DV].reshape(3, 3, 3),
                   C_dv_moment=m[SUM_C_DV:SUM_MOMENT].reshape(3, 3, 3),
                   dv_n=r[SUM_F_N:SUMS_SIZE])


def interval_sums(q_m_n: ArrayLike, dtheta_m: ArrayLike, dv_m: ArrayLike, dt: float
                  ) -> IntervalSums:
    """
    :class:`IntervalSums` of ``N`` samples from the attitudes at their ``N + 1`` ticks.

    The stage the strapdown runs (:func:`rins_core._filter_kernels.sample_increments`, the
    midpoint rule). With no strapdown velocity update to take it from, ``dv_n`` is the
    trace of ``C_dv`` (second order, as the sums).

    Parameters
    ----------
    q_m_n : (N + 1, 4) array, ``q_m_n`` at the interval start and after each sample
    dtheta_m, dv_m : (N, 3) arrays, the samples' increments (rad, m/s) in ``m``
    dt : float, s, sample interval
    """
    q = np.ascontiguousarray(q_m_n, dtype=np.float64)
    theta = np.ascontiguousarray(dtheta_m, dtype=np.float64)
    vel = np.ascontiguousarray(dv_m, dtype=np.float64)
    n = theta.shape[0]
    acc = np.zeros(SUMS_SIZE)
    out = np.zeros((1, SUMS_SIZE))
    interval_sums_kernel(q[0], q[1:], theta, vel, dt, 0, n + 1, acc, out, True)
    C_dv = acc[SUM_C_DV:SUM_MOMENT].reshape(3, 3, 3)
    acc[SUM_F_N:SUMS_SIZE] = [C_dv[a, 0, 0] + C_dv[a, 1, 1] + C_dv[a, 2, 2] for a in range(3)]
    return IntervalSums.from_flat(acc, dt * n)


@dataclass(frozen=True)
class ProcessNoise:
    """
    White-noise densities of the IMU (SI).

    Attributes
    ----------
    gyro_arw : (3,) rad/sqrt(s), angle random walk per ``m`` axis
    accel_vrw : (3,) (m/s)/sqrt(s), velocity random walk per ``m`` axis
    """

    gyro_arw: Array
    accel_vrw: Array


@dataclass(frozen=True)
class _KernelLayout:
    triad: IntArray
    term_i: IntArray
    term_j: IntArray
    random_walk: Array


def _kernel_layout(layout: 'StateLayout') -> _KernelLayout:
    triad, walk = [], []
    term_i: list[list[int]] = []
    term_j: list[list[int]] = []
    for block in layout.blocks:
        for term, rw in zip(block.terms, block.random_walk, strict=True):
            triad.append(0 if block.triad == GYRO else 1)
            # Unused pair slots have i = -1; a bias has j = -1.
            pad = MAX_PAIRS - len(term)
            term_i.append([i for i, _ in term] + [-1] * pad)
            term_j.append([-1 if j is None else j for _, j in term] + [-1] * pad)
            walk.append(float(rw))
    return _KernelLayout(np.array(triad, dtype=np.int64),
                         np.array(term_i, dtype=np.int64).reshape(-1, MAX_PAIRS),
                         np.array(term_j, dtype=np.int64).reshape(-1, MAX_PAIRS),
                         np.array(walk))


def error_dynamics(layout: StateLayout, sums: IntervalSums, *, latitude: float,
                   height: float, v_n: ArrayLike) -> Array:
    """
    ``A = integral F dt`` over one interval (module docstring).

    Parameters
    ----------
    layout : StateLayout
    sums : IntervalSums of the interval
    latitude, height : float, rad and m, navigation position (slow terms)
    v_n : (2,) or (3,) array, m/s, navigation velocity E N (U ignored)

    Returns
    -------
    (n, n) array
    """
    v = np.asarray(v_n, dtype=np.float64)
    k = _kernel_layout(layout)
    A = np.zeros((layout.size, layout.size))
    error_dynamics_kernel(A, sums.flat(), sums.duration, float(latitude), float(height),
                          float(v[0]), float(v[1]), k.triad, k.term_i, k.term_j)
    return A


def sensor_moments(layout: StateLayout, sums: IntervalSums) -> Array:
    """
    ``B = integral (T - s) F(s) ds`` over one interval, its sensor columns (the rest zero).

    The second-order term of the transition's sensor columns is ``A_nn B_ns / T``
    (:func:`discretise`): the order in which a sensor error's effect and the navigation
    dynamics act inside the interval, which the IMU's turning changes.

    Returns
    -------
    (n, n) array
    """
    k = _kernel_layout(layout)
    B = np.zeros((layout.size, layout.size))
    sensor_moments_kernel(B, sums.flat(), sums.duration, k.triad, k.term_i, k.term_j)
    return B


def process_noise(layout: StateLayout, sums: IntervalSums, noise: ProcessNoise) -> Array:
    """
    Continuous-time noise covariance ``G Q G^T`` (per second), interval-mean ``C_m_n``.

    Returns
    -------
    (n, n) array
    """
    k = _kernel_layout(layout)
    Q = np.zeros((layout.size, layout.size))
    process_noise_kernel(Q, sums.flat(), sums.duration, np.asarray(noise.gyro_arw),
                         np.asarray(noise.accel_vrw), k.random_walk)
    return Q


def discretise(A: Array, Q: Array, duration: float, *, B: Array,
               nav_size: int) -> tuple[Array, Array]:
    """
    The second-order ``Phi`` and ``Q_d = (Phi Q Phi^T + Q) T / 2``.

    ``Phi = I + A + A^2 / 2`` but in the sensor columns, whose second-order term is
    ``A_nn B_ns / T`` (:func:`sensor_moments`; ``A_nn A_ns / 2`` only for an IMU at rest).
    What :func:`rins_core._filter_kernels.propagate_kernel` applies to ``P``, spelled out
    for a single step (tests, diagnostics).

    Parameters
    ----------
    A : (n, n) array, :func:`error_dynamics` (its sensor rows zero)
    Q : (n, n) array, :func:`process_noise`
    duration : float, s, ``T``
    B : (n, n) array, :func:`sensor_moments` (only its sensor columns are read)
    nav_size : int, the navigation states (:attr:`StateLayout.nav_size`)
    """
    r = nav_size
    Phi = np.eye(A.shape[0]) + A
    Phi[:, :r] += 0.5 * (A @ A[:, :r])
    Phi[:, r:] += A[:, :r] @ B[:r, r:] / duration
    return Phi, 0.5 * (Phi @ Q @ Phi.T + Q) * duration


@dataclass(frozen=True)
class UpdateResult:
    """
    What one measurement update did.

    Attributes
    ----------
    innovation : (m,) array, measurement residual before the update
    innovation_covariance : (m, m) array
    block_nis : (B,) array, the normalised innovation squared of each measurement block
        (:meth:`ErrorStateFilter.update`'s ``block_stops``; one block: the whole)
    """

    innovation: Array
    innovation_covariance: Array
    block_nis: Array

    @functools.cached_property
    def nis(self) -> float:
        """Normalised innovation squared, chi-square with m degrees of freedom if consistent."""
        if self.block_nis.shape[0] == 1:
            return float(self.block_nis[0])
        return float(self.innovation @ np.linalg.solve(self.innovation_covariance,
                                                       self.innovation))


class ErrorStateFilter:
    """
    The filter's error state ``x`` and covariance ``P`` (layout given).

    Parameters
    ----------
    layout : StateLayout
    P0 : (n, n) array, initial covariance (symmetric, positive semi-definite)
    """

    def __init__(self, layout: StateLayout, P0: ArrayLike) -> None:
        P = np.array(P0, dtype=np.float64)
        if P.shape != (layout.size, layout.size) or not np.all(np.isfinite(P)):
            raise FilterError(f'P0: expected a finite {layout.size}x{layout.size} matrix, '
                              f'got shape {P.shape}')
        if not np.allclose(P, P.T, rtol=0.0, atol=1e-12 * float(np.max(np.abs(P)) or 1.0)):
            raise FilterError('P0: not symmetric')
        self.layout = layout
        self.x = np.zeros(layout.size)
        self.P = np.ascontiguousarray(0.5 * (P + P.T))
        self._kernel = _kernel_layout(layout)
        # Transition and noise accumulated since P was last brought up to date (grouped
        # time updates, random-constant sensor states only).
        r = layout.nav_size
        self._M = np.eye(r, layout.size)
        # What _M is with nothing pending: made once.
        self._M_clear = np.eye(r, layout.size)
        self._M_clear.setflags(write=False)
        self._Q_acc = np.zeros((r, r))
        self._grouping = not np.any(self._kernel.random_walk)

    def propagation_arguments(self) -> tuple[Array, Array, bool, IntArray, IntArray,
                                             IntArray, Array]:
        """
        The time update's own arrays, for a compiled loop that runs its kernels.

        ``M`` and ``Q_acc`` (the grouped updates' pending transition and noise, updated in
        place), whether the updates are grouped (random-constant sensor states), and the
        sensor states' ``triad``, ``term_i``, ``term_j`` and random walk.
        """
        k = self._kernel
        return (self._M, self._Q_acc, self._grouping, k.triad, k.term_i, k.term_j,
                k.random_walk)

    def predict(self, Phi: Array, Qd: Array) -> None:
        """Time update ``x = Phi x``, ``P = Phi P Phi^T + Q_d`` with a given transition."""
        self.x = Phi @ self.x
        P = Phi @ self.P @ Phi.T + Qd
        self.P = 0.5 * (P + P.T)

    def time_update(self, sums: ArrayLike, *, duration: float, latitude: ArrayLike,
                    v_e: ArrayLike, v_north: ArrayLike, height: float,
                    noise: ProcessNoise, apply: ArrayLike | None = None) -> Array:
        """
        Covariance time updates over ``E`` consecutive intervals (compiled, one call).

        The error state must be zero (closed loop: it is, between updates). With ``apply``
        (and sensor-error states without random walk) ``P`` itself is brought up to date
        only after the intervals marked; in between the transitions and the noise are
        accumulated (:func:`rins_core._filter_kernels.propagate_grouped_kernel`): the same
        covariance to round-off at the marked epochs, for less work. A measurement update
        needs ``P`` up to date (its epoch marked).

        Parameters
        ----------
        sums : (E, SUMS_SIZE) array, the intervals' sums (:meth:`IntervalSums.flat`)
        duration : float, s, each interval's length
        latitude, v_e, v_north : (E,) arrays, navigation state at each interval's end
        height : float, m
        noise : ProcessNoise

        apply : (E,) bool array or None, the intervals after which ``P`` is needed (None:
            all)

        Returns
        -------
        (E, n) array, ``sqrt(diag P)`` after each interval (NaN after those not applied)
        """
        return self._time_update(sums, duration=duration, latitude=latitude, v_e=v_e,
                                 v_north=v_north, height=height, noise=noise, apply=apply,
                                 keep=None)[0]

    def time_update_keeping(self, sums: ArrayLike, *, duration: float, latitude: ArrayLike,
                            v_e: ArrayLike, v_north: ArrayLike, height: float,
                            noise: ProcessNoise, apply: ArrayLike, keep: ArrayLike
                            ) -> tuple[Array, Array]:
        """
        :meth:`time_update` that also returns ``P`` after the intervals marked in ``keep``.

        The same numbers as one :meth:`time_update` per run of intervals up to each kept
        one with a copy of ``P`` after it, in one compiled call.

        Parameters
        ----------
        sums, duration, latitude, v_e, v_north, height, noise, apply : as :meth:`time_update`
        keep : (E,) bool array, the intervals after which ``P`` is returned (marked in
            ``apply`` too)

        Returns
        -------
        sigma : (E, n) array, as :meth:`time_update`
        P : (K, n, n) array, ``P`` after each of the ``K`` kept intervals, in order
        """
        return self._time_update(sums, duration=duration, latitude=latitude, v_e=v_e,
                                 v_north=v_north, height=height, noise=noise, apply=apply,
                                 keep=keep)

    def _time_update(self, sums: ArrayLike, *, duration: float, latitude: ArrayLike,
                     v_e: ArrayLike, v_north: ArrayLike, height: float, noise: ProcessNoise,
                     apply: ArrayLike | None, keep: ArrayLike | None
                     ) -> tuple[Array, Array]:
        if self.x.any():
            raise FilterError('time_update: the error state is not zero (feed it back first)')
        rows = np.ascontiguousarray(sums, dtype=np.float64).reshape(-1, SUMS_SIZE)
        E = rows.shape[0]
        n = self.layout.size
        sigma = np.full((E, n), np.nan)
        keep_mask = np.zeros(E, dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
        if keep_mask.shape != (E,):
            raise FilterError(f'time_update: keep {keep_mask.shape}: expected ({E},)')
        if apply is not None and np.any(keep_mask & ~np.asarray(apply, dtype=bool)):
            raise FilterError('time_update: keep marks an interval that apply does not (P is '
                              'not up to date there)')
        kept = np.empty((int(np.count_nonzero(keep_mask)), n, n))
        if E == 0:
            return sigma, kept
        k = self._kernel
        lat = np.ascontiguousarray(latitude, dtype=np.float64).reshape(E)
        ve = np.ascontiguousarray(v_e, dtype=np.float64).reshape(E)
        vn = np.ascontiguousarray(v_north, dtype=np.float64).reshape(E)
        gyro_arw = np.ascontiguousarray(noise.gyro_arw, dtype=np.float64)
        accel_vrw = np.ascontiguousarray(noise.accel_vrw, dtype=np.float64)
        if apply is not None and self._grouping:
            mask = np.asarray(apply, dtype=np.float64).reshape(E)
            propagate_grouped_kernel(
                self.P, self._M, self._Q_acc, rows, lat, ve, vn, float(height),
                float(duration), k.triad, k.term_i, k.term_j, gyro_arw, accel_vrw, mask, sigma,
                keep_mask.astype(np.float64), kept)
            return sigma, kept
        if not np.array_equal(self._M, np.eye(self.layout.nav_size, self.layout.size)):
            raise FilterError('time_update: grouped updates pending (apply the last one)')
        # P is up to date after every interval here: one call per run up to a kept one.
        start = 0
        for j, stop in enumerate([*(np.flatnonzero(keep_mask) + 1).tolist(), E]):
            if stop > start:
                propagate_epochs_kernel(
                    self.P, rows[start:stop], lat[start:stop], ve[start:stop],
                    vn[start:stop], float(height), float(duration), k.triad, k.term_i,
                    k.term_j, gyro_arw, accel_vrw, k.random_walk, sigma[start:stop])
            if j < kept.shape[0]:
                kept[j] = self.P
            start = stop
        return sigma, kept

    def update(self, residual: ArrayLike, H: ArrayLike, R: ArrayLike, *,
               block_stops: IntArray | None = None) -> UpdateResult:
        """
        Measurement update with ``residual = H x_true + noise`` (navigation minus measured).

        Joseph form, compiled (:func:`rins_core._filter_kernels.update_kernel`): a filter
        updates at every second of its alignment.

        Parameters
        ----------
        residual : (m,) array
        H : (m, n) array
        R : (m, m) array, measurement noise covariance
        block_stops : (B,) int array or None, the row after each block of independent
            measurements, whose NIS is wanted on its own (None: one block)
        """
        if not np.array_equal(self._M, self._M_clear):
            raise FilterError('update: grouped time updates pending (P is not up to date)')
        r = np.ascontiguousarray(residual, dtype=np.float64).reshape(-1)
        m = r.shape[0]
        Hm = np.ascontiguousarray(H, dtype=np.float64)
        Rm = np.ascontiguousarray(R, dtype=np.float64)
        if Hm.shape != (m, self.layout.size) or Rm.shape != (m, m):
            raise FilterError(f'update: residual {r.shape}, H {Hm.shape}, R {Rm.shape}: '
                              f'expected (m,), (m, {self.layout.size}), (m, m)')
        stops = np.array([m], dtype=np.int64) if block_stops is None else block_stops
        innovation = np.empty(m)
        S = np.empty((m, m))
        nis = np.empty(stops.shape[0])
        if not update_kernel(self.P, self.x, r, Hm, Rm, stops, innovation, S, nis):
            raise FilterError('update: the innovation covariance H P H^T + R is not positive '
                              f'definite (diagonal {np.diagonal(S).tolist()}): P or R is '
                              'broken')
        return UpdateResult(innovation=innovation, innovation_covariance=S, block_nis=nis)

    def reset(self) -> None:
        """Zero the error state after its feedback into the navigator (``P`` unchanged)."""
        self.x[:] = 0.0

    @property
    def sigma(self) -> Array:
        """Standard deviations, ``sqrt(diag P)``."""
        result: Array = np.sqrt(np.maximum(np.diagonal(self.P), 0.0))
        return result


# --------------------------------------------------------------------------- measurements

def velocity_n_measurement(n_states: int, *, vertical: bool = False) -> Array:
    """
    ``H`` of a velocity in ``n`` (zero velocity at mooring, or a velocity fix).

    E N; with ``vertical`` (a layout with the ``dv_U`` state) E N U.
    """
    H = np.zeros((3 if vertical else 2, n_states))
    H[0, DV_E] = 1.0
    H[1, DV_N] = 1.0
    if vertical:
        H[2, DV_U] = 1.0
    return H


def position_measurement(n_states: int) -> Array:
    """``H`` of a latitude / longitude fix (residual in rad)."""
    H = np.zeros((2, n_states))
    H[0, DLAT] = 1.0
    H[1, DLON] = 1.0
    return H


def position_noise(sigma_north: float, sigma_east: float, *, latitude: float,
                   height: float) -> Array:
    """Covariance (rad^2) of a fix whose North and East errors have these sigmas (m)."""
    return np.diag(position_noise_diagonal(sigma_north, sigma_east, latitude=latitude,
                                           height=height))


def position_noise_diagonal(sigma_north: float, sigma_east: float, *, latitude: float,
                            height: float) -> Array:
    """The diagonal of :func:`position_noise` (its only non-zero elements), (2,) rad^2."""
    return np.array(position_noise_kernel(sigma_north, sigma_east, latitude, height))


def velocity_b_measurement(n_states: int, C_b_n: ArrayLike, v_n: ArrayLike, *,
                           vertical: bool = False) -> Array:
    """
    ``H`` of a velocity measured in the vehicle frame ``b`` (log, DVL), 3 components.

    ``v_b_nav = C_n_b_true (I + [phi x]) (v_n + dv) ~ v_b + C_n_b dv - C_n_b [v_n x] phi``.

    Parameters
    ----------
    C_b_n : (..., 3, 3) array, navigation vehicle attitude
    v_n : (..., 3) array, m/s, navigation velocity
    vertical : bool, the layout has the ``dv_U`` state (:attr:`StateLayout.vertical`)

    Returns
    -------
    (..., 3, n_states) array
    """
    C_n_b = np.swapaxes(np.asarray(C_b_n, dtype=np.float64), -1, -2)
    H = np.zeros(C_n_b.shape[:-2] + (3, n_states))
    H[..., PHI] = -C_n_b @ skew(np.asarray(v_n, dtype=np.float64))
    H[..., DV] = C_n_b[..., :2]
    if vertical:
        H[..., DV_U] = C_n_b[..., 2]
    return H


def height_measurement(n_states: int) -> Array:
    """``H`` of a height reference (residual navigated minus measured height, m)."""
    H = np.zeros((1, n_states))
    H[0, DH] = 1.0
    return H


def vertical_velocity_rows(layout: StateLayout, sums: ArrayLike) -> Array:
    """
    Each interval's vertical velocity error per unit of each state (``E`` intervals).

    The Up row of ``dv' = C_m_n delta_f_m`` integrated over the interval: per accelerometer
    state with pairs ``(i, j)``, ``integral C_m_n[U, i] dt`` (bias) or ``integral
    C_m_n[U, i] f_m[j] dt``; 0 for the navigation and gyro states and for the
    :data:`VERTICAL_VELOCITY` state (which enters the measurement once, not per interval).
    The attitude term ``(f_n x
    phi)_U`` is left out: the specific force of a vehicle at rest is vertical, so it is
    second order in the level error (0.05 micro-g at 60 arcsec). So is the gravity error of a
    position error (5e-8 (m/s^2) per metre North). The sum of these rows over the intervals
    since the vertical channel started is ``G`` of :func:`vertical_velocity_block`: it is what
    ties the accelerometer scale factors to gravity, whose common part scales the measured
    gravity and no horizontal measurement sees.

    Parameters
    ----------
    layout : StateLayout
    sums : (E, SUMS_SIZE) array, the intervals' sums (:meth:`IntervalSums.flat`)

    Returns
    -------
    (E, n) array
    """
    rows = np.ascontiguousarray(sums, dtype=np.float64).reshape(-1, SUMS_SIZE)
    out = np.zeros((rows.shape[0], layout.size))
    up = 2
    for block in layout.blocks:
        if block.triad != ACCEL:
            continue
        start = layout.index(block.name).start
        for m, term in enumerate(block.terms):
            for i, j in term:
                column = (SUM_C + 3 * up + i if j is None
                          else SUM_C_DV + 9 * up + 3 * i + j)
                out[:, start + m] += rows[:, column]
    return out
