"""
True IMU increments: analytic kinematics integrated by Gauss-Legendre quadrature.

The rates and specific force of the vehicle and the turntable are analytic; each sample
interval is integrated by Gauss-Legendre quadrature.

The IMU sits on the inner gimbal: ``C_m_n = C_b_n @ C_p_b @ C_m_p``. Its true outputs, in
``m`` (docs/design.md section 3), are::

    w_im_m = C_n_m (w_ie_n + w_en_n) + C_b_m w_nb_b + C_p_m w_bp_p
    f_m    = C_n_m f_n,   f_n = dv_n/dt + (2 w_ie_n + w_en_n) x v_n - g_n

with ``g_n`` the normal gravity of :mod:`rins_core.earth` (the navigation's own model) and
no lever arm. Sample ``k`` covers ``(t_(k-1), t_k]`` with ``t_k = k / rate_hz`` and reports
``dtheta_m[k] = integral w_im_m dt`` and ``dv_m[k] = integral f_m dt``. The specific force
rotates inside the interval, so it is integrated in ``m`` (not rotated once at the end).

Since ``m`` is fixed to ``p``, ``w_im_m = C_p_m w_ip_p`` and ``f_m = C_p_m f_p``: the kernel
integrates in ``p`` and applies the constant ``C_p_m`` once per sample. In ``p``::

    w_ib_b = Ry(-gamma) (Rx(-theta) (Rz(-psi) w_in_n + [0, 0, psi_dot]) + [theta_dot, 0, 0])
             + [0, gamma_dot, 0]
    w_ip_p = Rx(-beta) Ry(delta) (Rz(-alpha) w_ib_b + [0, 0, alpha_dot]) + [beta_dot, 0, 0]
    f_p    = Rx(-beta) Ry(delta) Rz(-alpha) Ry(-gamma) Rx(-theta) Rz(-psi) f_n

(``delta`` is the gimbal non-orthogonality, 0 ideally), each elementary rotation applied
to the vector, so no 3x3 products are formed. While both gimbals rest, ``b -> p`` is the
same at every node and is applied once to the interval's sums.

Quadrature
----------
An ``n``-point Gauss-Legendre rule on an interval of length ``h`` errs by
``h^(2n+1) (n!)^4 / ((2n+1) ((2n)!)^3) f^(2n)(xi)``. The integrands are products of sines
of phase-modulated angles; by Carson's rule each sway ``A sin(w t)`` occupies the band up to
``w (1 + |A|)``, the gimbals up to their largest rate (plus ``sqrt`` of the acceleration),
and products add bands, so ``|f^(2n)| <= |f| Omega^(2n)`` with ``Omega`` the sum. The node
count is the smallest ``n >= 3`` with ``(n!)^4 / ((2n+1) ((2n)!)^3) (h Omega)^(2n)`` below
``2^-52`` (machine epsilon): the quadrature error is then below the round-off of the
increment itself. For the default scenario and zha16 at 100 Hz, ``Omega = 2.5 rad/s`` and
``n = 3`` gives ``1.3e-16`` relative (``1e-17 m/s`` on ``dv``); ``n = 2`` would leave
``9e-11`` relative (``9e-12 m/s``). The gimbal profile is only piecewise smooth, so an
interval is split at every profile breakpoint strictly inside it (a breakpoint within
1e-9 s of an interval end counts as at the end); each piece is then smooth and the bound
holds on it.

Evaluation
----------
Angles at the nodes are not evaluated with one sine each. Per interval the kernel takes
exact sines and cosines at the midpoint and reaches the nodes by angle addition,
``sin(x + d) = sin x + (sin x (cos d - 1) + cos x sin d)``, with ``sin d`` and
``cos d - 1`` from short Taylor series when ``|d| < 1/32`` (truncation below 3e-18
relative). The sway phases ``w t + phase`` at the midpoint ``t = (j + 1/2)/rate_hz`` come
from the same identity with a per-block base angle (block ``q = j // 512``) and a table over
the 512 positions in a block, so no sample needs a sine of a large argument; for an
integral sample rate the block's start time is reduced modulo the sway period exactly
(:func:`_block_time`), so the phase keeps its digits over a 72 h run. Every value is a
function of the sample index alone, so the output bits do not depend on the chunking.

Gimbal angles from joint states
-------------------------------
:meth:`TruthGenerator.increments_at_ticks` takes the gimbal angles at the sample ends (the
joint states a live turntable publishes) instead of the scheme's profile. Between two ticks
the gimbals are taken to turn at the constant rate ``(angle_k - angle_(k-1)) / h``: the
same kernel runs on a piecewise-linear profile with one segment per sample. For the ideal
profiles, whose rate changes only on ticks, this is the profile itself, up to the rounding
of the angles at the ticks (the joint states carry the angle, not its derivation), so the
increments agree with the profile-driven ones to a few ``ulp`` of the angles (see the
tests). For trapezoidal profiles it costs, in the samples that contain an acceleration
phase: an angle error up to ``a h^2 / 8`` inside the interval (2e-7 rad for 1 deg/s^2 at
100 Hz), hence ``dv`` errs by up to ``g h a h^2 / 8`` (2e-8 m/s, 2e-7 relative) and
``dtheta`` by that angle error times the rates it rotates (the vehicle's sway, up to
0.1 rad/s), ``a h^2 / 8 |w_ib_b| h`` (2e-10 rad); the increment of the turning gimbal's
own angle stays exact, since the ends are the true angles (measured: docs/design.md section
3.5).

This is analytic kinematics plus quadrature, independent of the strapdown algorithm that
integrates the increments back.
"""

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
import math
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._jit import jit
from rins_core.earth import E2, OMEGA_IE, normal_gravity_kernel, radii_kernel
from rins_core.params import ConfigError
from rins_core.trajectory import MERIDIAN_ARC_COEFFICIENTS, Scenario, rhumb_latitude_kernel
from rins_core.turntable import GimbalProfile, Turntable, mounting_matrix

Array = NDArray[np.float64]

BREAKPOINT_TOLERANCE = 1e-9
"""A profile breakpoint within this many seconds of an interval end is taken at the end."""

BLOCK = 512
"""Samples per block of the sway phase tables (a base angle per block, a table within)."""

MIN_NODES, MAX_NODES = 3, 12

DEFAULT_MAX_GIMBAL_RATE = 20.0 * math.pi / 180.0
"""rad/s: the bound on ``|alpha_rate| + |beta_rate|`` assumed for the quadrature's node
count when the gimbals come from joint states (no profile to read it from). It keeps 3
nodes for the default scenario at 100 Hz, as for the built-in schemes."""

