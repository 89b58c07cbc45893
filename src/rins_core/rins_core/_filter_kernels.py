"""
Compiled kernels of the error-state filter: interval sums, error dynamics, time update.

The one implementation of these steps (:mod:`rins_core.ins_filter` wraps them for single
calls): a 72 h run has 259200 filter epochs, so the per-epoch work has to run compiled and
many epochs per call. See :mod:`rins_core.ins_filter` for the equations.

Flat layouts
------------
Interval sums, one row of ``SUMS_SIZE`` numbers: ``integral C_m_n dt`` (9, row-major),
``integral C_m_n[a, i] w_m[j] dt`` (27, index ``9 + 9 a + 3 i + j``) and
``integral C_m_n[a, i] f_m[j] dt`` (27, index ``36 + 9 a + 3 i + j``), then the same 63
integrals weighted by the time since the interval's start, ``integral (t - t0) X dt``, at
``SUM_MOMENT + index`` (the first moments: the transition's second-order term, below), then
``integral f_n dt`` (3, E N U, at ``SUM_F_N``): the specific-force increment in ``n`` as the
strapdown's velocity update integrates it (:func:`rins_core.strapdown.specific_force_n`),
which the error dynamics take for ``f_n x phi``.

Bias-only states (no scale-factor or installation states) read ``integral C_m_n dt``, its
moments and ``integral f_n dt`` alone: only those are accumulated then (``full`` False), the
other entries are zero.

Sensor-error states (after the 7 navigation states, or 9 with the vertical channel
integrated: the kernels take the number from the array shapes), one row per state:
``triad`` (0 gyro, 1 accelerometer), ``term_i`` and ``term_j`` (one column per pair the
state acts through; ``i = -1`` marks an unused column, ``j = -1`` a bias) and the state's
random-walk density.
"""

import math

import numpy as np
from numpy.typing import NDArray

from rins_core._jit import jit, jit_inline
from rins_core.earth import (
    E2,
    GAMMA_EQUATOR,
    M_RATIO,
    OMEGA_IE,
    SOMIGLIANA_K,
    A,
    F,
    radii_kernel,
    vertical_gravity_gradient,
)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
Dcm = tuple[float, float, float, float, float, float, float, float, float]
"""A row-major direction cosine matrix held as numbers (in registers inside a kernel)."""

SUM_C = 0
SUM_C_DTHETA = 9
SUM_C_DV = 36
SUM_MOMENT = 63
"""Offset of the first moments ``integral (t - t0) X dt`` of the 63 sums before it."""
SUM_F_N = 2 * SUM_MOMENT
"""Offset of ``integral f_n dt`` (3), the strapdown's specific-force increment in ``n``."""
SUMS_SIZE = SUM_F_N + 3
SUMS_ROWS = 32
"""Samples staged (:func:`stage_sample`) before their sums are taken (:func:`add_staged`): a
block small enough for the first-level cache (20 KiB), long enough to pay for the loop."""
STAGED = SUM_MOMENT
"""Column of a scratch row where the staged sample starts: ``q_m_n`` after it (4),
``dtheta``, ``dv`` (3 each); the columns before it take the increments of a pair of samples
or of one (:func:`pair_increments`, :func:`sample_increments`), and the column after it
their midpoint's time in the interval (:data:`T_MID`)."""
T_MID = STAGED + 10
SUMS_SCRATCH_WIDTH = T_MID + 1
"""A scratch row: the increments, then the staged sample (as :data:`STAGED` lists it)."""
NAV_STATES = 7
"""Navigation states with the vertical channel held (``rins_core.ins_filter.NAV_SIZE``)."""
NAV_STATES_VERTICAL = 9
"""With the vertical channel integrated: ``dv_U`` and ``dh`` follow (``DV_U``, ``DH``)."""
DV_U = 7
DH = 8

gravity_gradient = jit(vertical_gravity_gradient)
"""``-dg/dh`` (1/s^2) of :func:`rins_core.earth.vertical_gravity_gradient`, compiled."""


@jit
def gravity_latitude_derivative(latitude: float, height: float) -> float:
    """
    ``dg/dL`` (m/s^2 per rad) of :func:`rins_core.earth.normal_gravity_kernel`, exact.

    With ``s2 = sin^2 L``: ``g = gamma0(s2) c(s2, h)``, ``dg/dL = sin 2L (gamma0' c +
    gamma0 4 f h / a)``. About 0.045 m/s^2 per rad at 30 deg: 7e-9 m/s^2 per metre North,
    which a few km of latitude error after hours of pure inertial navigation make a
    micro-g on the vertical channel.
    """
    s2 = math.sin(latitude) ** 2
    root = math.sqrt(1.0 - E2 * s2)
    gamma0 = GAMMA_EQUATOR * (1.0 + SOMIGLIANA_K * s2) / root
    d_gamma0 = GAMMA_EQUATOR * (SOMIGLIANA_K / root
                                + 0.5 * E2 * (1.0 + SOMIGLIANA_K * s2) / (root * root * root))
    correction = (1.0 - 2.0 / A * (1.0 + F + M_RATIO - 2.0 * F * s2) * height
                  + 3.0 / (A * A) * height * height)
    return math.sin(2.0 * latitude) * (d_gamma0 * correction + gamma0 * 4.0 * F * height / A)


@jit_inline
def dcm_of(q: tuple[float, float, float, float]) -> Dcm:
    """The row-major ``C_m_n`` of the unit quaternion ``(x, y, z, w)``."""
    x, y, z, w = q
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
            2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
            2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y))


