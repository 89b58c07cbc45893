"""
True IMU increments: analytic kinematics integrated by Gauss-Legendre quadrature.

The rates and specific force of the vehicle and the turntable are analytic; each sample
interval is integrated by Gauss-Legendre quadrature.

The IMU sits on the inner gimbal: ``C_m_n = C_b_n @ C_p_b @ C_m_p``. Its true outputs, in
``m`` (DESIGN section 3), are::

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
own angle stays exact, since the ends are the true angles. (Measured on a 1 deg/s^2 scheme
under the default sway: 1.2e-8 m/s and 9e-11 rad at most.)

This is analytic kinematics plus quadrature, independent of the strapdown algorithm that
integrates the increments back.
"""

from collections.abc import Iterator
from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._jit import jit
from rins_core.earth import E2, OMEGA_IE, A, normal_gravity_kernel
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

# sway parameter rows in the (5, 3) array handed to the kernel; columns heading, pitch, roll
_AMP, _OMEGA, _PHASE, _MEAN, _PERIOD = 0, 1, 2, 3, 4
# environment vector handed to the kernel
(_ENV_LAT0, _ENV_H, _ENV_VE, _ENV_VN, _ENV_W, _ENV_F) = (0, 1, 2, 3, 4, 7)
_ENV_SIZE = 10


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
def _environment(latitude: float, height: float, v_e: float, v_n: float,
                 env: Array) -> None:
    """``w_in_n`` and ``f_n`` (minus ``dv_n/dt``, zero here) into ``env[4:10]``."""
    s = math.sin(latitude)
    c = math.cos(latitude)
    w2 = 1.0 - E2 * s * s
    # The radii exactly as rins_core.earth.radii_kernel computes them.
    R_M = A * (1.0 - E2) / (w2 * math.sqrt(w2))
    R_N = A / math.sqrt(w2)
    # Transport rate w_en_n = [-v_N/(R_M+h), v_E/(R_N+h), v_E tan L/(R_N+h)].
    wen_x = -v_n / (R_M + height)
    wen_y = v_e / (R_N + height)
    wen_z = v_e * s / (c * (R_N + height))
    env[_ENV_W] = wen_x
    env[_ENV_W + 1] = OMEGA_IE * c + wen_y
    env[_ENV_W + 2] = OMEGA_IE * s + wen_z
    # f_n = (2 w_ie_n + w_en_n) x v_n - g_n with v_n = [v_E, v_N, 0], g_n = [0, 0, -g].
    wx = wen_x
    wy = 2.0 * OMEGA_IE * c + wen_y
    wz = 2.0 * OMEGA_IE * s + wen_z
    env[_ENV_F] = -wz * v_n
    env[_ENV_F + 1] = wz * v_e
    env[_ENV_F + 2] = wx * v_n - wy * v_e + normal_gravity_kernel(latitude, height)


@jit
def _rates_b(
    sps: float, cps: float, dps: float, sth: float, cth: float, dth: float,
    sga: float, cga: float, dga: float, env: Array,
) -> tuple[float, float, float, float, float, float]:
    """``w_ib_b`` and ``f_b`` from sines, cosines and rates of the Euler angles."""
    wx = env[_ENV_W]
    wy = env[_ENV_W + 1]
    wz = env[_ENV_W + 2]
    fx = env[_ENV_F]
    fy = env[_ENV_F + 1]
    fz = env[_ENV_F + 2]
    # n -> heading-rotated: Rz(-psi); then add the heading rate about that z axis.
    ux = cps * wx + sps * wy
    uy = cps * wy - sps * wx
    uz = wz + dps
    gx = cps * fx + sps * fy
    gy = cps * fy - sps * fx
    gz = fz
    # Rx(-theta), then the pitch rate about x.
    vx = ux + dth
    vy = cth * uy + sth * uz
    vz = cth * uz - sth * uy
    hx = gx
    hy = cth * gy + sth * gz
    hz = cth * gz - sth * gy
    # Ry(-gamma), then the roll rate about y: w_ib_b and f_b.
    return (cga * vx - sga * vz, vy + dga, sga * vx + cga * vz,
            cga * hx - sga * hz, hy, sga * hx + cga * hz)