# Below |d| < 1/32 rad the angle-addition increments use Taylor series: sin d to d^7 (next
# term d^9/9! < 3e-18 relative) and cos d - 1 to d^8 (next term < 1e-18 relative); below
# 1/4 rad (the sway amplitudes themselves, up to 14 deg) sin d to d^11 (next term < 1e-17
# relative) and cos d - 1 to d^12 (next < 2e-18); beyond, the library sine.
_SMALL_OFFSET = 1.0 / 32.0
_MEDIUM_OFFSET = 0.25

Vec3 = tuple[float, float, float]
SinCosRate = tuple[float, float, float]
"""``(sin x, cos x, dx/dt)`` of an angle ``x`` (a sway or gimbal angle) at one time."""


class _GimbalAxis(NamedTuple):
    """One gimbal of a :class:`~rins_core.turntable.GimbalProfile`, for the kernel."""

    angle0: Array
    """rad, the angle at each segment start (``angle0 + rate0 tau + acc tau^2 / 2``)"""
    rate0: Array
    """rad/s, the rate at each segment start"""
    acc: Array
    """rad/s^2, the acceleration in each segment"""
    net: float
    """rad, added to the angle by each repetition of the cycle"""


class _Profile(NamedTuple):
    """The gimbal profile: segment starts within the cycle and both gimbals."""

    period: float
    """s, the cycle"""
    start: Array
    """s, segment starts within the cycle (from 0)"""
    outer: _GimbalAxis
    inner: _GimbalAxis


class _Segment(NamedTuple):
    """One gimbal in one segment of one cycle: ``angle0 + rate0 tau + acc tau^2 / 2 + offset``."""

    start: float
    """s, the segment's start time ``c period + start[s]`` (``tau = t - start``)"""
    angle0: float
    """rad"""
    rate0: float
    """rad/s"""
    acc: float
    """rad/s^2"""
    offset: float
    """rad, the cycle's ``c net``"""


class _SwayAxis(NamedTuple):
    """One sway ``mean + amplitude sin(omega t + phase)`` (heading, pitch or roll)."""

    amplitude: float
    """rad"""
    omega: float
    """rad/s"""
    phase: float
    """rad"""
    mean: float
    """rad"""
    period: float
    """s, ``2 pi / omega``"""


class _SwayTables(NamedTuple):
    """Sines and cosines of the sway phases, precomputed; rows heading, pitch, roll."""

    node_cm1: Array
    """(3, nodes): ``cos(omega d_j) - 1`` for the node offsets ``d_j = x_j / (2 rate_hz)``"""
    node_sin: Array
    """(3, nodes): ``sin(omega d_j)``"""
    block_sin: Array
    """(3, BLOCK): ``sin(omega (r + 1/2) / rate_hz)``, the midpoints within a phase block"""
    block_cos: Array
    """(3, BLOCK): ``cos(omega (r + 1/2) / rate_hz)``"""


class _Course(NamedTuple):
    """The vehicle's course: start, constant velocity, and ``w_in_n``, ``f_n`` at the start."""

    latitude: float
    """rad, at ``t = 0``"""
    height: float
    """m"""
    v_east: float
    """m/s"""
    v_north: float
    """m/s; not 0: the latitude changes (a rhumb line, :func:`rhumb_latitude_kernel`)"""
    w_in_n: Vec3
    """rad/s, at the start latitude (the value throughout when ``v_north == 0``)"""
    f_n: Vec3
    """m/s^2, likewise"""


class _Quadrature(NamedTuple):
    """The Gauss-Legendre rule on ``[-1, 1]``."""

    x: Array
    w: Array


class _TruthArrays(NamedTuple):
    """
    Preallocated outputs of the kernel, one row per sample (see :class:`TruthChunk`).

    ``dtheta_m`` and ``dv_m`` are ``(M, N, 3)``: one ``(N, 3)`` block per mounting.
    """

    t: Array
    dtheta_m: Array
    dv_m: Array
    alpha: Array
    beta: Array


def _profile_tuple(profile: GimbalProfile) -> tuple[Any, ...]:
    """A gimbal profile as :func:`_truth_kernel` takes it: the fields of :class:`_Profile`."""
    p = profile
    # Plain tuples built directly: converting named records with _plain at every call is
    # measurable in the one-sample calls of a live node.
    return (float(p.period), p.start, (p.outer0, p.outer_rate0, p.outer_acc, float(p.net_outer)),
            (p.inner0, p.inner_rate0, p.inner_acc, float(p.net_inner)))


class TruthError(ConfigError):
    """Bad configuration of the truth generator; the message names the argument."""


@dataclass(frozen=True)
class TruthChunk:
    """
    True IMU output for samples ``k0 + 1 .. k1``.

    Attributes
    ----------
    t : (N,) array, s, the interval ends ``t_k = k / rate_hz``
    dtheta_m : (N, 3) array, rad, ``integral w_im_m dt`` over ``(t_(k-1), t_k]``
    dv_m : (N, 3) array, m/s, ``integral f_m dt`` over the same interval
    alpha, beta : (N,) arrays, rad, true outer and inner gimbal angles at ``t_k``
    """

    t: Array
    dtheta_m: Array
    dv_m: Array
    alpha: Array
    beta: Array


@jit
def _sincos_add(s0: float, c0: float, d: float) -> tuple[float, float]:
    """``sin(x + d), cos(x + d)`` from ``s0 = sin x``, ``c0 = cos x`` and the offset ``d``."""
    if d == 0.0:
        return s0, c0
    a = abs(d)
    d2 = d * d
    if a < _SMALL_OFFSET:
        sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
        cm1 = -0.5 * d2 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)))
    elif a < _MEDIUM_OFFSET:
        sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (
            1.0 - d2 / 72.0 * (1.0 - d2 / 110.0)))))
        cm1 = -0.5 * d2 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (
            1.0 - d2 / 90.0 * (1.0 - d2 / 132.0)))))
    else:
        sd = math.sin(d)
        sh = math.sin(0.5 * d)
        cm1 = -2.0 * sh * sh
    return s0 + (s0 * cm1 + c0 * sd), c0 + (c0 * cm1 - s0 * sd)