@jit_inline
def _attitude_increments(rows: Array, row: int, C: Dcm, duration: float,
                         dtheta: tuple[float, float, float], dv: tuple[float, float, float],
                         full: bool) -> None:
    """
    ``C`` times ``duration``, ``dtheta`` and ``dv``, into ``rows[row]`` in the sums' layout.

    The one attitude of a sample or a pair by the midpoint rule (:func:`sample_increments`,
    :func:`pair_increments`); without ``full``, ``C`` times ``duration`` alone. Inlined
    although it takes an array: as a call it cost 9 ns a sample more (the attitude passed
    through memory); the array's reference count costs nothing measurable here.
    """
    for m in range(9):
        rows[row, SUM_C + m] = C[m] * duration
    if not full:
        return
    t0, t1, t2 = dtheta
    v0, v1, v2 = dv
    for m in range(9):
        c = C[m]
        base = SUM_C_DTHETA + 3 * m
        rows[row, base] = c * t0
        rows[row, base + 1] = c * t1
        rows[row, base + 2] = c * t2
        base = SUM_C_DV + 3 * m
        rows[row, base] = c * v0
        rows[row, base + 1] = c * v1
        rows[row, base + 2] = c * v2


@jit
def sample_increments(rows: Array, row: int, before: Dcm,
                      q_new: tuple[float, float, float, float],
                      dtheta: tuple[float, float, float], dv: tuple[float, float, float],
                      dt: float, full: bool) -> None:
    """
    One sample's increments of the 63 interval sums, into ``rows[row]``, taken alone.

    The mean of the attitudes at the sample's two ends times ``dt``, ``dtheta`` or ``dv``:
    for the last sample of an interval of odd length, which has no partner for
    :func:`pair_increments` (whose rule and accuracy it shares, to a factor of order one).

    Parameters
    ----------
    rows : (R, >= SUM_MOMENT) array; ``rows[row, :SUM_MOMENT]`` is written, in the layout of
        the sums (``full``), else ``rows[row, :SUM_C_DTHETA]``
    row : int
    before : ``C_m_n`` before the sample, row-major (:func:`dcm_of`)
    q_new : ``q_m_n`` after the sample, ``(x, y, z, w)``
    dtheta, dv : the sample's (compensated) increments in ``m``, rad and m/s
    dt : float, s
    full : bool, all sums; False: only ``integral C_m_n dt`` (with ``integral f_n dt``
        all that bias-only states need); the increments are then not read
    """
    # The attitudes as numbers, not arrays: they stay in registers across the kernel's loop.
    after = dcm_of(q_new)
    mid = (0.5 * (before[0] + after[0]), 0.5 * (before[1] + after[1]),
           0.5 * (before[2] + after[2]), 0.5 * (before[3] + after[3]),
           0.5 * (before[4] + after[4]), 0.5 * (before[5] + after[5]),
           0.5 * (before[6] + after[6]), 0.5 * (before[7] + after[7]),
           0.5 * (before[8] + after[8]))
    _attitude_increments(rows, row, mid, dt, dtheta, dv, full)


@jit
def pair_increments(rows: Array, row: int, q_mid: tuple[float, float, float, float],
                    dtheta: tuple[float, float, float], dv: tuple[float, float, float],
                    dt: float, full: bool) -> None:
    """
    Two consecutive samples' increments of the 63 interval sums, into ``rows[row]``.

    The midpoint rule over the pair: the attitude at the tick between the two samples
    (``q_mid``, after the first) times ``2 dt`` and times the pair's summed increments
    (``dtheta``, ``dv``). :func:`add_increments` adds them to the sums, a block of pairs at a
    time: one loop over a row, which the compiler vectorises, instead of 126 scalar loads and
    stores. The pairs start at even places of the interval, so that the sums do not depend on
    how the samples are split into calls.

    Second order, which is enough: these sums only multiply error states (a sensor's bias,
    scale factor or misalignment), and for an IMU turning at ``w`` the rule's error is about
    ``(2 w dt)^2 / 24 = (w dt)^2 / 6`` of a sum across the turn (1.6e-6 at 18 deg/s and
    100 Hz, 0.2e-6 at zha16's 6 deg/s: a relative error of those states' effect), as for
    the mean of the attitudes at one sample's two ends, at half the work. The one integral
    the filter needs to the last micro-g, the specific force in ``n`` (``f_n x phi`` and a
    calibration's vertical velocity), is not taken from these sums but from the strapdown's
    velocity update (:data:`SUM_F_N`).

    Parameters
    ----------
    rows : (R, >= SUM_MOMENT) array; ``rows[row, :SUM_MOMENT]`` is written, in the layout of
        the sums (``full``), else ``rows[row, :SUM_C_DTHETA]``
    row : int
    q_mid : ``q_m_n`` after the first sample, ``(x, y, z, w)``
    dtheta, dv : the two samples' (compensated) increments in ``m``, summed, rad and m/s
    dt : float, s, a sample's
    full : bool, as :func:`sample_increments`
    """
    _attitude_increments(rows, row, dcm_of(q_mid), 2.0 * dt, dtheta, dv, full)


@jit
def add_increments(acc: Array, rows: Array, n: int, dt: float, full: bool) -> None:
    """
    Add the increments of ``n`` rows (:func:`pair_increments`, :func:`sample_increments`).

    Each increment ``x`` of sum ``m`` adds to it and ``t_mid x`` to its first moment,
    ``t_mid`` the time of the row's midpoint from the interval's start (column
    :data:`T_MID`, in samples; the midpoint rule). ``full`` as :func:`sample_increments`
    (False: ``integral C_m_n dt`` alone).
    """
    # A constant trip count in each branch, which the compiler vectorises whole.
    if full:
        for k in range(n):
            t_mid = rows[k, T_MID] * dt
            for m in range(SUM_MOMENT):
                x = rows[k, m]
                acc[m] += x
                acc[SUM_MOMENT + m] += t_mid * x
    else:
        for k in range(n):
            t_mid = rows[k, T_MID] * dt
            for m in range(SUM_C_DTHETA):
                x = rows[k, m]
                acc[m] += x
                acc[SUM_MOMENT + m] += t_mid * x