@jit
def _b_to_p(
    bx: float, by: float, bz: float, ex: float, ey: float, ez: float,
    sal: float, cal: float, dal: float, sbe: float, cbe: float, dbe: float,
    cdl: float, sdl: float,
) -> tuple[float, float, float, float, float, float]:
    """``w_ip_p`` and ``f_p`` from ``w_ib_b``, ``f_b`` and the gimbal angles and rates."""
    # b -> outer gimbal: Rz(-alpha), then the outer rate about b's z axis.
    px = cal * bx + sal * by
    py = cal * by - sal * bx
    pz = bz + dal
    qx = cal * ex + sal * ey
    qy = cal * ey - sal * ex
    qz = ez
    # Axis tilt Ry(delta) (identity for an ideal turntable).
    if sdl != 0.0:
        px, pz = cdl * px + sdl * pz, cdl * pz - sdl * px
        qx, qz = cdl * qx + sdl * qz, cdl * qz - sdl * qx
    # Rx(-beta), then the inner rate about p's x axis: w_ip_p and f_p.
    return (px + dbe, cbe * py + sbe * pz, cbe * pz - sbe * py,
            qx, cbe * qy + sbe * qz, cbe * qz - sbe * qy)


@jit
def _segment_end(c: int, s: int, period: float, start: Array) -> float:
    if s + 1 < start.shape[0]:
        return float(c * period + start[s + 1])
    return (c + 1) * period


@jit
def _gimbal(t: float, c: int, s: int, period: float, start: Array, angle0: Array,
            rate0: Array, acc: Array, net: float) -> tuple[float, float]:
    """Angle and rate of one gimbal at ``t`` in segment ``s`` of cycle ``c``."""
    tau = t - (c * period + start[s])
    return (angle0[s] + tau * (rate0[s] + 0.5 * acc[s] * tau) + c * net,
            rate0[s] + acc[s] * tau)