@jit
def _environment(latitude: float, height: float, v_e: float, v_n: float
                 ) -> tuple[Vec3, Vec3]:
    """``w_in_n`` (rad/s) and ``f_n`` (m/s^2, minus ``dv_n/dt``, zero here) at a point."""
    s = math.sin(latitude)
    c = math.cos(latitude)
    R_M, R_N = radii_kernel(latitude)
    # Transport rate w_en_n = [-v_N/(R_M+h), v_E/(R_N+h), v_E tan L/(R_N+h)].
    wen_x = -v_n / (R_M + height)
    wen_y = v_e / (R_N + height)
    wen_z = v_e * s / (c * (R_N + height))
    w_in_n = (wen_x, OMEGA_IE * c + wen_y, OMEGA_IE * s + wen_z)
    # f_n = (2 w_ie_n + w_en_n) x v_n - g_n with v_n = [v_E, v_N, 0], g_n = [0, 0, -g].
    wy = 2.0 * OMEGA_IE * c + wen_y
    wz = 2.0 * OMEGA_IE * s + wen_z
    f_n = (-wz * v_n, wz * v_e,
           wen_x * v_n - wy * v_e + normal_gravity_kernel(latitude, height))
    return w_in_n, f_n


@jit
def _course_environment(course: _Course, latitude: float) -> tuple[Vec3, Vec3]:
    """``w_in_n`` and ``f_n`` of the course at ``latitude``."""
    return _environment(latitude, course.height, course.v_east, course.v_north)


@jit
def _course_latitude(course: _Course, meridian_arc: Array, t: float) -> float:
    """Latitude (rad) of the course at ``t`` (s)."""
    return rhumb_latitude_kernel(course.latitude, course.height, course.v_north * t,
                                 meridian_arc)


@jit
def _course_midpoint(course: _Course, meridian_arc: Array, t: float
                     ) -> tuple[float, float, float]:
    """Latitude (rad), its rate (rad/s) and acceleration (rad/s^2) of the course at ``t``."""
    latitude = _course_latitude(course, meridian_arc, t)
    R_M, _ = radii_kernel(latitude)
    sin_lat = math.sin(latitude)
    w2 = 1.0 - E2 * sin_lat * sin_lat
    rate = course.v_north / (R_M + course.height)
    # d2L/dt2 = -Ldot^2 R_M'/(R_M + h), R_M' = 3 R_M e^2 sin L cos L / w^2.
    acceleration = (-rate * rate * 3.0 * R_M * E2 * sin_lat * math.cos(latitude)
                    / (w2 * (R_M + course.height)))
    return latitude, rate, acceleration


@jit
def _turn_x(s: float, c: float, v: Vec3) -> Vec3:
    """``Rx(-x) v`` from ``s = sin x``, ``c = cos x``: ``v`` in the frame turned by ``x``."""
    return v[0], c * v[1] + s * v[2], c * v[2] - s * v[1]


@jit
def _turn_y(s: float, c: float, v: Vec3) -> Vec3:
    """``Ry(-y) v`` from ``s = sin y``, ``c = cos y``."""
    return c * v[0] - s * v[2], v[1], s * v[0] + c * v[2]


@jit
def _turn_z(s: float, c: float, v: Vec3) -> Vec3:
    """``Rz(-z) v`` from ``s = sin z``, ``c = cos z``."""
    return c * v[0] + s * v[1], c * v[1] - s * v[0], v[2]


@jit
def _rates_b(heading: SinCosRate, pitch: SinCosRate, roll: SinCosRate, w_in_n: Vec3,
             f_n: Vec3) -> tuple[Vec3, Vec3]:
    """``w_ib_b`` and ``f_b`` from the Euler angles' sines, cosines and rates."""
    sps, cps, dps = heading
    sth, cth, dth = pitch
    sga, cga, dga = roll
    # n -> heading-rotated: Rz(-psi), then the heading rate about that z axis; Rx(-theta),
    # then the pitch rate about x; Ry(-gamma), then the roll rate about y.
    u = _turn_z(sps, cps, w_in_n)
    v = _turn_x(sth, cth, (u[0], u[1], u[2] + dps))
    w = _turn_y(sga, cga, (v[0] + dth, v[1], v[2]))
    f_b = _turn_y(sga, cga, _turn_x(sth, cth, _turn_z(sps, cps, f_n)))
    return (w[0], w[1] + dga, w[2]), f_b


@jit
def _b_to_p(w_b: Vec3, f_b: Vec3, outer: SinCosRate, inner: SinCosRate,
            tilt: tuple[float, float]) -> tuple[Vec3, Vec3]:
    """``w_ip_p`` and ``f_p`` from ``w_ib_b``, ``f_b`` and the gimbal angles and rates."""
    sal, cal, dal = outer
    sbe, cbe, dbe = inner
    cdl, sdl = tilt
    # b -> outer gimbal: Rz(-alpha), then the outer rate about b's z axis.
    w = _turn_z(sal, cal, w_b)
    w = (w[0], w[1], w[2] + dal)
    f = _turn_z(sal, cal, f_b)
    # Axis tilt Ry(delta) (identity for an ideal turntable).
    if sdl != 0.0:
        w = _turn_y(-sdl, cdl, w)
        f = _turn_y(-sdl, cdl, f)
    # Rx(-beta), then the inner rate about p's x axis: w_ip_p and f_p.
    w = _turn_x(sbe, cbe, w)
    return (w[0] + dbe, w[1], w[2]), _turn_x(sbe, cbe, f)


@jit
def _node_rates(heading: SinCosRate, pitch: SinCosRate, roll: SinCosRate, w_in_n: Vec3,
                f_n: Vec3, outer: SinCosRate, inner: SinCosRate, tilt: tuple[float, float],
                to_p: bool) -> tuple[Vec3, Vec3]:
    """
    The integrands at one quadrature node: ``w_ip_p`` and ``f_p`` (``to_p``), else in ``b``.

    Shared by both paths of the kernel; with both gimbals at rest the fast path rotates the
    sums to ``p`` once instead (``to_p`` False).
    """
    w_b, f_b = _rates_b(heading, pitch, roll, w_in_n, f_n)
    if not to_p:
        return w_b, f_b
    return _b_to_p(w_b, f_b, outer, inner, tilt)


@jit
def _weighted_add(total: Vec3, weight: float, x: Vec3) -> Vec3:
    """``total + weight x``."""
    return (total[0] + weight * x[0], total[1] + weight * x[1], total[2] + weight * x[2])


@jit
def _segment_end(c: int, s: int, profile: _Profile) -> float:
    """End time (s) of segment ``s`` of cycle ``c``."""
    if s + 1 < profile.start.shape[0]:
        return float(c * profile.period + profile.start[s + 1])
    return (c + 1) * profile.period