@jit_inline
def stage_sample(scratch: Array, row: int, q_new: tuple[float, float, float, float],
                 dtheta: tuple[float, float, float], dv: tuple[float, float, float],
                 full: bool) -> None:
    """
    Keep what a sample's sums need in ``scratch[row]`` (arguments as :func:`sample_increments`).

    The strapdown's loop only stores its numbers here: the sums' own work, with its many
    live values, runs later in a loop of its own (:func:`add_staged`), instead of spilling
    the navigation's state at every sample. Without ``full`` the attitude alone.
    """
    scratch[row, STAGED], scratch[row, STAGED + 1] = q_new[0], q_new[1]
    scratch[row, STAGED + 2], scratch[row, STAGED + 3] = q_new[2], q_new[3]
    if not full:
        return
    for i in range(3):
        scratch[row, STAGED + 4 + i] = dtheta[i]
        scratch[row, STAGED + 7 + i] = dv[i]


@jit
def add_staged(acc: Array, scratch: Array, n: int, position: int, dt: float, full: bool,
               before: Dcm) -> Dcm:
    """
    Add the sums of the ``n`` samples staged in ``scratch`` (:func:`stage_sample`) to ``acc``.

    ``position``: samples of the interval before the first; ``before``: ``C_m_n`` before the
    first. A sample at an even place with a staged successor is taken with it
    (:func:`pair_increments`), any other alone (:func:`sample_increments`): callers keep a
    sample at an even place back until its successor comes, unless it ends its interval.
    Returns ``C_m_n`` after the last (the next block's ``before``).
    """
    r = 0
    out = 0
    while r < n:
        place = position + r
        q = (scratch[r, STAGED], scratch[r, STAGED + 1], scratch[r, STAGED + 2],
             scratch[r, STAGED + 3])
        if place % 2 == 0 and r + 1 < n:
            if full:
                dtheta = (scratch[r, STAGED + 4] + scratch[r + 1, STAGED + 4],
                          scratch[r, STAGED + 5] + scratch[r + 1, STAGED + 5],
                          scratch[r, STAGED + 6] + scratch[r + 1, STAGED + 6])
                dv = (scratch[r, STAGED + 7] + scratch[r + 1, STAGED + 7],
                      scratch[r, STAGED + 8] + scratch[r + 1, STAGED + 8],
                      scratch[r, STAGED + 9] + scratch[r + 1, STAGED + 9])
            else:
                # Only the attitude was staged (stage_sample): the increments are not read.
                dtheta = dv = (0.0, 0.0, 0.0)
            pair_increments(scratch, out, q, dtheta, dv, dt, full)
            scratch[out, T_MID] = place + 1.0
            r += 2
        else:
            if r > 0:
                before = dcm_of((scratch[r - 1, STAGED], scratch[r - 1, STAGED + 1],
                                 scratch[r - 1, STAGED + 2], scratch[r - 1, STAGED + 3]))
            if full:
                dtheta = (scratch[r, STAGED + 4], scratch[r, STAGED + 5],
                          scratch[r, STAGED + 6])
                dv = (scratch[r, STAGED + 7], scratch[r, STAGED + 8], scratch[r, STAGED + 9])
            else:
                dtheta = dv = (0.0, 0.0, 0.0)
            sample_increments(scratch, out, before, q, dtheta, dv, dt, full)
            scratch[out, T_MID] = place + 0.5
            r += 1
        out += 1
    add_increments(acc, scratch, out, dt, full)
    last = n - 1
    return dcm_of((scratch[last, STAGED], scratch[last, STAGED + 1], scratch[last, STAGED + 2],
                   scratch[last, STAGED + 3]))


@jit
def flush_staged(acc: Array, scratch: Array, staged: int, position: int, dt: float,
                 full: bool, before: Dcm, interval_end: bool) -> tuple[Dcm, int]:
    """
    :func:`add_staged` for the ``staged`` samples, but one at an even place kept back.

    Unless the block ends its interval (``interval_end``), a last sample at an even place of
    the interval waits in row 0 for its successor, its pair (:func:`pair_increments`): the
    sums are then the same however the samples come in blocks and calls. Returns ``C_m_n``
    after the last sample added (``before`` if none) and the samples left staged (0 or 1).
    """
    keep = 1 if not interval_end and (position + staged - 1) % 2 == 0 else 0
    if staged > keep:
        before = add_staged(acc, scratch, staged - keep, position, dt, full, before)
    if keep:
        for c in range(STAGED, T_MID):
            scratch[0, c] = scratch[staged - 1, c]
    return before, keep


@jit
def interval_sums_kernel(q_start: Array, q: Array, dtheta_m: Array, dv_m: Array, dt: float,
                         position: int, interval: int, acc: Array, out: Array,
                         full: bool) -> int:
    """
    The interval sums of ``N`` samples of given attitudes (the strapdown's stages).

    The samples pair from even places of the interval (``position`` even, as the strapdown's
    blocks start); the last of them, at an even place, is taken alone, as the last of an
    interval.

    Without a strapdown there is no ``integral f_n dt``: its entries (:data:`SUM_F_N`) of
    ``acc`` are left as they are, and copied into ``out`` with the rest.

    Parameters
    ----------
    q_start : (4,) array, ``q_m_n`` before the first sample
    q : (N, 4) array, ``q_m_n`` after each sample
    dtheta_m, dv_m : (N, 3) arrays, the samples' increments (rad, m/s)
    dt : float, s
    position : int, samples of the current interval already in ``acc`` (0 .. interval-1)
    interval : int, samples per interval
    acc : (SUMS_SIZE,) array, the running sums of the current interval (updated)
    out : (E, SUMS_SIZE) array, the sums of each interval completed here
    full : bool, as :func:`sample_increments`

    Returns
    -------
    int, rows written (completed intervals)
    """
    written = 0
    scratch = np.empty((SUMS_ROWS, SUMS_SCRATCH_WIDTH))
    staged = 0
    C = dcm_of((q_start[0], q_start[1], q_start[2], q_start[3]))
    for k in range(q.shape[0]):
        t = (dtheta_m[k, 0], dtheta_m[k, 1], dtheta_m[k, 2])
        v = (dv_m[k, 0], dv_m[k, 1], dv_m[k, 2])
        stage_sample(scratch, staged, (q[k, 0], q[k, 1], q[k, 2], q[k, 3]), t, v, full)
        staged += 1
        position += 1
        if staged == SUMS_ROWS or position == interval:
            C, staged = flush_staged(acc, scratch, staged, position - staged, dt, full, C,
                                     position == interval)
        if position == interval:
            for m in range(SUMS_SIZE):
                out[written, m] = acc[m]
                acc[m] = 0.0
            written += 1
            position = 0
    # The samples end here: the last is taken alone if it has no pair.
    if staged > 0:
        add_staged(acc, scratch, staged, position - staged, dt, full, C)
    return written


