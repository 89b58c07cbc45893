"""
Coarse alignment in an inertial frame: the IMU attitude from the gravity direction over time.

On a moored, swaying ship whose turntable already turns, the specific force seen by the
IMU changes direction all the time, so it cannot simply be averaged (analytic alignment).
The inertial-frame method (Qin, Yan et al.; PSINS ``aligni0``) works in two frames that do
not rotate in inertial space:

- ``m0``, the IMU frame ``m`` frozen at the start ``t_0``;
- ``n0``, the navigation frame ``n`` (ENU at the known position) frozen at ``t_0``.

Both are inertial, so ``C_m0_n0 = C_m_n(t_0)`` is one constant matrix. The gyro increments
carry every rotation of ``m`` in inertial space (sway, gimbals and Earth rate together), so
integrating them gives ``C_m_m0(t)`` with no knowledge of the gimbals; the velocity
increments, rotated into ``m0`` and summed, give

    V_m0(t) = integral_0^t C_m_m0 f_m dt.

For a vehicle at rest relative to the Earth (the sway turns but does not move the IMU:
no lever arm) the specific force is ``f_n = [0, 0, g]``, and ``n`` turns in ``n0`` about
the Earth's axis ``u = [0, cos L, sin L]`` at ``Omega``: ``C_n_n0(t) = R_u(Omega t)``, so

    V_n0(t) = g integral_0^t R_u(Omega s) e_U ds
            = g [e_U sin(Omega t) / Omega + (u x e_U) (1 - cos(Omega t)) / Omega
                 + u (u . e_U) (t - sin(Omega t) / Omega)]

in closed form. ``V_n0(t_j) = C_m0_n0 V_m0(t_j)`` at every epoch ``t_j``: the attitude is the
solution of Wahba's problem over the epochs (an SVD, Markley 1988), which for two epochs is
the double-vector method. The gravity direction turns toward East at ``Omega cos L``; that
turn is what fixes the heading, so the heading error falls like ``1 / t`` while the level is
set at once. The attitude at the end ``t`` is then

    C_m_n(t) = C_n0_n(t) C_m0_n0 C_m_m0(t),   C_n0_n(t) = R_u(Omega t)^T.

The vehicle attitude follows from the encoder readings as for the strapdown
(:func:`rins_core.compensation.vehicle_attitude`).

Integration: per sample, the rotation vector with the two-sample coning correction
``dtheta_k + 1/12 dtheta_{k-1} x dtheta_k``, and the velocity increment with rotation and
sculling compensation ``dv_k + 1/2 dtheta_k x dv_k + 1/12 (dtheta_{k-1} x dv_k +
dv_{k-1} x dtheta_k)`` in ``m(k-1)``: the gimbals turn 0.06 deg a sample at 6 deg/s, and
without the rotation term the velocity sum would tilt by a few arcsec per move. This needs
only a few tenths of a degree of heading (the fine alignment takes over), so the forms of
docs/design.md section 4 are ample.

Accuracy: the level error is set by the accelerometer errors (about ``bias / g``); the
heading error by the error of the gravity turn, ``Omega cos L t`` (0.43 deg after 120 s at
30.6 deg), against changes of tilt of the integrated frame, dominated on a turntable by the
gyro scale-factor and installation errors acting on the gimbal moves (a few arcsec per
move): tenths of a degree after 120 s.

References
----------
Qin, Yan, Gu & Zheng 2005, J. Chinese Inertial Technol. 13(3): inertial-frame alignment.
Yan Gongmin, PSINS toolbox, ``aligni0.m``.
Markley 1988, J. Astronaut. Sci. 36(3) 245-258: Wahba's problem by the SVD.
"""

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._jit import jit
from rins_core.earth import OMEGA_IE, normal_gravity
from rins_core.params import ConfigError
from rins_core.rotation import dcm_from_quat, dcm_from_rotvec
from rins_core.strapdown import Calibration

Array = NDArray[np.float64]