@jit
def _next_segment(c: int, s: int, profile: _Profile) -> tuple[int, int, float]:
    """Cycle, index and end time (s) of the segment after segment ``s`` of cycle ``c``."""
    s += 1
    if s == profile.start.shape[0]:
        s = 0
        c += 1
    return c, s, _segment_end(c, s, profile)


@jit
def _segment(profile: _Profile, axis: _GimbalAxis, c: int, s: int) -> _Segment:
    """One gimbal's motion in segment ``s`` of cycle ``c``."""
    return _Segment(c * profile.period + profile.start[s], axis.angle0[s], axis.rate0[s],
                    axis.acc[s], c * axis.net)


@jit
def _segment_angle(segment: _Segment, tau: float) -> float:
    """The gimbal angle (rad) ``tau`` seconds into the segment."""
    return (segment.angle0 + tau * (segment.rate0 + 0.5 * segment.acc * tau)
            + segment.offset)


@jit
def _gimbal_at(t: float, segment: _Segment) -> SinCosRate:
    """The gimbal angle's sine, cosine and rate at ``t`` (s) within the segment."""
    tau = t - segment.start
    angle = _segment_angle(segment, tau)
    return math.sin(angle), math.cos(angle), segment.rate0 + segment.acc * tau


@jit
def _resting(segment: _Segment) -> tuple[bool, SinCosRate]:
    """Whether the gimbal rests in the segment, and then its angle's sine and cosine."""
    if segment.rate0 == 0.0 and segment.acc == 0.0:
        angle = segment.angle0 + segment.offset
        return True, (math.sin(angle), math.cos(angle), 0.0)
    return False, (0.0, 1.0, 0.0)


@jit
def _gimbal_offset(mid: SinCosRate, acc: float, d: float) -> SinCosRate:
    """A turning gimbal ``d`` seconds from the midpoint, by angle addition from it."""
    s, c = _sincos_add(mid[0], mid[1], d * (mid[2] + 0.5 * acc * d))
    return s, c, mid[2] + acc * d


@jit
def _profile_angles(t: float, hint: int, profile: _Profile) -> tuple[float, float]:
    """
    Gimbal angles at ``t`` exactly as :func:`rins_core.turntable.gimbal_state` computes them.

    The same operations in the same order, so the bits agree; the segment search starts from
    ``hint`` (the integrator's current segment) instead of bisecting.
    """
    cycle = math.floor(t / profile.period)
    tau = t - cycle * profile.period
    start = profile.start
    n_seg = start.shape[0]
    k = min(max(hint, 0), n_seg - 1)
    # The last k with start[k] <= tau (0 if none): searchsorted(..., 'right') - 1, clipped.
    while k + 1 < n_seg and start[k + 1] <= tau:
        k += 1
    while k > 0 and start[k] > tau:
        k -= 1
    dt = tau - start[k]
    return (_segment_angle(_segment(profile, profile.outer, cycle, k), dt),
            _segment_angle(_segment(profile, profile.inner, cycle, k), dt))


@jit
def _block_time(q: int, rate_hz: float, period: float) -> float:
    """
    Start time of phase block ``q``, reduced modulo the sway period where that is exact.

    ``q BLOCK / rate_hz`` rounds to ``ulp(t)`` (3e-11 s at 72 h), a phase error of
    ``omega ulp(t)`` that would differ from block to block, and ``omega t`` would carry the
    rounding of ``omega`` times ``t``. For an integral sample rate the time splits exactly
    into whole seconds (reduced by the exact ``fmod``) and a fraction, leaving an error of
    ``ulp(period)`` instead. The sway is periodic, so the phase is the same; other rates
    reduce the rounded time (as :meth:`rins_core.trajectory.Sway.phase_at` does).
    """
    samples = q * BLOCK
    if rate_hz == math.floor(rate_hz) and rate_hz < 2.0**31:
        rate = int(rate_hz)
        seconds = samples // rate
        return float(np.fmod(float(seconds), period)) + (samples - seconds * rate) / rate_hz
    return float(np.fmod(samples / rate_hz, period))


@jit
def _block_phase(sway: _SwayAxis, q: int, rate_hz: float) -> tuple[float, float]:
    """Sine and cosine of the sway's phase at the start of phase block ``q``."""
    phase = sway.omega * _block_time(q, rate_hz, sway.period) + sway.phase
    return math.sin(phase), math.cos(phase)


@jit
def _sway_midpoint(sway: _SwayAxis, table_sin: float, table_cos: float,
                   block: tuple[float, float], mean: tuple[float, float]
                   ) -> tuple[float, float, float, float]:
    """
    The sway at an interval midpoint: sine and cosine of its phase ``phi`` and of its angle.

    From the phase block's ``block = (sin, cos)``, the table's entry for the position in the
    block and ``mean = (sin, cos)`` of the mean angle.
    """
    if sway.amplitude == 0.0:
        return 0.0, 1.0, mean[0], mean[1]
    s_phi = block[0] * table_cos + block[1] * table_sin
    c_phi = block[1] * table_cos - block[0] * table_sin
    # sin/cos(mean + A sin phi) from the constant sin/cos(mean).
    s_x, c_x = _sincos_add(mean[0], mean[1], sway.amplitude * s_phi)
    return s_phi, c_phi, s_x, c_x


@jit
def _sway_offset(sway: _SwayAxis, cm1: float, sn: float,
                 mid: tuple[float, float, float, float]) -> SinCosRate:
    """
    The sway angle at a node, by angle addition from the midpoint (:func:`_sway_midpoint`).

    ``cm1``, ``sn``: ``cos(omega d) - 1`` and ``sin(omega d)`` of the node's offset ``d``.
    """
    s_phi, c_phi, s_x, c_x = mid
    if sway.amplitude == 0.0:
        return s_x, c_x, 0.0
    # phase offset: sin(phi + e) - sin(phi), cos(phi + e)
    ds = s_phi * cm1 + c_phi * sn
    cp = c_phi + (c_phi * cm1 - s_phi * sn)
    s, c = _sincos_add(s_x, c_x, sway.amplitude * ds)
    return s, c, sway.amplitude * sway.omega * cp


@jit
def _sway_at(sway: _SwayAxis, t: float) -> SinCosRate:
    """The sway angle's sine, cosine and rate at ``t`` (s), evaluated directly."""
    phase = sway.omega * float(np.fmod(t, sway.period)) + sway.phase
    x = sway.mean + sway.amplitude * math.sin(phase)
    return math.sin(x), math.cos(x), sway.amplitude * sway.omega * math.cos(phase)