@jit
def error_dynamics_kernel(A: Array, sums: Array, T: float, latitude: float, height: float,
                          v_e: float, v_north: float, triad: IntArray, term_i: IntArray,
                          term_j: IntArray) -> None:
    """
    Fill ``A = integral F dt``; see :mod:`rins_core.ins_filter`.

    Writes the same entries every call (the others must be zero, as in a fresh array). With
    ``n - len(triad)`` navigation states 9 instead of 7 the vertical rows and columns
    (``dv_U``, ``dh``) are written too; the entries of the held layout are computed the
    same way either way.

    Parameters
    ----------
    A : (n, n) array
    sums : (SUMS_SIZE,) array, the interval sums
    T : float, s, interval duration
    latitude, height : rad, m; v_e, v_north : m/s, the navigation state (slow terms)
    triad : (n - 7,) int array; term_i, term_j : (n - 7, pairs) int arrays, the
        sensor-error states
    """
    r = A.shape[0] - triad.shape[0]
    vertical = r == NAV_STATES_VERTICAL
    R_M, R_N = radii_kernel(latitude)
    rm = R_M + height
    rn = R_N + height
    s = math.sin(latitude)
    c = math.cos(latitude)
    t = s / c
    w0 = -v_north / rm
    w1 = OMEGA_IE * c + v_e / rn
    w2 = OMEGA_IE * s + v_e * t / rn
    # -[w_in x] T
    A[0, 1] = w2 * T
    A[0, 2] = -w1 * T
    A[1, 0] = -w2 * T
    A[1, 2] = w0 * T
    A[2, 0] = w1 * T
    A[2, 1] = -w0 * T
    # delta w_in_n from the velocity and latitude errors.
    A[0, 4] = -T / rm
    A[1, 3] = T / rn
    A[2, 3] = t * T / rn
    A[1, 5] = -OMEGA_IE * s * T
    A[2, 5] = (OMEGA_IE * c + v_e / (c * c * rn)) * T
    # f_n x phi with integral f_n dt, horizontal rows.
    f0, f1, f2 = sums[SUM_F_N], sums[SUM_F_N + 1], sums[SUM_F_N + 2]
    A[3, 1] = -f2
    A[3, 2] = f1
    A[4, 0] = f2
    A[4, 2] = -f0
    # Coriolis: -(2 w_ie + w_en) x dv - (2 dw_ie + dw_en) x v, horizontal (as the strapdown).
    a_up = 2.0 * OMEGA_IE * s + v_e * t / rn
    d_aup_dlat = 2.0 * OMEGA_IE * c + v_e / (c * c * rn)
    A[3, 3] = v_north * t / rn * T
    A[3, 4] = a_up * T
    A[3, 5] = v_north * d_aup_dlat * T
    A[4, 3] = (-a_up - v_e * t / rn) * T
    A[4, 5] = -v_e * d_aup_dlat * T
    A[5, 4] = T / rm
    A[6, 3] = T / (rn * c)
    A[6, 5] = v_e * t / (rn * c) * T
    if vertical:
        # The Up rows: dv_U' = (f_n x phi)_U + (C_m_n delta_f_m)_U - ((2 w_ie + w_en) x dv)_U
        # - ((2 dw_ie + dw_en) x v_n)_U - dg/dL dL + omega_s^2 dh, dh' = dv_U (v_U = 0 in the
        # slow terms).
        a_north = 2.0 * OMEGA_IE * c + v_e / rn
        A[DV_U, 0] = -f1
        A[DV_U, 1] = f0
        # -((2 w_ie + w_en) x dv)_U and -(dw_en x v_n)_U of the horizontal velocity errors.
        A[DV_U, 3] = (a_north + v_e / rn) * T
        A[DV_U, 4] = 2.0 * v_north / rm * T
        A[DV_U, 5] = (-2.0 * OMEGA_IE * s * v_e
                      - gravity_latitude_derivative(latitude, height)) * T
        A[DV_U, DH] = gravity_gradient(latitude, height) * T
        A[DH, DV_U] = T
        # Coriolis of dv_U in the horizontal rows: -(2 w_ie + w_en) x (0, 0, dv_U).
        A[3, DV_U] = -a_north * T
        A[4, DV_U] = -v_north / rm * T
        # The height in the radii: transport rate and position rates.
        A[0, DH] = v_north / (rm * rm) * T
        A[1, DH] = -v_e / (rn * rn) * T
        A[2, DH] = -v_e * t / (rn * rn) * T
        A[5, DH] = -v_north / (rm * rm) * T
        A[6, DH] = -v_e / (rn * rn * c) * T
    _sensor_columns(A, sums, T, triad, term_i, term_j, False)