@jit
def _profile_angles(
    t: float, hint: int, period: float, start: Array, outer0: Array, outer_rate0: Array,
    outer_acc: Array, net_outer: float, inner0: Array, inner_rate0: Array, inner_acc: Array,
    net_inner: float,
) -> tuple[float, float]:
    """
    Gimbal angles at ``t`` exactly as :func:`rins_core.turntable.gimbal_state` computes them.

    The same operations in the same order, so the bits agree; the segment search starts from
    ``hint`` (the integrator's current segment) instead of bisecting.
    """
    cycle = math.floor(t / period)
    tau = t - cycle * period
    n_seg = start.shape[0]
    k = min(max(hint, 0), n_seg - 1)
    # The last k with start[k] <= tau (0 if none): searchsorted(..., 'right') - 1, clipped.
    while k + 1 < n_seg and start[k + 1] <= tau:
        k += 1
    while k > 0 and start[k] > tau:
        k -= 1
    dt = tau - start[k]
    alpha = outer0[k] + dt * (outer_rate0[k] + 0.5 * outer_acc[k] * dt) + cycle * net_outer
    beta = inner0[k] + dt * (inner_rate0[k] + 0.5 * inner_acc[k] * dt) + cycle * net_inner
    return float(alpha), float(beta)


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
def _truth_kernel(
    k0: int, k1: int, rate_hz: float,
    period: float, start: Array, outer0: Array, outer_rate0: Array, outer_acc: Array,
    inner0: Array, inner_rate0: Array, inner_acc: Array, net_outer: float, net_inner: float,
    cos_delta: float, sin_delta: float,
    sway: Array, node_x: Array, node_w: Array, sway_cm1: Array, sway_sn: Array,
    table_sin: Array, table_cos: Array, env0: Array, arc: Array, C_p_m: Array,
    t_out: Array, dtheta_out: Array, dv_out: Array, alpha_out: Array, beta_out: Array,
) -> None:
    """
    True increments of samples ``k0 + 1 .. k1`` into preallocated ``(k1 - k0, ...)`` arrays.

    See the module docstring. ``sway`` is ``(5, 3)`` (amplitude, omega, phase, mean, period
    for heading, pitch, roll); ``sway_cm1``/``sway_sn`` are ``cos(omega d_j) - 1`` and
    ``sin(omega d_j)`` for the node offsets ``d_j = node_x[j] / (2 rate_hz)``;
    ``table_sin/cos[i, r] = sin/cos(omega_i (r + 1/2) / rate_hz)``; ``env0`` holds the
    position, velocity, ``w_in_n`` and ``f_n`` of a course with constant latitude.
    """
    n_nodes = node_x.shape[0]
    n_seg = start.shape[0]
    half = 0.5 / rate_hz
    tol = BREAKPOINT_TOLERANCE
    lat0 = env0[_ENV_LAT0]
    height = env0[_ENV_H]
    v_e = env0[_ENV_VE]
    v_n = env0[_ENV_VN]
    moving = v_n != 0.0
    env = env0.copy()
    node_env = env0.copy()
    base_s = np.zeros(3)
    base_c = np.zeros(3)
    sphi = np.zeros(3)
    cphi = np.zeros(3)
    sx = np.zeros(3)
    cx = np.zeros(3)
    node_s = np.zeros(3)
    node_c = np.zeros(3)
    node_d = np.zeros(3)
    const_s = np.zeros(3)
    const_c = np.zeros(3)
    for i in range(3):
        const_s[i] = math.sin(sway[_MEAN, i])
        const_c[i] = math.cos(sway[_MEAN, i])
    q_cached = -1
    # Segment (cycle c, index s): the first whose end is beyond t_(k0) + tol. Start one cycle
    # early and advance, exactly as the sample loop advances, so chunking cannot matter.
    t_first = k0 / rate_hz
    c = int(math.floor((t_first + tol) / period)) - 1
    s = 0
    seg_c = -(2**62)
    seg_s = -1
    outer_static = True
    inner_static = True
    sa = 0.0
    ca = 1.0
    sb = 0.0
    cb = 1.0
    seg_end = _segment_end(c, s, period, start)
    t_a = t_first
    for k in range(k0 + 1, k1 + 1):
        out = k - k0 - 1
        t_b = k / rate_hz
        while seg_end <= t_a + tol:
            s += 1
            if s == n_seg:
                s = 0
                c += 1
            seg_end = _segment_end(c, s, period, start)
        acc_w0 = 0.0
        acc_w1 = 0.0
        acc_w2 = 0.0
        acc_f0 = 0.0
        acc_f1 = 0.0
        acc_f2 = 0.0
        if seg_end >= t_b - tol:
            # Fast path: one smooth piece. Exact values at the midpoint, nodes by offsets.
            j = k - 1
            q = j // BLOCK
            r = j - q * BLOCK
            if q != q_cached:
                for i in range(3):
                    phase = sway[_OMEGA, i] * _block_time(q, rate_hz, sway[_PERIOD, i]) \
                        + sway[_PHASE, i]
                    base_s[i] = math.sin(phase)
                    base_c[i] = math.cos(phase)
                q_cached = q
            for i in range(3):
                if sway[_AMP, i] == 0.0:
                    sx[i] = const_s[i]
                    cx[i] = const_c[i]
                else:
                    ts = table_sin[i, r]
                    tc = table_cos[i, r]
                    sphi[i] = base_s[i] * tc + base_c[i] * ts
                    cphi[i] = base_c[i] * tc - base_s[i] * ts
                    # sin/cos(mean + A sin phi) from the constant sin/cos(mean).
                    sx[i], cx[i] = _sincos_add(const_s[i], const_c[i],
                                               sway[_AMP, i] * sphi[i])
            if c != seg_c or s != seg_s:
                seg_c = c
                seg_s = s
                outer_static = outer_rate0[s] == 0.0 and outer_acc[s] == 0.0
                inner_static = inner_rate0[s] == 0.0 and inner_acc[s] == 0.0
                if outer_static:
                    a0 = outer0[s] + c * net_outer
                    sa = math.sin(a0)
                    ca = math.cos(a0)
                if inner_static:
                    b0 = inner0[s] + c * net_inner
                    sb = math.sin(b0)
                    cb = math.cos(b0)
            t_m = t_a + half
            da_m = 0.0
            db_m = 0.0
            if not outer_static:
                a_m, da_m = _gimbal(t_m, c, s, period, start, outer0, outer_rate0, outer_acc,
                                    net_outer)
                sa = math.sin(a_m)
                ca = math.cos(a_m)
            if not inner_static:
                b_m, db_m = _gimbal(t_m, c, s, period, start, inner0, inner_rate0, inner_acc,
                                    net_inner)
                sb = math.sin(b_m)
                cb = math.cos(b_m)
            lat_m = lat0
            lat_rate = 0.0
            lat_acc = 0.0
            if moving:
                lat_m = rhumb_latitude_kernel(lat0, height, v_n * t_m, arc)
                sl = math.sin(lat_m)
                w2 = 1.0 - E2 * sl * sl
                R_M = A * (1.0 - E2) / (w2 * math.sqrt(w2))
                lat_rate = v_n / (R_M + height)
                # d2L/dt2 = -Ldot^2 R_M'/(R_M + h), R_M' = 3 R_M e^2 sin L cos L / w^2.
                lat_acc = (-lat_rate * lat_rate * 3.0 * R_M * E2 * sl * math.cos(lat_m)
                           / (w2 * (R_M + height)))
            static = outer_static and inner_static
            for jn in range(n_nodes):
                d = node_x[jn] * half
                for i in range(3):
                    if sway[_AMP, i] == 0.0:
                        node_s[i] = sx[i]
                        node_c[i] = cx[i]
                        node_d[i] = 0.0
                    else:
                        cm1 = sway_cm1[i, jn]
                        sn = sway_sn[i, jn]
                        # phase offset: sin(phi + e) - sin(phi), cos(phi + e)
                        ds = sphi[i] * cm1 + cphi[i] * sn
                        cp = cphi[i] + (cphi[i] * cm1 - sphi[i] * sn)
                        node_d[i] = sway[_AMP, i] * sway[_OMEGA, i] * cp
                        node_s[i], node_c[i] = _sincos_add(sx[i], cx[i], sway[_AMP, i] * ds)
                if outer_static:
                    sa_j = sa
                    ca_j = ca
                    da_j = 0.0
                else:
                    sa_j, ca_j = _sincos_add(sa, ca, d * (da_m + 0.5 * outer_acc[s] * d))
                    da_j = da_m + outer_acc[s] * d
                if inner_static:
                    sb_j = sb
                    cb_j = cb
                    db_j = 0.0
                else:
                    sb_j, cb_j = _sincos_add(sb, cb, d * (db_m + 0.5 * inner_acc[s] * d))
                    db_j = db_m + inner_acc[s] * d
                if moving:
                    _environment(lat_m + d * (lat_rate + 0.5 * lat_acc * d), height, v_e, v_n,
                                 node_env)
                    e = node_env
                else:
                    e = env
                w0, w1, w2_, f0, f1, f2 = _rates_b(
                    node_s[0], node_c[0], node_d[0], node_s[1], node_c[1], node_d[1],
                    node_s[2], node_c[2], node_d[2], e)
                if not static:
                    w0, w1, w2_, f0, f1, f2 = _b_to_p(w0, w1, w2_, f0, f1, f2, sa_j, ca_j,
                                                      da_j, sb_j, cb_j, db_j, cos_delta,
                                                      sin_delta)
                wt = node_w[jn]
                acc_w0 += wt * w0
                acc_w1 += wt * w1
                acc_w2 += wt * w2_
                acc_f0 += wt * f0
                acc_f1 += wt * f1
                acc_f2 += wt * f2
            if static:
                # Gimbals at rest: b -> p is the same at every node, so rotate the sum once.
                acc_w0, acc_w1, acc_w2, acc_f0, acc_f1, acc_f2 = _b_to_p(
                    acc_w0, acc_w1, acc_w2, acc_f0, acc_f1, acc_f2, sa, ca, 0.0, sb, cb, 0.0,
                    cos_delta, sin_delta)
            scale = half
        else:
            # Slow path: breakpoints inside the interval. Integrate piece by piece with every
            # angle evaluated directly at every node.
            # Offsets u from t_a keep the pieces' lengths summing to exactly 1/rate_hz:
            # T_end - t_a is exact (Sterbenz), where the absolute b - a would round.
            h = 2.0 * half
            u_a = 0.0
            while True:
                while seg_end - t_a <= u_a + tol:
                    s += 1
                    if s == n_seg:
                        s = 0
                        c += 1
                    seg_end = _segment_end(c, s, period, start)
                u_end = seg_end - t_a
                u_b = u_end if u_end < h - tol else h
                mid = 0.5 * (u_a + u_b)
                piece = 0.5 * (u_b - u_a)
                for jn in range(n_nodes):
                    t = t_a + (mid + piece * node_x[jn])
                    for i in range(3):
                        phase = (sway[_OMEGA, i] * float(np.fmod(t, sway[_PERIOD, i]))
                                 + sway[_PHASE, i])
                        x = sway[_MEAN, i] + sway[_AMP, i] * math.sin(phase)
                        node_s[i] = math.sin(x)
                        node_c[i] = math.cos(x)
                        node_d[i] = sway[_AMP, i] * sway[_OMEGA, i] * math.cos(phase)
                    al, da_j = _gimbal(t, c, s, period, start, outer0, outer_rate0, outer_acc,
                                       net_outer)
                    be, db_j = _gimbal(t, c, s, period, start, inner0, inner_rate0, inner_acc,
                                       net_inner)
                    if moving:
                        _environment(rhumb_latitude_kernel(lat0, height, v_n * t, arc),
                                     height, v_e, v_n, node_env)
                        e = node_env
                    else:
                        e = env
                    w0, w1, w2_, f0, f1, f2 = _rates_b(
                        node_s[0], node_c[0], node_d[0], node_s[1], node_c[1], node_d[1],
                        node_s[2], node_c[2], node_d[2], e)
                    w0, w1, w2_, f0, f1, f2 = _b_to_p(
                        w0, w1, w2_, f0, f1, f2, math.sin(al), math.cos(al), da_j,
                        math.sin(be), math.cos(be), db_j, cos_delta, sin_delta)
                    wt = node_w[jn] * piece
                    acc_w0 += wt * w0
                    acc_w1 += wt * w1
                    acc_w2 += wt * w2_
                    acc_f0 += wt * f0
                    acc_f1 += wt * f1
                    acc_f2 += wt * f2
                if u_b == h:
                    break
                u_a = u_b
            scale = 1.0
        # m is fixed to p: integral of C_p_m x = C_p_m integral of x.
        acc_w0 *= scale
        acc_w1 *= scale
        acc_w2 *= scale
        acc_f0 *= scale
        acc_f1 *= scale
        acc_f2 *= scale
        for row in range(3):
            dtheta_out[out, row] = (C_p_m[row, 0] * acc_w0 + C_p_m[row, 1] * acc_w1
                                    + C_p_m[row, 2] * acc_w2)
            dv_out[out, row] = (C_p_m[row, 0] * acc_f0 + C_p_m[row, 1] * acc_f1
                                + C_p_m[row, 2] * acc_f2)
        t_out[out] = t_b
        alpha_out[out], beta_out[out] = _profile_angles(
            t_b, s if t_b < seg_end else s + 1, period, start, outer0, outer_rate0,
            outer_acc, net_outer, inner0, inner_rate0, inner_acc, net_inner)
        t_a = t_b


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
        self._sway = np.array([[w.amplitude for w in sways], [w.omega for w in sways],
                               [w.phase for w in sways], [w.mean for w in sways],
                               [w.period for w in sways]])
        x, w = np.polynomial.legendre.leggauss(self.nodes)
        self._node_x = np.ascontiguousarray(x)
        self._node_w = np.ascontiguousarray(w)
        offsets = self._node_x * (0.5 / self.rate_hz)
        omega = self._sway[_OMEGA][:, None]
        self._sway_cm1 = -2.0 * np.sin(0.5 * omega * offsets) ** 2
        self._sway_sn = np.sin(omega * offsets)
        mids = (np.arange(BLOCK) + 0.5) / self.rate_hz
        self._table_sin = np.ascontiguousarray(np.sin(omega * mids))
        self._table_cos = np.ascontiguousarray(np.cos(omega * mids))
        env = np.zeros(_ENV_SIZE)
        env[_ENV_LAT0] = sc.latitude
        env[_ENV_H] = sc.height
        env[_ENV_VE] = sc.velocity_east
        env[_ENV_VN] = sc.velocity_north
        _environment(sc.latitude, sc.height, sc.velocity_east, sc.velocity_north, env)
        self._env = env
        delta = 0.0 if self.turntable is None else self.turntable.imperfections.nonorthogonality
        self._cos_delta = math.cos(delta)
        self._sin_delta = math.sin(delta)
        self._C_p_m = np.ascontiguousarray(self.C_m_p.T)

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
        if isinstance(k0, bool) or isinstance(k1, bool) or not (
                isinstance(k0, int | np.integer) and isinstance(k1, int | np.integer)) \
                or not 0 <= k0 <= k1:
            raise TruthError(f'(k0, k1) = ({k0!r}, {k1!r}): allowed: integers 0 <= k0 <= k1')
        if self.turntable is None:
            raise TruthError('increments: this generator has no turntable profile; use '
                             'increments_at_ticks with the gimbal angles')
        return self._run(int(k0), int(k1), self.turntable.profile)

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
        chunk = self._run(k0, k0 + n, profile)
        return TruthChunk(t=chunk.t, dtheta_m=chunk.dtheta_m, dv_m=chunk.dv_m,
                          alpha=a[1:].copy(), beta=b[1:].copy())

    def _run(self, k0: int, k1: int, p: GimbalProfile) -> TruthChunk:
        n = k1 - k0
        t = np.empty(n)
        dtheta_m = np.empty((n, 3))
        dv_m = np.empty((n, 3))
        alpha = np.empty(n)
        beta = np.empty(n)
        _truth_kernel(
            k0, k1, self.rate_hz,
            p.period, p.start, p.outer0, p.outer_rate0, p.outer_acc,
            p.inner0, p.inner_rate0, p.inner_acc, p.net_outer, p.net_inner,
            self._cos_delta, self._sin_delta,
            self._sway, self._node_x, self._node_w, self._sway_cm1, self._sway_sn,
            self._table_sin, self._table_cos, self._env, MERIDIAN_ARC_COEFFICIENTS,
            self._C_p_m, t, dtheta_m, dv_m, alpha, beta,
        )
        return TruthChunk(t=t, dtheta_m=dtheta_m, dv_m=dv_m, alpha=alpha, beta=beta)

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