@jit
def _interval_in_pieces(
    t_a: float, h: float, c: int, s: int, seg_end: float, profile: _Profile,
    sways: tuple[_SwayAxis, _SwayAxis, _SwayAxis], course: _Course, meridian_arc: Array,
    quadrature: _Quadrature, tilt: tuple[float, float],
) -> tuple[Vec3, Vec3, int, int, float]:
    """
    Integrals of ``w_ip_p`` and ``f_p`` over ``(t_a, t_a + h]`` with breakpoints inside.

    Piece by piece, every angle evaluated directly at every node. Returns the integrals and
    the segment reached (cycle, index, end time).
    """
    tol = BREAKPOINT_TOLERANCE
    moving = course.v_north != 0.0
    heading, pitch, roll = sways
    node_x = quadrature.x
    node_w = quadrature.w
    w_sum = (0.0, 0.0, 0.0)
    f_sum = (0.0, 0.0, 0.0)
    # Offsets u from t_a keep the pieces' lengths summing to exactly 1/rate_hz:
    # T_end - t_a is exact (Sterbenz), where the absolute b - a would round.
    u_a = 0.0
    while True:
        while seg_end - t_a <= u_a + tol:
            c, s, seg_end = _next_segment(c, s, profile)
        outer_segment = _segment(profile, profile.outer, c, s)
        inner_segment = _segment(profile, profile.inner, c, s)
        u_end = seg_end - t_a
        u_b = u_end if u_end < h - tol else h
        mid = 0.5 * (u_a + u_b)
        piece = 0.5 * (u_b - u_a)
        for node in range(node_x.shape[0]):
            t = t_a + (mid + piece * node_x[node])
            w_in_n, f_n = course.w_in_n, course.f_n
            if moving:
                w_in_n, f_n = _course_environment(course,
                                                  _course_latitude(course, meridian_arc, t))
            w_p, f_p = _node_rates(_sway_at(heading, t), _sway_at(pitch, t), _sway_at(roll, t),
                                   w_in_n, f_n, _gimbal_at(t, outer_segment),
                                   _gimbal_at(t, inner_segment), tilt, True)
            weight = node_w[node] * piece
            w_sum = _weighted_add(w_sum, weight, w_p)
            f_sum = _weighted_add(f_sum, weight, f_p)
        if u_b == h:
            break
        u_a = u_b
    return w_sum, f_sum, c, s, seg_end


@jit
def _store_in_m(out: Array, row: int, C_p_m: Array, x_p: Vec3, scale: float) -> None:
    """
    ``out[j, row] = C_p_m[j] (scale x_p)`` for every mounting ``j``.

    m is fixed to p, so the integral rotates as a whole; the integral in p does not depend
    on the mounting, so several mountings on the same gimbals share it.
    """
    x = x_p[0] * scale
    y = x_p[1] * scale
    z = x_p[2] * scale
    for j in range(C_p_m.shape[0]):
        for i in range(3):
            out[j, row, i] = C_p_m[j, i, 0] * x + C_p_m[j, i, 1] * y + C_p_m[j, i, 2] * z


@jit
def _integrate(
    k0: int, k1: int, rate_hz: float, profile: _Profile, tilt: tuple[float, float],
    sways: tuple[_SwayAxis, _SwayAxis, _SwayAxis], tables: _SwayTables,
    quadrature: _Quadrature, course: _Course, meridian_arc: Array, C_p_m: Array,
    out: _TruthArrays,
) -> None:
    """
    True increments of samples ``k0 + 1 .. k1`` into the preallocated ``(k1 - k0, ...)`` arrays.

    See the module docstring: an interval without a profile breakpoint inside is one smooth
    piece, others are integrated piece by piece (:func:`_interval_in_pieces`); both evaluate
    the integrands by :func:`_node_rates`. ``tilt`` is ``(cos delta, sin delta)`` of the
    gimbal axis non-orthogonality ``delta``, ``C_p_m`` the ``(M, 3, 3)`` constant rotations
    of the IMU on the inner gimbal (one per mounting sharing the gimbals), ``meridian_arc``
    the coefficients of :func:`rhumb_latitude_kernel`.
    """
    half = 0.5 / rate_hz
    tol = BREAKPOINT_TOLERANCE
    # Arrays taken out of the records once: a record's array read inside the loop would be
    # reference-counted at every sample.
    t_out, dtheta_out, dv_out, alpha_out, beta_out = out
    node_x, node_w = quadrature
    node_cm1, node_sin, block_sin, block_cos = tables
    heading, pitch, roll = sways
    mean = ((math.sin(heading.mean), math.cos(heading.mean)),
            (math.sin(pitch.mean), math.cos(pitch.mean)),
            (math.sin(roll.mean), math.cos(roll.mean)))
    moving = course.v_north != 0.0
    block = ((0.0, 1.0), (0.0, 1.0), (0.0, 1.0))
    q_cached = -1
    # Segment (cycle c, index s): the first whose end is beyond t_(k0) + tol. Start one cycle
    # early and advance, exactly as the sample loop advances, so chunking cannot matter.
    t_first = k0 / rate_hz
    c = int(math.floor((t_first + tol) / profile.period)) - 1
    s = 0
    seg_c = -(2**62)
    seg_s = -1
    outer_segment = _segment(profile, profile.outer, c, s)
    inner_segment = _segment(profile, profile.inner, c, s)
    outer_static, outer_rest = _resting(outer_segment)
    inner_static, inner_rest = _resting(inner_segment)
    seg_end = _segment_end(c, s, profile)
    t_a = t_first
    for k in range(k0 + 1, k1 + 1):
        row = k - k0 - 1
        t_b = k / rate_hz
        while seg_end <= t_a + tol:
            c, s, seg_end = _next_segment(c, s, profile)
        if seg_end >= t_b - tol:
            # Fast path: one smooth piece. Exact values at the midpoint t_m (the sway phases
            # from the block's base angle and the table, a resting gimbal's angle once per
            # segment), the nodes t_m + x_j half by angle addition. It stays in this loop: a
            # compiled function that takes arrays and loops pays reference counting per call.
            j = k - 1
            q = j // BLOCK
            if q != q_cached:
                block = (_block_phase(heading, q, rate_hz), _block_phase(pitch, q, rate_hz),
                         _block_phase(roll, q, rate_hz))
                q_cached = q
            r = j - q * BLOCK
            sway_mid = (
                _sway_midpoint(heading, block_sin[0, r], block_cos[0, r], block[0], mean[0]),
                _sway_midpoint(pitch, block_sin[1, r], block_cos[1, r], block[1], mean[1]),
                _sway_midpoint(roll, block_sin[2, r], block_cos[2, r], block[2], mean[2]))
            if c != seg_c or s != seg_s:
                seg_c = c
                seg_s = s
                outer_segment = _segment(profile, profile.outer, c, s)
                inner_segment = _segment(profile, profile.inner, c, s)
                outer_static, outer_rest = _resting(outer_segment)
                inner_static, inner_rest = _resting(inner_segment)
            t_m = t_a + half
            outer_mid = outer_rest if outer_static else _gimbal_at(t_m, outer_segment)
            inner_mid = inner_rest if inner_static else _gimbal_at(t_m, inner_segment)
            lat_m, lat_rate, lat_acc = (_course_midpoint(course, meridian_arc, t_m) if moving
                                        else (course.latitude, 0.0, 0.0))
            static = outer_static and inner_static
            w_sum = (0.0, 0.0, 0.0)
            f_sum = (0.0, 0.0, 0.0)
            for node in range(node_x.shape[0]):
                d = node_x[node] * half
                outer = (outer_mid if outer_static
                         else _gimbal_offset(outer_mid, outer_segment.acc, d))
                inner = (inner_mid if inner_static
                         else _gimbal_offset(inner_mid, inner_segment.acc, d))
                w_in_n, f_n = course.w_in_n, course.f_n
                if moving:
                    w_in_n, f_n = _course_environment(
                        course, lat_m + d * (lat_rate + 0.5 * lat_acc * d))
                w_p, f_p = _node_rates(
                    _sway_offset(heading, node_cm1[0, node], node_sin[0, node], sway_mid[0]),
                    _sway_offset(pitch, node_cm1[1, node], node_sin[1, node], sway_mid[1]),
                    _sway_offset(roll, node_cm1[2, node], node_sin[2, node], sway_mid[2]),
                    w_in_n, f_n, outer, inner, tilt, not static)
                w_sum = _weighted_add(w_sum, node_w[node], w_p)
                f_sum = _weighted_add(f_sum, node_w[node], f_p)
            if static:
                # Gimbals at rest: b -> p is the same at every node, so rotate the sum once.
                w_sum, f_sum = _b_to_p(w_sum, f_sum, outer_mid, inner_mid, tilt)
            scale = half
        else:
            # Slow path: breakpoints inside the interval.
            w_sum, f_sum, c, s, seg_end = _interval_in_pieces(
                t_a, 2.0 * half, c, s, seg_end, profile, sways, course, meridian_arc,
                quadrature, tilt)
            scale = 1.0
        _store_in_m(dtheta_out, row, C_p_m, w_sum, scale)
        _store_in_m(dv_out, row, C_p_m, f_sum, scale)
        t_out[row] = t_b
        alpha_out[row], beta_out[row] = _profile_angles(
            t_b, s if t_b < seg_end else s + 1, profile)
        t_a = t_b