@jit
def sensor_moments_kernel(B: Array, sums: Array, T: float, triad: IntArray, term_i: IntArray,
                          term_j: IntArray) -> None:
    """
    Fill the sensor columns of ``B = integral (T - s) F(s) ds`` (navigation rows).

    With ``A_nn`` the interval's navigation block the transition's second-order term of the
    sensor columns is ``integral F_nn(t) integral_0^t F_ns(s) ds dt = (A_nn / T) B_ns`` when
    ``F_nn`` is taken constant over the interval (its turning part is the sensor columns';
    the navigation block's own terms are slow at rest). ``A_nn A_ns / 2``, the same with
    the IMU at its mean attitude, is this for a constant ``F_ns`` (``B_ns = A_ns T / 2``).
    Only the sensor columns are written (the same entries as :func:`error_dynamics_kernel`).

    Parameters
    ----------
    B : (n, n) array
    sums : (SUMS_SIZE,) array, the interval sums with their first moments
    T : float, s, interval duration
    triad, term_i, term_j : the sensor-error states, as :func:`error_dynamics_kernel`
    """
    _sensor_columns(B, sums, T, triad, term_i, term_j, True)


@jit
def _sensor_columns(A: Array, sums: Array, T: float, triad: IntArray, term_i: IntArray,
                    term_j: IntArray, moment: bool) -> None:
    """
    The sensor columns of ``integral F dt`` (``moment`` False) or of ``integral (T - s) F ds``.

    The weighted integral is ``T integral X dt - integral (t - t0) X dt`` of each sum ``X``.
    """
    r = A.shape[0] - triad.shape[0]
    vertical = r == NAV_STATES_VERTICAL
    for m in range(triad.shape[0]):
        col = r + m
        for a in range(5):
            A[a, col] = 0.0
        if vertical:
            A[DV_U, col] = 0.0
        for p in range(term_i.shape[1]):
            i = term_i[m, p]
            j = term_j[m, p]
            if i < 0:
                continue
            for a in range(3):
                if j < 0:
                    index = SUM_C + 3 * a + i
                elif triad[m] == 0:
                    index = SUM_C_DTHETA + 9 * a + 3 * i + j
                else:
                    index = SUM_C_DV + 9 * a + 3 * i + j
                effect = sums[index]
                if moment:
                    effect = T * effect - sums[SUM_MOMENT + index]
                if triad[m] == 0:
                    A[a, col] -= effect
                elif a < 2:
                    A[3 + a, col] += effect
                elif vertical:
                    A[DV_U, col] += effect


@jit
def process_noise_kernel(Q: Array, sums: Array, T: float, gyro_arw: Array, accel_vrw: Array,
                         random_walk: Array) -> None:
    """
    Fill the continuous noise covariance ``G Q G^T`` (the entries it does not write zero).

    The interval mean of ``C_m_n diag(N^2) C_m_n^T``. Its isotropic part, the mean ``N^2``
    of the three axes, is that times ``I`` exactly; the rest (axes with different noise)
    uses the interval mean ``C = integral C_m_n dt / T``, which a turning IMU shrinks by
    about ``1 - a^2 / 6`` for a turn ``a`` per interval (0.1 rad at 6 deg/s and 1 s).
    With the vertical channel integrated (``n - len(random_walk)`` navigation states 9) the
    accelerometer noise acts on ``dv_U`` too.
    """
    r = Q.shape[0] - random_walk.shape[0]
    vertical = r == NAV_STATES_VERTICAL
    g_mean = (gyro_arw[0]**2 + gyro_arw[1]**2 + gyro_arw[2]**2) / 3.0
    v_mean = (accel_vrw[0]**2 + accel_vrw[1]**2 + accel_vrw[2]**2) / 3.0
    for a in range(3):
        for b in range(3):
            g = g_mean if a == b else 0.0
            v = v_mean if a == b else 0.0
            for i in range(3):
                cc = sums[SUM_C + 3 * a + i] * sums[SUM_C + 3 * b + i] / (T * T)
                g += cc * (gyro_arw[i] * gyro_arw[i] - g_mean)
                v += cc * (accel_vrw[i] * accel_vrw[i] - v_mean)
            Q[a, b] = g
            if a < 2 and b < 2:
                Q[3 + a, 3 + b] = v
            elif vertical:
                Q[3 + a if a < 2 else DV_U, 3 + b if b < 2 else DV_U] = v
    for m in range(random_walk.shape[0]):
        Q[r + m, r + m] = random_walk[m] * random_walk[m]


@jit
def propagate_kernel(P: Array, A: Array, B: Array, Q: Array, T: float, work: Array) -> None:
    """
    ``P <- Phi P Phi^T + (Phi Q Phi^T + Q) T / 2``, symmetrised, ``Phi`` second order.

    Written for the filter's structure: the sensor-error states are random constants or
    random walks, so the rows of ``A`` below the ``NAV_STATES`` navigation states are zero
    and ``Phi = [[Phi_nn, Phi_ns], [0, I]]`` with ``Phi_nn = I + A_nn + A_nn^2 / 2``,
    ``Phi_ns = A_ns + A_nn B_ns / T`` (:func:`sensor_moments_kernel`; ``A_nn A_ns / 2``
    when the IMU stands still), and ``Q`` has a navigation block and a diagonal.
    With ``M = P + Q T / 2``: ``P_nn <- (Phi M)_nn Phi_nn^T + (Phi M)_ns Phi_ns^T +
    Q_nn T / 2``, ``P_ns <- (Phi M)_ns``, ``P_ss <- P_ss + Q_ss T``: some ``7 n^2``
    multiplications instead of the dense ``3 n^3``.

    Parameters
    ----------
    P : (n, n) array, updated in place
    A : (n, n) array, only its first ``NAV_STATES`` rows are read
    B : (n, n) array, ``integral (T - s) F ds``: only the sensor columns of its navigation
        rows are read
    Q : (n, n) array, only its navigation block and diagonal are read
    T : float, s
    work : (r, n) scratch array, ``r`` the number of navigation states (7 or 9): the
        transition's navigation rows
    """
    n = P.shape[0]
    r = work.shape[0]
    h = 0.5 * T
    _transition_rows(A, B, T, work, np.empty((r, n)), np.empty(n))
    # M = P + Q T / 2 where Q is non-zero: the navigation block and the diagonal.
    half_Q = np.empty((r, r))
    for i in range(r):
        for j in range(r):
            half_Q[i, j] = h * Q[i, j]
            P[i, j] += half_Q[i, j]
    for i in range(r, n):
        P[i, i] += h * Q[i, i]
    # P_nn <- (Phi M) Phi^T + Q_nn T / 2, symmetrised, and P_ns <- (Phi M)_ns.
    _apply_transition(P, work, half_Q)
    # P_ss gains the second Q T / 2.
    for i in range(r, n):
        P[i, i] += h * Q[i, i]