# Layout of the integration state carried between chunks.
_Q = slice(0, 4)          # q_m_m0 [x, y, z, w]
_V = slice(4, 7)          # V_m0, m/s
_THETA_PREV = slice(7, 10)  # previous compensated angle increment, rad, m
_DV_PREV = slice(10, 13)    # previous compensated velocity increment, m/s, m
_STATE_SIZE = 13

MIN_EPOCHS = 2
"""Wahba's problem needs two epochs with non-parallel gravity integrals."""


class CoarseAlignmentError(ConfigError):
    """Bad coarse-alignment input or a solve with too little data; the message names it."""


def _increments(value: ArrayLike, name: str) -> Array:
    a = np.ascontiguousarray(value, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3 or not np.all(np.isfinite(a)):
        raise CoarseAlignmentError(f'{name}: expected finite numbers of shape (N, 3), got '
                                   f'shape {a.shape}')
    return a


@jit
def _inertial_kernel(state: Array, dtheta_m: Array, dv_m: Array, epoch_every: int,
                     first_sample: int, out_v: Array) -> int:
    """
    Integrate ``C_m_m0`` and ``V_m0`` over ``N`` compensated samples, in place.

    Parameters
    ----------
    state : (13,) array: q_m_m0, V_m0, previous dtheta and dv (the layout above)
    dtheta_m, dv_m : (N, 3) arrays, compensated increments (rad, m/s) in ``m``
    epoch_every : int, record ``V_m0`` after every sample ``k`` with ``k % epoch_every == 0``
    first_sample : int, index ``k`` of the first of these samples (1 for the first ever)
    out_v : (M, 3) array, the recorded ``V_m0``

    Returns
    -------
    int, rows of ``out_v`` written

    The quaternion algebra is written out here rather than taken from the strapdown
    kernel's private helpers, which are not a public API; this needs only the forms of
    docs/design.md section 4 to tenths of a degree.
    """
    qx, qy, qz, qw = state[0], state[1], state[2], state[3]
    vx, vy, vz = state[4], state[5], state[6]
    tp0, tp1, tp2 = state[7], state[8], state[9]
    dp0, dp1, dp2 = state[10], state[11], state[12]
    n_out = 0
    for i in range(dtheta_m.shape[0]):
        t0, t1, t2 = dtheta_m[i, 0], dtheta_m[i, 1], dtheta_m[i, 2]
        d0, d1, d2 = dv_m[i, 0], dv_m[i, 1], dv_m[i, 2]
        # Velocity increment in m(k-1): rotation compensation and sculling.
        u0 = d0 + 0.5 * (t1 * d2 - t2 * d1) + (1.0 / 12.0) * (
            (tp1 * d2 - tp2 * d1) + (dp1 * t2 - dp2 * t1))
        u1 = d1 + 0.5 * (t2 * d0 - t0 * d2) + (1.0 / 12.0) * (
            (tp2 * d0 - tp0 * d2) + (dp2 * t0 - dp0 * t2))
        u2 = d2 + 0.5 * (t0 * d1 - t1 * d0) + (1.0 / 12.0) * (
            (tp0 * d1 - tp1 * d0) + (dp0 * t1 - dp1 * t0))
        # C(q) u = u + w r + q_v x r with r = 2 q_v x u.
        r0 = 2.0 * (qy * u2 - qz * u1)
        r1 = 2.0 * (qz * u0 - qx * u2)
        r2 = 2.0 * (qx * u1 - qy * u0)
        vx += u0 + qw * r0 + (qy * r2 - qz * r1)
        vy += u1 + qw * r1 + (qz * r0 - qx * r2)
        vz += u2 + qw * r2 + (qx * r1 - qy * r0)
        # Attitude of m(k) in m0: two-sample coning correction.
        p0 = t0 + (1.0 / 12.0) * (tp1 * t2 - tp2 * t1)
        p1 = t1 + (1.0 / 12.0) * (tp2 * t0 - tp0 * t2)
        p2 = t2 + (1.0 / 12.0) * (tp0 * t1 - tp1 * t0)
        # q <- q * [sin(a/2) p / a, cos(a/2)], the turn of m(k) relative to m(k-1).
        a = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
        half = 0.5 if a == 0.0 else math.sin(0.5 * a) / a
        mx, my, mz, mw = half * p0, half * p1, half * p2, math.cos(0.5 * a)
        qx, qy, qz, qw = (qw * mx + mw * qx + (qy * mz - qz * my),
                          qw * my + mw * qy + (qz * mx - qx * mz),
                          qw * mz + mw * qz + (qx * my - qy * mx),
                          qw * mw - (qx * mx + qy * my + qz * mz))
        norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        qx /= norm
        qy /= norm
        qz /= norm
        qw /= norm
        tp0, tp1, tp2 = t0, t1, t2
        dp0, dp1, dp2 = d0, d1, d2
        if (first_sample + i) % epoch_every == 0:
            out_v[n_out, 0] = vx
            out_v[n_out, 1] = vy
            out_v[n_out, 2] = vz
            n_out += 1
    state[0], state[1], state[2], state[3] = qx, qy, qz, qw
    state[4], state[5], state[6] = vx, vy, vz
    state[7], state[8], state[9] = tp0, tp1, tp2
    state[10], state[11], state[12] = dp0, dp1, dp2
    return n_out


def earth_turn_n0(latitude: float, t: ArrayLike) -> Array:
    """
    ``C_n_n0(t) = R_u(Omega t)``: the navigation frame at ``t`` in the frame frozen at 0.

    Parameters
    ----------
    latitude : float, rad
    t : (...) array, s

    Returns
    -------
    (..., 3, 3) array
    """
    u = np.array([0.0, math.cos(latitude), math.sin(latitude)])
    angle = OMEGA_IE * np.asarray(t, dtype=np.float64)
    return dcm_from_rotvec(angle[..., None] * u)


def gravity_integral_n0(latitude: float, height: float, t: ArrayLike) -> Array:
    """
    ``V_n0(t) = integral_0^t C_n_n0(s) [0, 0, g] ds`` in closed form (module docstring).

    Parameters
    ----------
    latitude : float, rad
    height : float, m
    t : (M,) array, s

    Returns
    -------
    (M, 3) array, m/s
    """
    g = float(normal_gravity(latitude, height))
    t = np.asarray(t, dtype=np.float64)[:, None]
    u = np.array([0.0, math.cos(latitude), math.sin(latitude)])
    e_up = np.array([0.0, 0.0, 1.0])
    w = OMEGA_IE
    wt = w * t
    # t - sin(wt)/w loses digits for small wt; its series is w^2 t^3 / 6 (1 - (wt)^2 / 20).
    t_minus_sin = np.where(wt < 1e-3, w * w * t**3 / 6.0 * (1.0 - wt * wt / 20.0),
                           t - np.sin(wt) / w)
    # 1 - cos(wt) as 2 sin^2(wt / 2): no cancellation for small wt.
    one_minus_cos = 2.0 * np.sin(0.5 * wt) ** 2
    result: Array = g * (e_up * (np.sin(wt) / w) + np.cross(u, e_up) * (one_minus_cos / w)
                         + u * float(u @ e_up) * t_minus_sin)
    return result


def wahba_svd(reference: ArrayLike, observed: ArrayLike) -> Array:
    """
    The rotation ``C`` minimising ``sum_j |reference_j - C observed_j|^2`` (Wahba, by SVD).

    Parameters
    ----------
    reference, observed : (M, 3) arrays, the same vectors in the target and source frame

    Returns
    -------
    (3, 3) array, proper rotation (det +1)
    """
    r = np.asarray(reference, dtype=np.float64)
    b = np.asarray(observed, dtype=np.float64)
    B = r.T @ b
    u, _, vt = np.linalg.svd(B)
    d = np.sign(np.linalg.det(u) * np.linalg.det(vt))
    result: Array = u @ np.diag([1.0, 1.0, d]) @ vt
    return result


class CoarseAlignment:
    """
    Inertial-frame coarse alignment: feed increments in chunks, then :meth:`solve`.

    Parameters
    ----------
    latitude, height : float, rad and m, the known position (moored)
    rate_hz : float, IMU sample rate; sample ``k`` covers ``((k-1)/rate_hz, k/rate_hz]``
        from the start of the alignment
    calibration : Calibration or None, known IMU errors removed first (as the strapdown)
    epoch_s : float, s, spacing of the epochs at which ``V_m0`` enters Wahba's problem
    """

    def __init__(self, *, latitude: float, height: float, rate_hz: float,
                 calibration: Calibration | None = None, epoch_s: float = 1.0) -> None:
        if not abs(latitude) < 0.5 * math.pi:
            raise CoarseAlignmentError(f'latitude = {latitude!r} rad: allowed: |L| < pi/2')
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise CoarseAlignmentError(f'rate_hz = {rate_hz!r}: allowed: finite, > 0')
        every = round(epoch_s * rate_hz)
        if every < 1 or abs(every - epoch_s * rate_hz) > 1e-9 * rate_hz:
            raise CoarseAlignmentError(f'epoch_s = {epoch_s!r}: allowed: a whole number of '
                                       f'samples at {rate_hz:g} Hz')
        self._latitude = float(latitude)
        self._height = float(height)
        self._rate_hz = float(rate_hz)
        self._dt = 1.0 / self._rate_hz
        self._every = int(every)
        cal = calibration if calibration is not None else Calibration()
        gyro_matrix, accel_matrix = cal.inverse_matrices()
        # Writable copies: the kernels take one array type (the calibration's are read-only).
        self._gyro_matrix = np.array(gyro_matrix)
        self._accel_matrix = np.array(accel_matrix)
        self._gyro_bias = np.array(cal.gyro_bias)
        self._accel_bias = np.array(cal.accel_bias)
        self._state = np.zeros(_STATE_SIZE)
        self._state[3] = 1.0
        self._k = 0
        self._epochs: list[Array] = []

    @property
    def sample(self) -> int:
        """Samples integrated so far."""
        return self._k

    @property
    def elapsed_s(self) -> float:
        """Time since the start of the alignment (s)."""
        return self._k * self._dt

    def add(self, dtheta_m: ArrayLike, dv_m: ArrayLike) -> None:
        """
        Integrate the next ``N`` samples of measured increments.

        Parameters
        ----------
        dtheta_m : (N, 3) array, rad, angle increments in ``m``
        dv_m : (N, 3) array, m/s, velocity increments in ``m``
        """
        dtheta = _increments(dtheta_m, 'dtheta_m')
        dv = _increments(dv_m, 'dv_m')
        if dtheta.shape != dv.shape:
            raise CoarseAlignmentError(f'dtheta_m {dtheta.shape} and dv_m {dv.shape}: '
                                       'expected the same number of samples')
        # Known errors: true = inv(I + K + A) (measured - bias dt), as the strapdown does.
        theta = np.ascontiguousarray((dtheta - self._gyro_bias * self._dt) @ self._gyro_matrix.T)
        vel = np.ascontiguousarray((dv - self._accel_bias * self._dt) @ self._accel_matrix.T)
        n = dtheta.shape[0]
        m = (self._k + n) // self._every - self._k // self._every
        out = np.empty((m, 3))
        written = _inertial_kernel(self._state, theta, vel, self._every, self._k + 1, out)
        assert written == m
        self._epochs.extend(out)
        self._k += n

    def solve(self) -> Array:
        """
        The IMU attitude ``C_m_n`` at the end of the last sample added.

        Raises
        ------
        CoarseAlignmentError
            With fewer than :data:`MIN_EPOCHS` epochs.
        """
        if len(self._epochs) < MIN_EPOCHS:
            raise CoarseAlignmentError(
                f'coarse alignment after {self.elapsed_s:g} s: needs at least {MIN_EPOCHS} '
                f'epochs of {self._every * self._dt:g} s')
        observed = np.array(self._epochs)
        t = np.arange(1, len(self._epochs) + 1) * self._every * self._dt
        reference = gravity_integral_n0(self._latitude, self._height, t)
        C_m0_n0 = wahba_svd(reference, observed)
        C_m_m0 = dcm_from_quat(self._state[_Q])
        C_n0_n = earth_turn_n0(self._latitude, self.elapsed_s).T
        result: Array = C_n0_n @ C_m0_n0 @ C_m_m0
        return result