@jit
def _truth_kernel(
    k0: int, k1: int, rate_hz: float, profile: tuple[Any, ...], tilt: tuple[float, float],
    sways: tuple[Any, ...], tables: tuple[Any, ...], quadrature: tuple[Any, ...],
    course: tuple[Any, ...], meridian_arc: Array, C_p_m: Array, out: tuple[Any, ...],
) -> None:
    """
    :func:`_integrate`, taking its records as plain tuples (:func:`_plain`).

    numba types the arguments of every call: plain tuples of arrays and numbers in compiled
    code, named tuples in Python, several times slower, which a live node would pay at every
    sample. The fields are named again here, at no cost.
    """
    _integrate(
        k0, k1, rate_hz,
        _Profile(profile[0], profile[1], _GimbalAxis(*profile[2]), _GimbalAxis(*profile[3])),
        tilt, (_SwayAxis(*sways[0]), _SwayAxis(*sways[1]), _SwayAxis(*sways[2])),
        _SwayTables(*tables), _Quadrature(*quadrature), _Course(*course), meridian_arc, C_p_m,
        _TruthArrays(*out))


def _plain(record: tuple[Any, ...]) -> tuple[Any, ...]:
    """A record (named tuples, nested) as plain tuples, for :func:`_truth_kernel`."""
    return tuple(_plain(x) if isinstance(x, tuple) else x for x in record)


def _gauss_legendre_coefficient(n: int) -> float:
    """``(n!)^4 / ((2n+1) ((2n)!)^3)``: the n-point rule's error is this times h^(2n+1) f^(2n)."""
    return float(math.factorial(n) ** 4 / ((2 * n + 1) * math.factorial(2 * n) ** 3))


def bandwidth(scenario: Scenario, turntable: Turntable | None = None, *,
              max_gimbal_rate: float = 0.0) -> float:
    """
    Estimated angular bandwidth ``Omega`` (rad/s) of the true rates and specific force.

    Carson's rule per sway, ``omega (1 + |amplitude|)``, summed over heading, pitch and roll,
    plus the largest gimbal rates and square roots of the gimbal accelerations of
    ``turntable`` (or ``max_gimbal_rate`` when there is none), plus the Earth and latitude
    rates (see the module docstring).
    """
    total = 0.0
    for sway in (scenario.heading, scenario.pitch, scenario.roll):
        if sway.amplitude != 0.0:
            total += sway.omega * (1.0 + abs(sway.amplitude))
    if turntable is None:
        total += max_gimbal_rate
    else:
        p = turntable.profile
        for rates, accs in ((p.outer_rate0, p.outer_acc), (p.inner_rate0, p.inner_acc)):
            total += float(np.max(np.abs(rates))) + math.sqrt(float(np.max(np.abs(accs))))
    speed = math.hypot(scenario.velocity_east, scenario.velocity_north)
    return total + OMEGA_IE + speed / 6.3e6


def node_count(h_omega: float) -> int:
    """
    Fewest Gauss-Legendre nodes (at least 3) whose error bound is below ``2^-52`` relative.

    Parameters
    ----------
    h_omega : float, the sample interval times the bandwidth (dimensionless)

    Raises
    ------
    TruthError
        If even :data:`MAX_NODES` nodes do not suffice (the sample rate is far too low for
        the motion).
    """
    for n in range(MIN_NODES, MAX_NODES + 1):
        if _gauss_legendre_coefficient(n) * h_omega ** (2 * n) <= 2.0**-52:
            return n
    raise TruthError(f'sample interval x bandwidth = {h_omega:.3g}: the motion is too fast for '
                     f'the sample rate; allowed: a quadrature of at most {MAX_NODES} nodes')