@jit
def propagate_epochs_kernel(
    P: Array, sums: Array, latitude: Array, v_e: Array, v_north: Array, height: float,
    T: float, triad: IntArray, term_i: IntArray, term_j: IntArray, gyro_arw: Array,
    accel_vrw: Array, random_walk: Array, out_sigma: Array,
) -> None:
    """
    Time updates of ``P`` over ``E`` consecutive intervals; the sigma after each.

    Parameters
    ----------
    P : (n, n) array, updated in place
    sums : (E, SUMS_SIZE) array, each interval's sums
    latitude, v_e, v_north : (E,) arrays, navigation state at each interval's end
    height : float, m
    T : float, s, interval duration
    triad, term_i, term_j, random_walk : the sensor-error states
    gyro_arw, accel_vrw : (3,) arrays, process noise
    out_sigma : (E, n) array, ``sqrt(diag P)`` after each update
    """
    n = P.shape[0]
    A = np.zeros((n, n))
    B = np.zeros((n, n))
    Q = np.zeros((n, n))
    work = np.empty((n - triad.shape[0], n))
    for e in range(sums.shape[0]):
        # Every entry the kernels write is rewritten each time; the rest stays zero.
        error_dynamics_kernel(A, sums[e], T, latitude[e], height, v_e[e], v_north[e], triad,
                              term_i, term_j)
        sensor_moments_kernel(B, sums[e], T, triad, term_i, term_j)
        process_noise_kernel(Q, sums[e], T, gyro_arw, accel_vrw, random_walk)
        propagate_kernel(P, A, B, Q, T, work)
        for r in range(n):
            out_sigma[e, r] = math.sqrt(max(P[r, r], 0.0))


@jit
def _transition_rows(A: Array, B: Array, T: float, Phi: Array, AB: Array, acc: Array) -> None:
    """
    The navigation rows of the second-order transition (the sensor rows of ``A`` are zero).

    ``Phi_nn = I + A_nn + A_nn^2 / 2`` and ``Phi_ns = A_ns + A_nn B_ns / T``
    (:func:`propagate_kernel`): both products are ``A_nn [A_nn B_ns]``, formed row by row
    (:func:`_row_times`). ``AB`` (``Phi``'s shape) and ``acc`` (``n``): scratch, the caller's,
    so that an epoch allocates nothing.
    """
    n = A.shape[0]
    r = Phi.shape[0]
    for k in range(r):
        for j in range(r):
            AB[k, j] = A[k, j]
        for j in range(r, n):
            AB[k, j] = B[k, j]
    for i in range(r):
        _row_times(A, i, AB, acc)
        for j in range(r):
            Phi[i, j] = A[i, j] + 0.5 * acc[j]
        for j in range(r, n):
            Phi[i, j] = A[i, j] + acc[j] / T
        Phi[i, i] += 1.0


@jit
def _row_times(X: Array, i: int, Y: Array, out: Array) -> None:
    """
    ``out = X[i, :r] @ Y[:r]`` (``r`` the rows of ``Y``), summed over ``k`` in order.

    Row by row (``out += X[i, k] Y[k]``, which compiles to vector instructions) instead of
    a dot product per entry: each entry is the same sum in the same order, so the same bits.
    A zero ``X[i, k]`` is skipped: a sum that starts at +0 never holds -0, so leaving out a
    term that is +-0 changes nothing (a transition row is mostly zeros).
    """
    out[:] = 0.0
    for k in range(Y.shape[0]):
        x = X[i, k]
        if x != 0.0:
            for j in range(Y.shape[1]):
                out[j] += x * Y[k, j]


@jit
def propagate_grouped_kernel(
    P: Array, M: Array, Q_acc: Array, sums: Array, latitude: Array, v_e: Array,
    v_north: Array, height: float, T: float, triad: IntArray, term_i: IntArray,
    term_j: IntArray, gyro_arw: Array, accel_vrw: Array, apply: Array, out_sigma: Array,
    keep: Array, out_P: Array,
) -> None:
    """
    Time updates over ``E`` intervals with the covariance updated only where ``apply`` says.

    For sensor-error states that are random constants (no random walk): between the epochs
    that need ``P`` the transitions are multiplied into ``M`` (``M <- Phi M``, its sensor
    rows stay ``[0 I]``) and the discretised noise into ``Q_acc`` (``Q_acc <- Phi Q_acc
    Phi^T + Q_d``, which stays in the navigation block); at an applying epoch
    ``P <- M P M^T + Q_acc`` and both restart. This is the recursion ``P <- Phi P Phi^T +
    Q_d`` of :func:`propagate_kernel` regrouped (equal to round-off), at a fraction of its
    cost: the product of two transitions costs about ``2 * 7^2 n`` multiplications, a
    propagation of ``P`` about ``7 n^2``.

    Parameters
    ----------
    P : (n, n) array, updated in place at the applying epochs
    M : (NAV_STATES, n) array, the navigation rows of the transition accumulated since ``P``
        was last updated (identity to start), carried between calls
    Q_acc : (NAV_STATES, NAV_STATES) array, the noise accumulated likewise (zero to start)
    sums, latitude, v_e, v_north, height, T, triad, term_i, term_j, gyro_arw, accel_vrw :
        as :func:`propagate_epochs_kernel`
    apply : (E,) array of 0/1, update ``P`` after this interval
    out_sigma : (E, n) array, ``sqrt(diag P)`` after each applying interval (other rows
        are left as they are)
    keep : (E,) array of 0/1, copy ``P`` into ``out_P`` after this interval (applying
        intervals only: elsewhere ``P`` is not up to date)
    out_P : (K, n, n) array, ``P`` after each kept interval in order (``K`` of them), so
        that a caller keeping covariances needs no call per kept one
    """
    n = P.shape[0]
    r = n - triad.shape[0]
    kept = 0
    A = np.zeros((n, n))
    B = np.zeros((n, n))
    Q = np.zeros((n, n))
    Phi = np.empty((r, n))
    new_M = np.empty((r, n))
    X = np.empty((r, r))
    no_walk = np.zeros(n - r)
    W = np.empty((r, r))
    row = np.empty(n)
    AB = np.empty((r, n))
    h = 0.5 * T
    for e in range(sums.shape[0]):
        error_dynamics_kernel(A, sums[e], T, latitude[e], height, v_e[e], v_north[e], triad,
                              term_i, term_j)
        sensor_moments_kernel(B, sums[e], T, triad, term_i, term_j)
        process_noise_kernel(Q, sums[e], T, gyro_arw, accel_vrw, no_walk)
        _transition_rows(A, B, T, Phi, AB, row)
        # M <- Phi M: [Phi_nn M_nn, Phi_nn M_ns + Phi_ns].
        for i in range(r):
            _row_times(Phi, i, M, row)
            for j in range(r):
                new_M[i, j] = row[j]
            for j in range(r, n):
                new_M[i, j] = row[j] + Phi[i, j]
        for i in range(r):
            for j in range(n):
                M[i, j] = new_M[i, j]
        # Q_acc <- Phi_nn (Q_acc + Q T / 2) Phi_nn^T + Q T / 2.
        for i in range(r):
            for j in range(r):
                W[i, j] = Q_acc[i, j] + h * Q[i, j]
        for i in range(r):
            _row_times(Phi, i, W, X[i])
        for i in range(r):
            for j in range(i, r):
                a = 0.0
                b = 0.0
                for k in range(r):
                    a += X[i, k] * Phi[j, k]
                    b += X[j, k] * Phi[i, k]
                value = 0.5 * (a + b) + h * Q[i, j]
                Q_acc[i, j] = value
                Q_acc[j, i] = value
        if apply[e]:
            _apply_transition(P, M, Q_acc)
            for i in range(r):
                for j in range(n):
                    M[i, j] = 1.0 if i == j else 0.0
                for j in range(r):
                    Q_acc[i, j] = 0.0
            for i in range(n):
                out_sigma[e, i] = math.sqrt(max(P[i, i], 0.0))
            if keep[e]:
                for i in range(n):
                    for j in range(n):
                        out_P[kept, i, j] = P[i, j]
                kept += 1


@jit
def _apply_transition(P: Array, M: Array, Q_acc: Array) -> None:
    """``P <- M P M^T + Q_acc``, ``M = [[M_nn, M_ns], [0, I]]``, ``Q_acc`` in the nn block."""
    n = P.shape[0]
    r = M.shape[0]
    PM = np.empty((r, n))
    for i in range(r):
        _row_times(M, i, P, PM[i])
    for i in range(r):
        for j in range(i, r):
            a = 0.0
            b = 0.0
            for k in range(n):
                a += PM[i, k] * M[j, k]
                b += PM[j, k] * M[i, k]
            value = 0.5 * (a + b) + Q_acc[i, j]
            P[i, j] = value
            P[j, i] = value
    for i in range(r):
        for j in range(r, n):
            P[i, j] = PM[i, j]
            P[j, i] = PM[i, j]


# --------------------------------------------------------------------------- measurement update