class TruthGenerator:
    """
    True IMU increments for a scenario on a turntable, chunk by chunk.

    Parameters
    ----------
    scenario : Scenario
    turntable : Turntable or None, the true gimbals (with their imperfections); None when
        the gimbal angles come from joint states (:meth:`increments_at_ticks` only, ideal
        orthogonal axes)
    C_m_p : (3, 3) array or mounting spec (see :func:`rins_core.turntable.mounting_matrix`)
    rate_hz : float, sample rate (Hz), > 0
    nodes : int or None, Gauss-Legendre nodes per interval; None chooses from the error
        bound (:func:`node_count`)
    max_gimbal_rate : float, rad/s, bound on ``|alpha_rate| + |beta_rate|`` for the node
        count when ``turntable`` is None (:data:`DEFAULT_MAX_GIMBAL_RATE`)

    Attributes
    ----------
    nodes : int, the Gauss-Legendre nodes per interval (piece)
    bandwidth : float, rad/s, the estimate ``Omega`` of :func:`bandwidth`
    error_bound : float, the estimated relative quadrature error per sample

    Notes
    -----
    Memory is bounded by the chunk: each call to :meth:`increments` computes and returns
    only its samples, and the output depends on the sample index alone, never on how the
    samples were chunked.
    """

    def __init__(
        self, scenario: Scenario, turntable: Turntable | None, C_m_p: ArrayLike | str,
        rate_hz: float, *, nodes: int | None = None,
        max_gimbal_rate: float = DEFAULT_MAX_GIMBAL_RATE,
    ) -> None:
        if not isinstance(scenario, Scenario):
            raise TruthError(f'scenario = {scenario!r}: expected a Scenario')
        if turntable is not None and not isinstance(turntable, Turntable):
            raise TruthError(f'turntable = {turntable!r}: expected a Turntable or None')
        if isinstance(max_gimbal_rate, bool) or not isinstance(max_gimbal_rate, int | float) \
                or not math.isfinite(max_gimbal_rate) or max_gimbal_rate < 0.0:
            raise TruthError(f'max_gimbal_rate = {max_gimbal_rate!r}: allowed: a number >= 0 '
                             '[rad/s]')
        if isinstance(rate_hz, bool) or not isinstance(rate_hz, int | float) \
                or not math.isfinite(rate_hz) or rate_hz <= 0.0:
            raise TruthError(f'rate_hz = {rate_hz!r}: allowed: a number > 0 [Hz]')
        self.scenario = scenario
        self.turntable = turntable
        self.C_m_p = mounting_matrix(C_m_p if isinstance(C_m_p, str) else np.asarray(C_m_p),
                                     name='C_m_p')
        self.rate_hz = float(rate_hz)
        self.max_gimbal_rate = float(max_gimbal_rate)
        self.bandwidth = bandwidth(scenario, turntable, max_gimbal_rate=self.max_gimbal_rate)
        h_omega = self.bandwidth / self.rate_hz
        if nodes is None:
            nodes = node_count(h_omega)
        elif isinstance(nodes, bool) or not isinstance(nodes, int) or not 1 <= nodes <= 64:
            raise TruthError(f'nodes = {nodes!r}: allowed: an integer in 1..64, or None')
        self.nodes = nodes
        self.error_bound = _gauss_legendre_coefficient(nodes) * h_omega ** (2 * nodes)
        self._prepare()

    def _prepare(self) -> None:
        sc = self.scenario
        sways = (sc.heading, sc.pitch, sc.roll)
        omega = np.array([[sway.omega] for sway in sways])
        x, w = np.polynomial.legendre.leggauss(self.nodes)
        quadrature = _Quadrature(np.ascontiguousarray(x), np.ascontiguousarray(w))
        offsets = quadrature.x * (0.5 / self.rate_hz)
        mids = (np.arange(BLOCK) + 0.5) / self.rate_hz
        tables = _SwayTables(
            node_cm1=-2.0 * np.sin(0.5 * omega * offsets) ** 2,
            node_sin=np.sin(omega * offsets),
            block_sin=np.ascontiguousarray(np.sin(omega * mids)),
            block_cos=np.ascontiguousarray(np.cos(omega * mids)),
        )
        latitude, height = float(sc.latitude), float(sc.height)
        v_east, v_north = float(sc.velocity_east), float(sc.velocity_north)
        w_in_n, f_n = _environment(latitude, height, v_east, v_north)
        course = _Course(latitude=latitude, height=height, v_east=v_east, v_north=v_north,
                         w_in_n=w_in_n, f_n=f_n)
        delta = 0.0 if self.turntable is None else self.turntable.imperfections.nonorthogonality
        tilt = (math.cos(delta), math.sin(delta))
        sway_axes = tuple(
            _SwayAxis(amplitude=float(sway.amplitude), omega=float(sway.omega),
                      phase=float(sway.phase), mean=float(sway.mean), period=float(sway.period))
            for sway in sways)
        # As the kernel takes them (see _truth_kernel).
        self._tilt, self._sways, self._tables, self._quadrature, self._course = _plain(
            (tilt, sway_axes, tables, quadrature, course))
        self._C_p_m = np.ascontiguousarray(self.C_m_p.T[np.newaxis])

    def sample_times(self, k0: int, k1: int) -> Array:
        """Interval ends ``t_k = k / rate_hz`` (s) for ``k = k0 + 1 .. k1``."""
        result: Array = np.arange(k0 + 1, k1 + 1, dtype=np.int64) / self.rate_hz
        return result

    def increments(self, k0: int, k1: int) -> TruthChunk:
        """
        True increments of samples ``k0 + 1 .. k1`` (the intervals ``(t_(k-1), t_k]``).

        Raises
        ------
        TruthError
            If ``0 <= k0 <= k1`` does not hold.
        """
        return self._run(*self._profile_range(k0, k1), self._C_p_m)[0]

    def _profile_range(self, k0: int, k1: int) -> tuple[int, int, GimbalProfile]:
        """The checked sample range and the turntable's profile, for the profile-driven runs."""
        if isinstance(k0, bool) or isinstance(k1, bool) or not (
                isinstance(k0, int | np.integer) and isinstance(k1, int | np.integer)) \
                or not 0 <= k0 <= k1:
            raise TruthError(f'(k0, k1) = ({k0!r}, {k1!r}): allowed: integers 0 <= k0 <= k1')
        if self.turntable is None:
            raise TruthError('increments: this generator has no turntable profile; use '
                             'increments_at_ticks with the gimbal angles')
        return int(k0), int(k1), self.turntable.profile

    def increments_mounted(self, k0: int, k1: int, mountings: Sequence[ArrayLike]
                           ) -> list[TruthChunk]:
        """
        :meth:`increments` for several IMUs on the same gimbals, one chunk per mounting.

        The integrals in ``p`` do not depend on the mounting: they are computed once and
        rotated into each ``m``, so chunk ``j`` is bit for bit what a generator built with
        ``mountings[j]`` returns (``t``, ``alpha`` and ``beta`` are shared).

        Parameters
        ----------
        k0, k1 : int, the samples ``k0 + 1 .. k1``
        mountings : sequence of (3, 3) arrays or mounting specs, the ``C_m_p`` of each IMU

        Raises
        ------
        TruthError
            As :meth:`increments`, or for no mounting.
        """
        if len(mountings) == 0:
            raise TruthError('mountings: allowed: at least one C_m_p')
        C_p_m = np.ascontiguousarray(np.stack([
            mounting_matrix(m if isinstance(m, str) else np.asarray(m), name='C_m_p').T
            for m in mountings]))
        return self._run(*self._profile_range(k0, k1), C_p_m)

    def increments_at_ticks(self, k0: int, alpha: ArrayLike, beta: ArrayLike) -> TruthChunk:
        """
        True increments of samples ``k0 + 1 .. k0 + N`` from the gimbal angles at the ticks.

        The gimbals turn at constant rate between ticks (see "Gimbal angles from joint
        states" in the module docstring); the vehicle, Earth and gravity are as in
        :meth:`increments`. The result depends on the samples alone, so consecutive calls
        (sharing their boundary tick) give the bits of one call.

        Parameters
        ----------
        k0 : int, index of the first tick, ``t_(k0) = k0 / rate_hz``
        alpha, beta : (N + 1,) arrays, rad, the outer and inner gimbal angles at
            ``t_(k0) .. t_(k0 + N)``, continuous (not wrapped to 2 pi)

        Returns
        -------
        TruthChunk, with ``alpha``, ``beta`` the given angles at the sample ends

        Raises
        ------
        TruthError
            If ``k0 < 0``, the arrays differ in shape, are not 1-D of length >= 1 or not
            finite.
        """
        if isinstance(k0, bool) or not isinstance(k0, int | np.integer) or k0 < 0:
            raise TruthError(f'k0 = {k0!r}: allowed: an integer >= 0')
        a = np.asarray(alpha, dtype=np.float64)
        b = np.asarray(beta, dtype=np.float64)
        if a.ndim != 1 or a.shape != b.shape or a.shape[0] < 1:
            raise TruthError(f'alpha, beta: shapes {a.shape}, {b.shape}; allowed: equal (N + 1,) '
                             'with N >= 0')
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise TruthError('alpha, beta: allowed: finite angles [rad]')
        k0 = int(k0)
        n = a.shape[0] - 1
        ticks = np.arange(k0, k0 + n + 1, dtype=np.int64) / self.rate_hz
        # One linear segment per sample, starting at its tick; a resting segment covers
        # [0, t_(k0)) so that the profile starts at 0 like a compiled scheme.
        # The angles were evaluated at the float ticks, so the step over their rounded
        # spacing is the profile's rate (to an ulp); the kernel then integrates it over
        # exactly 1 / rate_hz, as it does the profile's.
        start = ticks[:-1]
        spacing = ticks[1:] - ticks[:-1]
        outer0, inner0 = a[:-1], b[:-1]
        outer_rate = (a[1:] - a[:-1]) / spacing
        inner_rate = (b[1:] - b[:-1]) / spacing
        if k0 > 0:
            start = np.concatenate([[0.0], start])
            outer0 = np.concatenate([a[:1], outer0])
            inner0 = np.concatenate([b[:1], inner0])
            outer_rate = np.concatenate([[0.0], outer_rate])
            inner_rate = np.concatenate([[0.0], inner_rate])
        zeros = np.zeros(start.shape[0])
        # A period beyond the last tick: the profile never repeats within the samples.
        profile = GimbalProfile(
            period=float(ticks[-1]) + 1.0, start=np.ascontiguousarray(start),
            outer0=np.ascontiguousarray(outer0), outer_rate0=np.ascontiguousarray(outer_rate),
            outer_acc=zeros, inner0=np.ascontiguousarray(inner0),
            inner_rate0=np.ascontiguousarray(inner_rate), inner_acc=zeros,
            step=np.zeros(start.shape[0], dtype=np.int64), net_outer=0.0, net_inner=0.0,
        )
        chunk = self._run(k0, k0 + n, profile, self._C_p_m)[0]
        return TruthChunk(t=chunk.t, dtheta_m=chunk.dtheta_m, dv_m=chunk.dv_m,
                          alpha=a[1:].copy(), beta=b[1:].copy())

    def _run(self, k0: int, k1: int, profile: GimbalProfile, C_p_m: Array
             ) -> list[TruthChunk]:
        n = k1 - k0
        mounts = C_p_m.shape[0]
        out = _TruthArrays(t=np.empty(n), dtheta_m=np.empty((mounts, n, 3)),
                           dv_m=np.empty((mounts, n, 3)), alpha=np.empty(n), beta=np.empty(n))
        _truth_kernel(k0, k1, self.rate_hz, _profile_tuple(profile), self._tilt,
                      self._sways, self._tables, self._quadrature, self._course,
                      MERIDIAN_ARC_COEFFICIENTS, C_p_m, tuple(out))
        return [TruthChunk(t=out.t, dtheta_m=out.dtheta_m[j], dv_m=out.dv_m[j],
                           alpha=out.alpha, beta=out.beta) for j in range(mounts)]

    def chunks(self, n_samples: int, chunk_size: int = 100_000) -> Iterator[TruthChunk]:
        """
        Samples ``1 .. n_samples`` as consecutive :class:`TruthChunk` of ``chunk_size``.

        Raises
        ------
        TruthError
            If ``n_samples < 0`` or ``chunk_size < 1``.
        """
        if n_samples < 0 or chunk_size < 1:
            raise TruthError(f'(n_samples, chunk_size) = ({n_samples!r}, {chunk_size!r}): '
                             'allowed: n_samples >= 0, chunk_size >= 1')
        for k0 in range(0, n_samples, chunk_size):
            yield self.increments(k0, min(k0 + chunk_size, n_samples))