@jit
def _cholesky(S: Array, a: int, b: int, L: Array) -> bool:
    """``L L^T = S[a:b, a:b]`` in ``L[:b-a, :b-a]``; False unless positive definite (or NaN)."""
    m = b - a
    for i in range(m):
        for j in range(i + 1):
            s = S[a + i, a + j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                # Also false for NaN: a garbage S stops the update, it does not spread.
                if not s > 0.0:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
        for j in range(i + 1, m):
            L[i, j] = 0.0
    return True


@jit
def _cholesky_solve(L: Array, m: int, y: Array) -> None:
    """``y <- (L L^T)^-1 y`` for the first ``m`` entries (``L`` from :func:`_cholesky`)."""
    for i in range(m):
        s = y[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    for i in range(m - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, m):
            s -= L[k, i] * y[k]
        y[i] = s / L[i, i]


@jit
def update_kernel(P: Array, x: Array, residual: Array, H: Array, R: Array, block_stops: IntArray,
                  innovation: Array, S: Array, nis: Array) -> bool:
    """
    One measurement update, in place: ``x``, ``P`` (Joseph form, symmetrised).

    ``innovation = residual - H x``, ``S = H P H^T + R``, ``K = P H^T S^-1``,
    ``x <- x + K innovation``, ``P <- (I - K H) P (I - K H)^T + K R K^T``. The products of
    the Joseph form are taken through ``H P`` (``m`` rows), which costs ``n^2 m`` rather than
    ``n^3``. ``nis[b]`` is the normalised innovation squared of the measurement block ending
    at row ``block_stops[b]`` (its own part of ``S``: the blocks' noises are independent).

    Returns False, with ``x`` and ``P`` untouched, unless ``S`` is positive definite.
    """
    n = P.shape[0]
    m = H.shape[0]
    HP = np.empty((m, n))
    for i in range(m):
        for j in range(n):
            HP[i, j] = 0.0
        for k in range(n):
            h = H[i, k]
            if h != 0.0:
                for j in range(n):
                    HP[i, j] += h * P[k, j]
    for i in range(m):
        s = residual[i]
        for k in range(n):
            s -= H[i, k] * x[k]
        innovation[i] = s
        for j in range(m):
            s = R[i, j]
            for k in range(n):
                s += HP[i, k] * H[j, k]
            S[i, j] = s
    L = np.empty((m, m))
    if not _cholesky(S, 0, m, L):
        return False
    # K^T = S^-1 H P (P symmetric), one column of it at a time.
    Kt = HP.copy()
    column = np.empty(m)
    for j in range(n):
        for i in range(m):
            column[i] = Kt[i, j]
        _cholesky_solve(L, m, column)
        for i in range(m):
            Kt[i, j] = column[i]
    for j in range(n):
        s = 0.0
        for i in range(m):
            s += Kt[i, j] * innovation[i]
        x[j] += s
    # (I - K H) P = P - K (H P), and (I - K H) P (I - K H)^T = that - (that H^T) K^T.
    IKHP = P.copy()
    for i in range(m):
        for r in range(n):
            k = Kt[i, r]
            for c in range(n):
                IKHP[r, c] -= k * HP[i, c]
    IKHPHt = np.zeros((n, m))
    for r in range(n):
        for i in range(m):
            s = 0.0
            for k in range(n):
                s += IKHP[r, k] * H[i, k]
            IKHPHt[r, i] = s
    KR = np.zeros((n, m))
    for r in range(n):
        for i in range(m):
            s = 0.0
            for k in range(m):
                s += Kt[k, r] * R[k, i]
            KR[r, i] = s
    for r in range(n):
        for c in range(r, n):
            a = IKHP[r, c]
            b = IKHP[c, r]
            for i in range(m):
                a += KR[r, i] * Kt[i, c] - IKHPHt[r, i] * Kt[i, c]
                b += KR[c, i] * Kt[i, r] - IKHPHt[c, i] * Kt[i, r]
            value = 0.5 * (a + b)
            P[r, c] = value
            P[c, r] = value
    start = 0
    y = np.empty(m)
    for b in range(block_stops.shape[0]):
        stop = block_stops[b]
        if start == 0 and stop == m:
            Lb = L
        else:
            Lb = np.empty((stop - start, stop - start))
            _cholesky(S, start, stop, Lb)
        for i in range(stop - start):
            y[i] = innovation[start + i]
        _cholesky_solve(Lb, stop - start, y)
        s = 0.0
        for i in range(stop - start):
            s += innovation[start + i] * y[i]
        nis[b] = s
        start = stop
    return True


# --------------------------------------------------------------------------- calibration feedback

@jit
def inverse3_kernel(M: Array, out: Array) -> float:
    """
    ``out = M^-1`` of a 3x3 matrix (adjugate over determinant); returns the determinant.

    ``out`` is left as it is when the determinant is zero or not finite.
    """
    c00 = M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1]
    c01 = M[1, 2] * M[2, 0] - M[1, 0] * M[2, 2]
    c02 = M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]
    det = M[0, 0] * c00 + M[0, 1] * c01 + M[0, 2] * c02
    if det == 0.0 or not math.isfinite(det):
        return float(det)
    out[0, 0] = c00 / det
    out[1, 0] = c01 / det
    out[2, 0] = c02 / det
    out[0, 1] = (M[0, 2] * M[2, 1] - M[0, 1] * M[2, 2]) / det
    out[1, 1] = (M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0]) / det
    out[2, 1] = (M[0, 1] * M[2, 0] - M[0, 0] * M[2, 1]) / det
    out[0, 2] = (M[0, 1] * M[1, 2] - M[0, 2] * M[1, 1]) / det
    out[1, 2] = (M[0, 2] * M[1, 0] - M[0, 0] * M[1, 2]) / det
    out[2, 2] = (M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]) / det
    return float(det)


@jit
def triad_feedback_kernel(x: Array, bias_state: IntArray, bias_axis: IntArray,
                          matrix_state: IntArray, matrix_row: IntArray, matrix_column: IntArray,
                          M: Array, bias: Array, scale_factor: Array, installation: Array,
                          off_rows: IntArray, off_columns: IntArray, new_bias: Array,
                          new_scale_factor: Array, new_installation: Array) -> bool:
    """
    One triad's known errors with the filter's estimates ``x`` added.

    ``e`` and ``E`` (the states' bias and matrix terms, summed in state order),
    ``bias + M e`` and ``M (I + E)``; its diagonal minus one and its off-diagonal entries at
    ``(off_rows, off_columns)`` (the installation order) are the new scale factors and
    installation angles. Without matrix terms (or with all of them zero) they are the old
    ones, bit for bit. Returns whether every new value is finite.
    """
    E = np.zeros((3, 3))
    e = np.zeros(3)
    for t in range(matrix_state.shape[0]):
        E[matrix_row[t], matrix_column[t]] += x[matrix_state[t]]
    for t in range(bias_state.shape[0]):
        e[bias_axis[t]] += x[bias_state[t]]
    ok = True
    for i in range(3):
        new_bias[i] = bias[i] + (M[i, 0] * e[0] + M[i, 1] * e[1] + M[i, 2] * e[2])
        ok = ok and math.isfinite(new_bias[i])
    if not np.any(E != 0.0):
        new_scale_factor[:] = scale_factor
        new_installation[:] = installation
        return ok
    M_new = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            s = M[i, j]
            for k in range(3):
                s += M[i, k] * E[k, j]
            M_new[i, j] = s
    for i in range(3):
        new_scale_factor[i] = M_new[i, i] - 1.0
        ok = ok and math.isfinite(new_scale_factor[i])
    for t in range(off_rows.shape[0]):
        new_installation[t] = M_new[off_rows[t], off_columns[t]]
        ok = ok and math.isfinite(new_installation[t])
    return ok


@jit
def position_noise_kernel(sigma_north: float, sigma_east: float, latitude: float,
                          height: float) -> tuple[float, float]:
    """The latitude and longitude variances (rad^2) of a fix with these sigmas (m)."""
    R_M, R_N = radii_kernel(latitude)
    north = sigma_north / (R_M + height)
    east = sigma_east / ((R_N + height) * math.cos(latitude))
    return north * north, east * east
