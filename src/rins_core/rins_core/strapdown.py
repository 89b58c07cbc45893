"""
Strapdown navigation in ``n`` (ENU): IMU attitude ``C_m_n``, velocity, latitude, longitude.

The navigator integrates the IMU's own attitude ``C_m_n``, its Earth-referenced velocity
``v_n``, latitude and longitude from the increments of the IMU.

By default the height is held at the reference (docs/design.md section 4: a marine INS; the
vertical channel is unstable and the paper ignores it). The vertical channel is simply not
integrated: after every update ``v_U = 0`` and ``h = h_ref``, and the horizontal equations see
``v_U = 0``. In ENU the normal gravity ``g_n = [0, 0, -g]`` has an Up component only, so with
the vertical channel dropped it cancels from the horizontal equations identically and is not
evaluated at all (nor is the Up specific force). ``vertical_channel='free'`` or ``'damped'``
integrates it instead (see "Vertical channel" below).

Algorithm (one update per sample, previous-sample forms; Savage 1998)
-----------------------------------------------------------------------
With the increments ``dtheta_k``, ``dv_k`` over ``(t_{k-1}, t_k]`` in ``m`` and
``dt = t_k - t_{k-1}``, each step one compiled stage, called in turn by
:func:`strapdown_kernel` (the stages are importable, for filters and calibration):

1. Known IMU errors are removed: ``true = inv(I + K + A) (measured - bias dt)``
   (:func:`compensate_increment`).
2. Earth quantities at the interval midpoint, extrapolated from the last change of the
   state (``L_mid = L_{k-1} + (L_{k-1} - L_{k-2}) / 2``, likewise ``v_mid``): WGS-84 radii,
   ``w_ie_n``, ``w_en_n`` (:func:`earth_and_transport_rate`) and ``zeta = w_in_n dt``, the
   rotation of ``n(k)`` relative to ``n(k-1)`` over the interval
   (:func:`navigation_frame_rotation`).
3. Velocity: ``dv_sf_m = dv_k + 1/2 dtheta_k x dv_k + 1/6 dtheta_k x (dtheta_k x dv_k)
   + 1/12 (dtheta_{k-1} x dv_k + dv_{k-1} x dtheta_k)`` (rotation compensation through
   second order in ``dtheta``, and sculling; in ``m(k-1)``; :func:`specific_force_increment`),
   then
   ``dv_sf_n = (I - 1/2 [zeta x]) C_m_n(k-1) dv_sf_m`` and
   ``v_k = v_{k-1} + dv_sf_n + (g_n - (2 w_ie_n + w_en_n) x v_mid) dt``, horizontal
   components only (:func:`velocity_update`).
4. Position, trapezoidal in velocity: ``L_k = L_{k-1} + v_N,avg dt / (R_M + h)``,
   ``lambda_k = lambda_{k-1} + v_E,avg dt / ((R_N + h) cos L)`` with
   ``v_avg = (v_{k-1} + v_k) / 2`` and the radii and ``cos L`` at ``L_mid``
   (:func:`position_increment`, summed with compensation).
5. Attitude: ``phi_k = dtheta_k + 1/12 dtheta_{k-1} x dtheta_k`` (two-sample coning
   correction, previous-sample form; docs/design.md section 4) or, by default,
   ``phi_k = dtheta_k + (1/6 dtheta_{k-1} - 1/24 dtheta_{k-2}) x dtheta_k`` (three-sample,
   see below) is the rotation vector of ``m(k)`` relative to ``m(k-1)``
   (:func:`coning_rotation_vector`);
   ``C_m_n(k) = C_n(k-1)_n(k) C_m_n(k-1) C_m(k)_m(k-1)`` with
   ``C_m(k)_m(k-1) = exp([phi_k x])`` and ``C_n(k-1)_n(k) = exp(-[zeta x])``
   (:func:`attitude_update`).

The attitude is propagated as the quaternion ``q_m_n`` ``[x, y, z, w]``, normalised after
every update (see :func:`attitude_update` for why). The first sample of a run has no
previous increments and no previous state change: the coning and sculling corrections and
the midpoint extrapolation are zero there (one sample's second-order terms, once); the
second sample uses the two-sample coning form.

Coning: two or three samples
----------------------------
For a rate ``w(t) = a + b t + c t^2`` the coning part of the rotation vector over one
interval is ``1/12 a x b dt^3 + 1/12 a x c dt^4 + O(dt^5)``. The two-sample form is exact
for the first term and misses the second, ``1/24 w x w'' dt^4`` per sample. On a turntable
that term does not average out: turning at ``W`` about the vertical, the sway rate seen in
``m`` turns too, ``w x w''`` holds ``2 W^2 w'_sway``, and when the moves start at the same
sway phase (zha16's outer moves all start at multiples of 60 s, so at one phase of the
Table 4 pitch sway, period 12 s) every move leaves the same error about East, like a small
gyro drift. Fitting the quadratic through the previous two increments,
``(1/6 dtheta_{k-1} - 1/24 dtheta_{k-2}) x dtheta_k`` is exact for both terms (for
linear rates it equals the two-sample form). What each form costs on an error-free run is
measured in docs/design.md section 4.2.

Gimbal rate steps
-----------------
The previous-sample coning and sculling terms estimate the motion inside an interval from
the previous one, assuming rates and specific force smooth across ``t_{k-1}``. An ideal
turntable (the design's default profile) jumps from rest to 6 deg/s exactly at a sample tick;
there the estimate is wrong by ``1/12 w_sway x w_gimbal dt^2`` (4e-8 rad, 0.009 arcsec, at
100 Hz for the Table 4 sway) and ``1/12 f x w_gimbal dt^2`` (8e-6 m/s) at every start and
stop, which do not cancel (docs/design.md section 4.4 has the measured cost).

The navigation computer knows the steps: it reads the gimbal rates, which change by
``dw`` (in ``m``) at ``t_{k-1}``. The caller passes ``c = dw dt`` as ``gimbal_rate_change``
(:class:`rins_core.compensation.GimbalRateSteps` computes it from the joint states) and
the previous increments are restated as if the new rate had held over the previous
intervals too, ``dtheta_{k-1} += c`` and ``dtheta_{k-2} += c``, before the corrections
extrapolate from them (zero rows of ``c`` change nothing).

That is the first-order part of the restatement. The rest is the turn of ``m`` inside the
previous intervals at the changed rate, which tilts the vehicle's rate and the specific
force seen in ``m`` by about ``c x w dt / 2`` and ``c x f dt / 2``; its share of the
corrections is some 1e-14 rad (and 4e-9 m/s) per step. Restating those second-order terms
as well did not improve the error-free runs (docs/design.md section 4.4), so they are left
out.

Vertical channel
----------------
``held`` (the default) is the paper's choice above. ``free`` and ``damped`` add one stage after
the horizontal velocity update (:func:`vertical_update`; the held path does not call it, so
its arithmetic and outputs stay bit for bit those of before):
``v_U,k = v_U,k-1 + dv_sf_U + (-g(L_mid, h_mid) + [-(2 w_ie_n + w_en_n) x v_mid]_U) dt``,
the horizontal components gain the Coriolis terms of ``v_U``, the height advances by the
trapezoid in ``v_U`` and the Earth quantities are taken at the extrapolated midpoint height
(the horizontal equations use ``R + h``). Gravity falls with height, ``-dg/dh = omega_s^2``
(about ``2 g / R``, :func:`rins_core.earth.vertical_gravity_gradient`), so a height error
accelerates itself: ``dh'' = omega_s^2 dh + b`` for an Up specific-force error ``b``, whose
solution ``dh0 cosh(omega_s t) + b / omega_s^2 (cosh(omega_s t) - 1)`` grows with a time
constant ``1 / omega_s`` of about 570 s. ``damped`` adds the classic third-order loop driven
by a height reference ``h_ref`` (:func:`damped_vertical_gains`): with ``e = h - h_ref``,
``h' = v_U - k1 e``, ``v_U' = ... - k2 e - a_c``, ``a_c' = k3 e``; the gains put the three
poles of the height error at ``-1 / tau``, and ``a_c`` converges to a constant Up
specific-force error, leaving no steady height error.

References
----------
Savage 1998, J. Guid. Control Dyn. 21(1) 19-28 (attitude) and 21(2) 208-221 (velocity and
position). Groves 2013, section 5.5 (the local-navigation-frame equations).
"""

from dataclasses import dataclass
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._filter_kernels import (
    SUM_F_N,
    SUMS_ROWS,
    SUMS_SCRATCH_WIDTH,
    SUMS_SIZE,
    dcm_of,
    flush_staged,
    inverse3_kernel,
    stage_sample,
)
from rins_core._jit import jit, jit_inline
from rins_core.earth import (
    OMEGA_IE,
    normal_gravity_kernel,
    radii_kernel,
    vertical_gravity_gradient,
)
from rins_core.imu_model import triad_matrix_kernel
from rins_core.params import ConfigError
from rins_core.rotation import (
    dcm_from_quat,
    dcm_from_rotvec,
    quat_from_dcm,
)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

# Layout of the flat state array updated in place by the kernel.
Q = slice(0, 4)
"""Attitude quaternion ``q_m_n`` ``[x, y, z, w]``."""
QX, QY, QZ, QW = 0, 1, 2, 3
V = slice(4, 7)
"""Velocity ``v_n`` (m/s, E N U; U stays 0)."""
VE, VN, VU = 4, 5, 6
LAT = 7
"""Geodetic latitude (rad)."""
LON = 8
"""Longitude (rad)."""
HEIGHT = 9
"""Height above the ellipsoid (m), held at the reference."""
DTHETA_PREV_X = 10
DTHETA_PREV = slice(DTHETA_PREV_X, DTHETA_PREV_X + 3)
"""Compensated angle increment of the previous sample (rad, ``m``)."""
DV_PREV_X = 13
DV_PREV = slice(DV_PREV_X, DV_PREV_X + 3)
"""Compensated velocity increment of the previous sample (m/s, ``m``)."""
DELTA_V_PREV_E = 16
DELTA_V_PREV = slice(DELTA_V_PREV_E, DELTA_V_PREV_E + 3)
"""Change of ``v_n`` over the previous sample, ``v_{k-1} - v_{k-2}`` (m/s)."""
DELTA_LAT_PREV = 19
"""Change of latitude over the previous sample (rad)."""
SAMPLE = 20
"""Index ``k`` of the last sample processed (an integer held exactly in a float)."""
LAT_COMP = 21
"""Low-order part lost from the latitude sum (rad), of compensated (Kahan) summation."""
LON_COMP = 22
"""Low-order part lost from the longitude sum (rad)."""
DTHETA_PREV2_X = 23
DTHETA_PREV2 = slice(DTHETA_PREV2_X, DTHETA_PREV2_X + 3)
"""Compensated angle increment of the sample before the previous one (rad, ``m``)."""
DELTA_HEIGHT_PREV = 26
"""Change of the height over the previous sample (m; 0 with the vertical channel held)."""
VERTICAL_ACCEL_CORRECTION = 27
"""The damped vertical loop's acceleration correction ``a_c`` (m/s^2), an estimate of the
Up specific-force error (its third, integral gain)."""
HEIGHT_REFERENCE = 28
"""The latest height reference (m) the damped loop compares with."""
HEIGHT_REFERENCE_VALID = 29
"""1.0 once a height reference has arrived (the damped loop acts from then on), else 0.0."""
SUMS_STAGED = 30
"""Samples staged for the interval sums and not yet added (0 or 1: one waiting for its pair,
:func:`rins_core._filter_kernels.flush_staged`)."""
STATE_SIZE = 31

VERTICAL_CHANNELS = {'held': 0, 'free': 1, 'damped': 2}
"""Vertical channel modes by name, and the kernel's code of each (module docstring)."""

# Below this rotation angle (rad) the quaternion of a rotation vector is evaluated by its
# Taylor series through x^6; the first term dropped, x^8 / (2^8 8!), is < 4e-18 there.
_SERIES_LIMIT2 = 0.05**2


CONING_SAMPLES = {'two_sample': 2, 'three_sample': 3}
"""Coning corrections by name, and how many increments each takes."""


class StrapdownError(ConfigError):
    """Bad strapdown configuration or input; the message names the argument."""


@dataclass(frozen=True, init=False, eq=False)
class NavState:
    """
    Navigation state: IMU attitude, velocity and position.

    Attributes
    ----------
    C_m_n : (3, 3) array, IMU (installation frame) to ENU
    v_n : (3,) array, m/s, velocity relative to the Earth, E N U. With the vertical channel
        held (the default) the navigator's vertical velocity is always 0 and an initial
        ``v_U`` is ignored.
    latitude, longitude : float, rad (geodetic)
    height : float, m above the ellipsoid (held constant unless the channel is integrated)
    """

    C_m_n: Array
    v_n: Array
    latitude: float
    longitude: float
    height: float

    def __init__(
        self, *, C_m_n: ArrayLike, v_n: ArrayLike, latitude: float, longitude: float,
        height: float = 0.0,
    ) -> None:
        C = np.array(C_m_n, dtype=np.float64)
        v = np.array(v_n, dtype=np.float64)
        if C.shape != (3, 3) or not np.all(np.isfinite(C)):
            raise StrapdownError(f'C_m_n: expected a finite 3x3 matrix, got {C_m_n!r}')
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise StrapdownError(f'v_n: expected 3 finite numbers, got {v_n!r}')
        if not abs(float(latitude)) < 0.5 * math.pi:
            raise StrapdownError(f'latitude = {latitude!r} rad: allowed: |L| < pi/2')
        for name, value in (('longitude', longitude), ('height', height)):
            if not math.isfinite(float(value)):
                raise StrapdownError(f'{name} = {value!r}: must be finite')
        C.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, 'C_m_n', C)
        object.__setattr__(self, 'v_n', v)
        object.__setattr__(self, 'latitude', float(latitude))
        object.__setattr__(self, 'longitude', float(longitude))
        object.__setattr__(self, 'height', float(height))


def perturbed_state(
    state: NavState, *,
    attitude_error_n: ArrayLike = (0.0, 0.0, 0.0),
    velocity_error_n: ArrayLike = (0.0, 0.0, 0.0),
    latitude_error: float = 0.0,
    longitude_error: float = 0.0,
) -> NavState:
    """
    A state with initial errors added, in the convention of :mod:`rins_core.nav_errors`.

    Parameters
    ----------
    state : NavState, the true state
    attitude_error_n : (3,) array, rad, E N U
        Small-angle attitude error ``phi``: ``C_m_n_nav = exp(-[phi x]) C_m_n``, so
        ``C_m_n_nav @ C_m_n.T ~ I - [phi x]``.
    velocity_error_n : (3,) array, m/s, E N U (the vertical one acts if the channel is integrated)
    latitude_error, longitude_error : float, rad

    Returns
    -------
    NavState
    """
    phi = np.asarray(attitude_error_n, dtype=np.float64)
    dv = np.asarray(velocity_error_n, dtype=np.float64)
    if phi.shape != (3,) or dv.shape != (3,):
        raise StrapdownError('attitude_error_n and velocity_error_n: expected 3 numbers each')
    return NavState(
        C_m_n=dcm_from_rotvec(-phi) @ state.C_m_n,
        v_n=state.v_n + dv,
        latitude=state.latitude + latitude_error,
        longitude=state.longitude + longitude_error,
        height=state.height,
    )


def error_matrix(scale_factor: ArrayLike, installation: ArrayLike) -> Array:
    """
    ``I + K + A`` of one sensor triad, ``measured = (I + K + A) @ true + bias``.

    Parameters
    ----------
    scale_factor : (3,) array, dimensionless (``K = diag(scale_factor)``)
    installation : (6,) array, rad: ``k12 k13 k21 k23 k31 k32`` with ``A[0,1] = k12``,
        ``A[0,2] = k13``, ``A[1,0] = k21``, ``A[1,2] = k23``, ``A[2,0] = k31``,
        ``A[2,1] = k32``

    Returns
    -------
    (3, 3) array
    """
    K = np.asarray(scale_factor, dtype=np.float64)
    k = np.asarray(installation, dtype=np.float64)
    if K.shape != (3,) or k.shape != (6,):
        raise StrapdownError(
            f'scale factor {K.shape} / installation {k.shape}: expected 3 and 6 values'
        )
    result = np.empty((3, 3))
    # A filter's feedback makes these at every update: compiled, straight into I + K + A.
    triad_matrix_kernel(1.0, K, k, result)
    return result


def _triple(value: ArrayLike, name: str, length: int = 3) -> Array:
    a = np.array(value, dtype=np.float64).reshape(-1)
    if a.size == 1:
        a = np.full(length, a[0])
    # On Python floats: a filter's feedback makes a calibration at every update.
    if a.shape != (length,) or not all(map(math.isfinite, a.tolist())):
        raise StrapdownError(f'{name} = {value!r}: expected 1 or {length} finite numbers')
    a.setflags(write=False)
    return a


@dataclass(frozen=True, init=False, eq=False)
class Calibration:
    """
    Known (calibrated) IMU errors, removed from the increments before integration.

    Each value may be given once for all axes or per axis (of ``m``).

    Attributes
    ----------
    gyro_bias : (3,) rad/s
    gyro_scale_factor : (3,) dimensionless
    gyro_installation : (6,) rad, ``k12 k13 k21 k23 k31 k32`` (see :func:`error_matrix`)
    accel_bias : (3,) m/s^2
    accel_scale_factor : (3,) dimensionless
    accel_installation : (6,) rad
    """

    gyro_bias: Array
    gyro_scale_factor: Array
    gyro_installation: Array
    accel_bias: Array
    accel_scale_factor: Array
    accel_installation: Array

    def __init__(
        self, *,
        gyro_bias: ArrayLike = 0.0,
        gyro_scale_factor: ArrayLike = 0.0,
        gyro_installation: ArrayLike = 0.0,
        accel_bias: ArrayLike = 0.0,
        accel_scale_factor: ArrayLike = 0.0,
        accel_installation: ArrayLike = 0.0,
    ) -> None:
        object.__setattr__(self, 'gyro_bias', _triple(gyro_bias, 'gyro_bias'))
        object.__setattr__(self, 'gyro_scale_factor',
                           _triple(gyro_scale_factor, 'gyro_scale_factor'))
        object.__setattr__(self, 'gyro_installation',
                           _triple(gyro_installation, 'gyro_installation', 6))
        object.__setattr__(self, 'accel_bias', _triple(accel_bias, 'accel_bias'))
        object.__setattr__(self, 'accel_scale_factor',
                           _triple(accel_scale_factor, 'accel_scale_factor'))
        object.__setattr__(self, 'accel_installation',
                           _triple(accel_installation, 'accel_installation', 6))

    @classmethod
    def of_checked(cls, *, gyro_bias: Array, gyro_scale_factor: Array,
                   gyro_installation: Array, accel_bias: Array, accel_scale_factor: Array,
                   accel_installation: Array) -> 'Calibration':
        """
        A calibration of float arrays already known to be finite and of the right shapes.

        A filter's feedback makes one at every update, from a kernel that checks its values
        (:func:`rins_core._filter_kernels.triad_feedback_kernel`); the arrays become the
        calibration's own (made read-only).
        """
        self = object.__new__(cls)
        for name, value in (('gyro_bias', gyro_bias), ('gyro_scale_factor', gyro_scale_factor),
                            ('gyro_installation', gyro_installation),
                            ('accel_bias', accel_bias),
                            ('accel_scale_factor', accel_scale_factor),
                            ('accel_installation', accel_installation)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        return self

    def __getstate__(self) -> dict[str, Any]:
        # The cached matrices stay out of a pickle (they would come back writable).
        return {k: v for k, v in self.__dict__.items()
                if k not in ('_error_matrices', '_inverse_matrices')}

    def error_matrices(self) -> tuple[Array, Array]:
        """
        ``I + K + A`` of the gyro and the accelerometer triad (:func:`error_matrix`).

        Computed once per calibration (read-only arrays): a Kalman filter's feedback reads
        those of the calibration it replaces at every update.
        """
        cached: tuple[Array, Array] | None = getattr(self, '_error_matrices', None)
        if cached is None:
            gyro = error_matrix(self.gyro_scale_factor, self.gyro_installation)
            accel = error_matrix(self.accel_scale_factor, self.accel_installation)
            gyro.setflags(write=False)
            accel.setflags(write=False)
            cached = (gyro, accel)
            object.__setattr__(self, '_error_matrices', cached)
        return cached

    def inverse_matrices(self) -> tuple[Array, Array]:
        """``inv(I + K + A)`` of the gyro and the accelerometer triad (computed once)."""
        cached: tuple[Array, Array] | None = getattr(self, '_inverse_matrices', None)
        if cached is not None:
            return cached
        gyro, accel = self.error_matrices()
        inverses = []
        for name, M, K, k in (
                ('gyro', gyro, self.gyro_scale_factor, self.gyro_installation),
                ('accel', accel, self.accel_scale_factor, self.accel_installation)):
            # cond(I + S) <= (1 + |S|) / (1 - |S|) with |S|_2 <= |S|_F: below 3 for a
            # Frobenius norm up to 0.5, far under the limit whatever the rounding, so the
            # SVD (tens of microseconds, at every feedback of a filter) decides only larger
            # errors, with the same outcome as before.
            frobenius = math.sqrt(float(K @ K) + float(k @ k))
            if not frobenius <= 0.5 and np.linalg.cond(M) > 1e3:
                raise StrapdownError(f'{name} scale factor / installation: I + K + A is '
                                     'near singular; allowed: small errors')
            # The adjugate over the determinant: exact to round-off for a matrix this well
            # conditioned, and a fraction of a general inverse's call.
            inverse = np.empty((3, 3))
            determinant = inverse3_kernel(M, inverse)
            if determinant == 0.0 or not math.isfinite(determinant):
                raise StrapdownError(f'{name} scale factor / installation: I + K + A is '
                                     'singular; allowed: small errors')
            inverse.setflags(write=False)
            inverses.append(inverse)
        cached = (inverses[0], inverses[1])
        object.__setattr__(self, '_inverse_matrices', cached)
        return cached


@dataclass(frozen=True, eq=False)
class NavOutput:
    """
    Navigation solution at the recorded samples.

    Attributes
    ----------
    sample : (M,) int array, sample index ``k`` (state at ``t_k = k / rate_hz``)
    time : (M,) array, s
    q_m_n : (M, 4) array, attitude quaternion ``[x, y, z, w]``
    v_n : (M, 3) array, m/s, E N U
    latitude, longitude : (M,) arrays, rad
    height : (M,) array, m (the held reference, or the integrated height)
    """

    sample: IntArray
    time: Array
    q_m_n: Array
    v_n: Array
    latitude: Array
    longitude: Array
    height: Array

    @property
    def C_m_n(self) -> Array:
        """Attitude as direction cosine matrices, ``(M, 3, 3)``."""
        return dcm_from_quat(self.q_m_n)

    def __len__(self) -> int:
        return int(self.sample.shape[0])


@dataclass(frozen=True, eq=False)
class EpochSums:
    """
    A Kalman filter's interval sums at the ``E`` interval ends of a run.

    See :meth:`Strapdown.run_with_interval_sums`.

    Attributes
    ----------
    sample : (E,) int array, the sample ``k`` that ends each interval (counted as in run)
    sums : (E, SUMS_SIZE) array, the interval's sums (:mod:`rins_core._filter_kernels`)
    q_m_n : (E, 4) array, attitude after sample ``k``
    v_n : (E, 2) array, m/s, E N
    latitude, longitude : (E,) arrays, rad
    """

    sample: IntArray
    sums: Array
    q_m_n: Array
    v_n: Array
    latitude: Array
    longitude: Array

    def __len__(self) -> int:
        return int(self.sample.shape[0])


# --------------------------------------------------------------------------------------------
# Compiled stages of one update (Savage 1998; the shape of KF-GINS's insMech). Triads are
# tuples ``(x, y, z)``, in ``m`` or E N U in ``n``; quaternions are tuples ``(x, y, z, w)``.
# Each stage keeps the order of the floating-point operations of the equations as written,
# which the bit-for-bit tests and studies rely on. The per-sample loop of strapdown_kernel
# makes no calls: LLVM inlines the small stages, numba itself the attitude update (jit_inline),
# which LLVM would leave as a call.

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@jit
def _cross(a: Vec3, b: Vec3) -> Vec3:
    """Cross product ``a x b``."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@jit
def _add(a: Vec3, b: Vec3) -> Vec3:
    """``a + b``."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@jit
def _row(a: Array, i: int) -> Vec3:
    """Row ``i`` of an ``(N, 3)`` array."""
    return (a[i, 0], a[i, 1], a[i, 2])


@jit
def _triad_at(a: Array, first: int) -> Vec3:
    """The triad ``a[first:first + 3]`` of a flat array (the state, a bias)."""
    return (a[first], a[first + 1], a[first + 2])


@jit
def _quat_from_rotvec(phi: Vec3) -> Quat:
    """Quaternion ``[x, y, z, w]`` of a rotation vector (rad)."""
    x, y, z = phi
    a2 = x * x + y * y + z * z
    if a2 < _SERIES_LIMIT2:
        # sin(a/2)/a and cos(a/2) through a^6: no square root or trigonometry per sample.
        s = 0.5 - a2 * (1.0 / 48.0 - a2 * (1.0 / 3840.0 - a2 / 645120.0))
        c = 1.0 - a2 * (1.0 / 8.0 - a2 * (1.0 / 384.0 - a2 / 46080.0))
    else:
        a = math.sqrt(a2)
        s = math.sin(0.5 * a) / a
        c = math.cos(0.5 * a)
    return s * x, s * y, s * z, c


@jit
def _quat_multiply(p: Quat, q: Quat) -> Quat:
    """Hamilton product ``p * q``; see :func:`rins_core.rotation.quat_multiply`."""
    px, py, pz, pw = p
    qx, qy, qz, qw = q
    return (
        pw * qx + qw * px + (py * qz - pz * qy),
        pw * qy + qw * py + (pz * qx - px * qz),
        pw * qz + qw * pz + (px * qy - py * qx),
        pw * qw - (px * qx + py * qy + pz * qz),
    )


@jit
def _quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """``C(q) @ v`` for a unit quaternion: ``v + w t + q_v x t`` with ``t = 2 q_v x v``."""
    qx, qy, qz, qw = q
    x, y, z = v
    tx = 2.0 * (qy * z - qz * y)
    ty = 2.0 * (qz * x - qx * z)
    tz = 2.0 * (qx * y - qy * x)
    return (
        x + qw * tx + (qy * tz - qz * ty),
        y + qw * ty + (qz * tx - qx * tz),
        z + qw * tz + (qx * ty - qy * tx),
    )


@jit
def _compensated_add(total: float, compensation: float, value: float) -> tuple[float, float]:
    """
    ``total + value`` by compensated (Kahan) summation; returns the sum and its compensation.

    ``compensation`` carries the low-order part lost from earlier sums (start at 0).
    """
    y = value - compensation
    t = total + y
    return t, (t - total) - y


@jit
def compensate_increment(measured: Vec3, bias_increment: Vec3, inverse_matrix: Array
                         ) -> Vec3:
    """
    Remove the known errors of one triad: ``true = inv(I + K + A) (measured - bias dt)``.

    Parameters
    ----------
    measured : (3,) tuple, the measured increment in ``m`` (rad or m/s)
    bias_increment : (3,) tuple, ``bias * dt`` in the same unit
    inverse_matrix : (3, 3) array, ``inv(I + K + A)`` of the triad

    Returns
    -------
    (3,) tuple, the compensated increment in ``m``
    """
    M = inverse_matrix
    x = measured[0] - bias_increment[0]
    y = measured[1] - bias_increment[1]
    z = measured[2] - bias_increment[2]
    return (M[0, 0] * x + M[0, 1] * y + M[0, 2] * z,
            M[1, 0] * x + M[1, 1] * y + M[1, 2] * z,
            M[2, 0] * x + M[2, 1] * y + M[2, 2] * z)


@jit
def earth_and_transport_rate(latitude: float, height: float, v_n: Vec3
                             ) -> tuple[Vec3, Vec3, float, float, float]:
    """
    Earth rate, transport rate and curvature at one point (WGS-84).

    Parameters
    ----------
    latitude : float, rad (geodetic)
    height : float, m above the ellipsoid
    v_n : (3,) tuple, m/s, velocity relative to the Earth, E N U (``v_U`` is not used)

    Returns
    -------
    w_ie_n : (3,) tuple, rad/s, ``[0, Omega cos L, Omega sin L]``
    w_en_n : (3,) tuple, rad/s, the rate of ``n`` relative to ``e`` as the vehicle moves,
        ``[-v_N / (R_M + h), v_E / (R_N + h), v_E tan L / (R_N + h)]``
    R_M_h, R_N_h : float, m, the meridian and transverse radii plus the height
    cos_latitude : float
    """
    R_M, R_N = radii_kernel(latitude)
    sin_lat = math.sin(latitude)
    cos_lat = math.cos(latitude)
    R_M_h = R_M + height
    R_N_h = R_N + height
    w_ie_n = (0.0, OMEGA_IE * cos_lat, OMEGA_IE * sin_lat)
    w_en_n = (-v_n[1] / R_M_h, v_n[0] / R_N_h, v_n[0] * sin_lat / (cos_lat * R_N_h))
    return w_ie_n, w_en_n, R_M_h, R_N_h, cos_lat


@jit
def navigation_frame_rotation(w_ie_n: Vec3, w_en_n: Vec3, dt: float) -> Vec3:
    """
    ``zeta = w_in_n dt``: rotation vector (rad, in ``n``) of ``n(k)`` relative to ``n(k-1)``.

    Midpoint rule: the rates are those at the interval midpoint, local error O(dt^3);
    ``|zeta| ~ 1e-6`` so the non-commutativity within the interval is negligible.
    """
    # w_ie_n has no East component: the sum would only add an exact zero.
    return (w_en_n[0] * dt, (w_ie_n[1] + w_en_n[1]) * dt, (w_ie_n[2] + w_en_n[2]) * dt)


@jit
def specific_force_increment(dtheta: Vec3, dv: Vec3, dtheta_prev: Vec3, dv_prev: Vec3
                             ) -> Vec3:
    """
    ``dv_sf_m``: the specific-force velocity increment in ``m(k-1)`` (m/s).

    ``dv_k + 1/2 dtheta_k x dv_k + 1/6 dtheta_k x (dtheta_k x dv_k)`` (rotation compensation)
    ``+ 1/12 (dtheta_{k-1} x dv_k + dv_{k-1} x dtheta_k)`` (sculling, previous-sample form),
    all increments compensated and in ``m`` (rad, m/s).

    Notes
    -----
    The rotation compensation is the first two terms of Savage's exact form for a
    constant-direction rotation, ``(1 - cos a)/a^2 a x v + (1 - sin a / a)/a^2 a x (a x v)``;
    the next is O(dtheta^3). With the 1/2 term alone, an IMU turning at a constant rate w in
    a constant specific force f (a gimbal move) integrates ``w^2 f_perp dt^3 / 6`` of
    velocity error per sample: 1e-6 m/s^2 (0.1 micro-g) for 6 deg/s about an axis at 45 deg
    to gravity at 100 Hz. The third-order term cancels it. The sculling term is exact for
    rates and specific forces linear in time over the two intervals.
    """
    rotation = _cross(dtheta, dv)
    second_order = _cross(dtheta, rotation)
    sculling_rate = _cross(dtheta_prev, dv)
    sculling_force = _cross(dv_prev, dtheta)
    return (
        dv[0] + 0.5 * rotation[0] + (1.0 / 6.0) * second_order[0]
        + (1.0 / 12.0) * (sculling_rate[0] + sculling_force[0]),
        dv[1] + 0.5 * rotation[1] + (1.0 / 6.0) * second_order[1]
        + (1.0 / 12.0) * (sculling_rate[1] + sculling_force[1]),
        dv[2] + 0.5 * rotation[2] + (1.0 / 6.0) * second_order[2]
        + (1.0 / 12.0) * (sculling_rate[2] + sculling_force[2]),
    )


@jit_inline
def specific_force_n(q_m_n: Quat, dv_sf_m: Vec3, zeta: Vec3) -> Vec3:
    """
    ``dv_sf_n = (I - 1/2 [zeta x]) C_m_n(k-1) dv_sf_m``: the specific-force increment in ``n``.

    Referred to the mid-interval ``n`` frame to first order in ``zeta`` (the neglected
    ``zeta^2 / 8 ~ 1e-13`` is relative). The velocity updates take its components (the
    horizontal ones :func:`velocity_update`, the Up one :func:`vertical_update`), and a
    Kalman filter's interval sums its interval total (:func:`strapdown_kernel`).
    """
    dv_sf_n_prev = _quat_rotate(q_m_n, dv_sf_m)  # in n(k-1)
    frame_turn = _cross(zeta, dv_sf_n_prev)
    return (dv_sf_n_prev[0] - 0.5 * frame_turn[0], dv_sf_n_prev[1] - 0.5 * frame_turn[1],
            dv_sf_n_prev[2] - 0.5 * frame_turn[2])


@jit
def velocity_update(v_n: Vec3, v_mid: Vec3, dv_sf_n: Vec3, w_ie_n: Vec3, w_en_n: Vec3,
                    dt: float) -> Vec3:
    """
    ``v_n`` at ``t_k`` from ``v_n`` at ``t_{k-1}``, the vertical channel held.

    ``v_k = v_{k-1} + (I - 1/2 [zeta x]) C_m_n(k-1) dv_sf_m
    + (g_n - (2 w_ie_n + w_en_n) x v_mid) dt``, horizontal components; ``v_U`` stays 0.

    Parameters
    ----------
    v_n : (3,) tuple, m/s, E N U, at ``t_{k-1}``
    v_mid : (3,) tuple, m/s, the velocity at the interval midpoint (extrapolated)
    dv_sf_n : (3,) tuple, m/s, the specific-force increment in ``n``
        (:func:`specific_force_n` of ``C_m_n(k-1)``, :func:`specific_force_increment` and
        :func:`navigation_frame_rotation`)
    w_ie_n, w_en_n : (3,) tuples, rad/s, at the midpoint (:func:`earth_and_transport_rate`)
    dt : float, s

    Returns
    -------
    (3,) tuple, m/s, E N U, with ``v_U = 0``

    Notes
    -----
    ``(I - 1/2 [zeta x])`` refers the specific-force increment to the mid-interval ``n``
    frame (:func:`specific_force_n`). Gravity ``g_n = [0, 0, -g]`` and the Up specific force
    act on the vertical channel only, which is not integrated, so neither is evaluated; a
    vertical channel adds the Up component (:func:`vertical_update`).
    """
    dv_sf_e, dv_sf_north = dv_sf_n[0], dv_sf_n[1]
    # Coriolis -(2 w_ie_n + w_en_n) x v_mid with v_U = 0: its horizontal components need the
    # Up component of 2 w_ie_n + w_en_n alone.
    coriolis_rate_u = 2.0 * w_ie_n[2] + w_en_n[2]
    coriolis_e = coriolis_rate_u * v_mid[1]
    coriolis_n = -coriolis_rate_u * v_mid[0]
    return (v_n[0] + dv_sf_e + coriolis_e * dt, v_n[1] + dv_sf_north + coriolis_n * dt, 0.0)


@jit
def position_increment(v_prev: Vec3, v_new: Vec3, R_M_h: float, R_N_h: float,
                       cos_latitude: float, dt: float) -> tuple[float, float]:
    """
    Changes of latitude and longitude (rad) over one interval, trapezoidal in velocity.

    ``dL = v_N,avg dt / (R_M + h)``, ``dlambda = v_E,avg dt / ((R_N + h) cos L)`` with
    ``v_avg = (v_{k-1} + v_k) / 2`` (m/s, E N U) and the radii plus height (m) and ``cos L``
    at the interval midpoint (:func:`earth_and_transport_rate`).

    Notes
    -----
    Second order, as are gravity and Coriolis at the extrapolated midpoint (local error
    O(dt^3)). The radii and ``cos L`` come from the extrapolated midpoint latitude, which
    differs from the true midpoint by O(dt^2 L'') - a relative change of the radii of e^2
    times that.
    """
    delta_lat = 0.5 * (v_prev[1] + v_new[1]) * dt / R_M_h
    delta_lon = 0.5 * (v_prev[0] + v_new[0]) * dt / (R_N_h * cos_latitude)
    return delta_lat, delta_lon


@jit
def vertical_update(v_new: Vec3, v_n: Vec3, v_mid: Vec3, dv_sf_n: Vec3,
                    w_ie_n: Vec3, w_en_n: Vec3, lat_mid: float, h_mid: float,
                    height: float, accel_correction: float, height_error: float,
                    gains: Array, dt: float) -> tuple[Vec3, float, float]:
    """
    The integrated vertical channel: ``v_U``, the height and the ``v_U`` terms of Coriolis.

    Called after :func:`velocity_update` (which leaves ``v_U`` out) when the channel is
    ``free`` or ``damped``; the held channel never calls it, so its arithmetic is unchanged.

    ``v_U,k = v_U,k-1 + dv_sf_U + (-g(L, h) - [(2 w_ie_n + w_en_n) x v_mid]_U) dt
    - (k2 e + a_c) dt``, ``h_k = h_k-1 + (v_U,k-1 + v_U,k) / 2 dt - k1 e dt``,
    ``a_c,k = a_c,k-1 + k3 e dt``, with ``e = h_k-1 - h_ref`` (zero and zero gains for the
    free channel), gravity at the extrapolated midpoint; the horizontal components gain
    ``-[(2 w_ie_n + w_en_n) x (0, 0, v_U,mid)]`` dt.

    Parameters
    ----------
    v_new : (3,) tuple, m/s, the horizontal update of :func:`velocity_update`
    v_n, v_mid : (3,) tuples, m/s, the velocity at ``t_{k-1}`` and extrapolated to the midpoint
    dv_sf_n, w_ie_n, w_en_n : as :func:`velocity_update`
    lat_mid, h_mid : float, rad and m, the extrapolated midpoint
    height : float, m, at ``t_{k-1}``
    accel_correction : float, m/s^2, the loop's ``a_c``
    height_error : float, m, ``e``
    gains : (3,) array, ``k1`` (1/s), ``k2`` (1/s^2), ``k3`` (1/s^3)
    dt : float, s

    Returns
    -------
    v_n : (3,) tuple, m/s, E N U at ``t_k``; height : float, m; accel_correction : float

    Notes
    -----
    The loop terms are Euler steps: its time constants are tens of seconds or more, 1e3 and
    more samples. Gravity and the Up specific force are those :func:`velocity_update` drops.
    """
    dv_sf_u = dv_sf_n[2]
    rate_x = w_en_n[0]  # (2 w_ie_n + w_en_n)_E: w_ie_n has no East component
    rate_y = 2.0 * w_ie_n[1] + w_en_n[1]
    coriolis_u = rate_y * v_mid[0] - rate_x * v_mid[1]
    gravity = normal_gravity_kernel(lat_mid, h_mid)
    v_u = (v_n[2] + dv_sf_u + (coriolis_u - gravity) * dt
           - (gains[1] * height_error + accel_correction) * dt)
    east = v_new[0] - rate_y * v_mid[2] * dt
    north = v_new[1] + rate_x * v_mid[2] * dt
    new_height = height + 0.5 * (v_n[2] + v_u) * dt - gains[0] * height_error * dt
    return ((east, north, v_u), new_height,
            accel_correction + gains[2] * height_error * dt)


@jit
def coning_rotation_vector(dtheta: Vec3, dtheta_prev: Vec3, dtheta_prev2: Vec3,
                           three_sample: bool) -> Vec3:
    """
    ``phi_k``: rotation vector (rad) of ``m(k)`` relative to ``m(k-1)``, in ``m(k-1)``.

    ``dtheta_k + w x dtheta_k`` with the coning correction of the previous-sample forms,
    ``w = 1/12 dtheta_{k-1}`` (two-sample) or ``w = 1/6 dtheta_{k-1} - 1/24 dtheta_{k-2}``
    (three-sample; see the module docstring). The two-sample form is exact for rates linear
    in time; for classical coning of frequency Omega its residual is ``x^2 / 5`` of the
    coning rate (``a^2 x^5 / 60`` per update against ``a^2 x^3 / 12``, ``x = Omega dt``).
    """
    if three_sample:
        w = ((1.0 / 6.0) * dtheta_prev[0] - (1.0 / 24.0) * dtheta_prev2[0],
             (1.0 / 6.0) * dtheta_prev[1] - (1.0 / 24.0) * dtheta_prev2[1],
             (1.0 / 6.0) * dtheta_prev[2] - (1.0 / 24.0) * dtheta_prev2[2])
    else:
        w = ((1.0 / 12.0) * dtheta_prev[0], (1.0 / 12.0) * dtheta_prev[1],
             (1.0 / 12.0) * dtheta_prev[2])
    return _add(dtheta, _cross(w, dtheta))


@jit_inline
def attitude_update(q_m_n: Quat, phi: Vec3, zeta: Vec3) -> Quat:
    """
    ``q_m_n`` at ``t_k``: ``C_m_n(k) = C_n(k-1)_n(k) C_m_n(k-1) C_m(k)_m(k-1)``, normalised.

    ``C_m(k)_m(k-1) = exp([phi x])`` (``phi`` from :func:`coning_rotation_vector`) and
    ``C_n(k-1)_n(k) = exp(-[zeta x])``: ``n(k)`` is turned by ``+zeta`` from ``n(k-1)``.

    Notes
    -----
    The quaternion, not the DCM, is propagated: a product of unit quaternions is a unit
    quaternion, so round-off only moves its norm, and dividing by the norm after every
    update (a square root and four multiplications) restores it exactly without changing
    the rotation represented. A propagated DCM would need a 3x3 product per update and a
    separate re-orthonormalisation whose correction itself rotates the attitude slightly.
    """
    body_turn = _quat_from_rotvec(phi)
    frame_turn = _quat_from_rotvec((-zeta[0], -zeta[1], -zeta[2]))
    # Body side first.
    x, y, z, w = _quat_multiply(frame_turn, _quat_multiply(q_m_n, body_turn))
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return x / norm, y / norm, z / norm, w / norm


@jit
def correct_kernel(state: Array, phi_e: float, phi_n: float, phi_u: float, dv_e: float,
                   dv_n: float, dv_u: float, latitude_error: float, longitude_error: float,
                   height_error: float, vertical_mode: int) -> None:
    """
    :meth:`Strapdown.correct` on the state array (checked inputs), in place.

    ``v_U`` and ``h`` are corrected only when the vertical channel is not held.
    """
    # Zero errors leave every bit as it is (no renormalisation, no summation step).
    if phi_e != 0.0 or phi_n != 0.0 or phi_u != 0.0:
        q = _quat_multiply(_quat_from_rotvec((phi_e, phi_n, phi_u)),
                           (state[QX], state[QY], state[QZ], state[QW]))
        norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        state[QX] = q[0] / norm
        state[QY] = q[1] / norm
        state[QZ] = q[2] / norm
        state[QW] = q[3] / norm
    state[VE] -= dv_e
    state[VN] -= dv_n
    if vertical_mode != 0:
        state[VU] -= dv_u
        state[HEIGHT] -= height_error
    # Through the compensated sums, so that their carried low-order parts stay valid.
    if latitude_error != 0.0:
        y = -latitude_error - state[LAT_COMP]
        t = state[LAT] + y
        state[LAT_COMP] = (t - state[LAT]) - y
        state[LAT] = t
    if longitude_error != 0.0:
        y = -longitude_error - state[LON_COMP]
        t = state[LON] + y
        state[LON_COMP] = (t - state[LON]) - y
        state[LON] = t


@jit
def strapdown_kernel(
    state: Array,
    gyro_matrix: Array,
    gyro_bias_increment: Array,
    accel_matrix: Array,
    accel_bias_increment: Array,
    dt: float,
    dtheta_m: Array,
    dv_m: Array,
    output_every: int,
    out_sample: IntArray,
    out_q: Array,
    out_v: Array,
    out_lat: Array,
    out_lon: Array,
    gimbal_rate_change: Array,
    coning_samples: int,
    sums_every: int,
    sums_full: bool,
    sums_acc: Array,
    sums_scratch: Array,
    out_sums: Array,
    out_epoch: Array,
    vertical_mode: int,
    vertical_gains: Array,
    height_reference: Array,
    out_height: Array,
) -> tuple[int, int]:
    """
    Integrate ``N`` samples, updating ``state`` in place; record every ``output_every``-th.

    One update per sample, the stages of the module docstring in turn; optionally (a Kalman
    filter's time update) the interval sums of
    :func:`rins_core._filter_kernels.sample_increments` (staged, a block at a time: see
    :func:`rins_core._filter_kernels.stage_sample`) and the specific-force increment in
    ``n`` of the velocity update (:func:`specific_force_n`), written out every
    ``sums_every`` samples with the state there.

    Parameters
    ----------
    state : (STATE_SIZE,) array, layout given by the module's index constants
    gyro_matrix, accel_matrix : (3, 3) arrays, ``inv(I + K + A)`` of each triad
    gyro_bias_increment, accel_bias_increment : (3,) arrays, ``bias * dt`` (rad, m/s)
    dt : float, s, sample interval
    dtheta_m, dv_m : (N, 3) arrays, measured increments (rad, m/s) in ``m``
    output_every : int >= 1; the state after sample ``k`` is recorded when
        ``k % output_every == 0``
    out_sample, out_q, out_v, out_lat, out_lon : preallocated outputs, at least as many
        rows as recorded samples
    gimbal_rate_change : (N, 3) array, rad, the step of the gimbal rate in ``m`` at the
        start of each interval times ``dt`` (zero rows: no step); see the module docstring
    coning_samples : int, 2 or 3, the coning correction (:data:`CONING_SAMPLES`)
    sums_every : int, 0: no interval sums; else the interval length in samples (an
        interval ends after sample ``k`` with ``k % sums_every == 0``)
    sums_full : bool, all sums or those of bias-only states
    sums_acc : (SUMS_SIZE,) array, the running sums of the current interval (updated)
    sums_scratch : (SUMS_ROWS, SUMS_SCRATCH_WIDTH) array, the samples staged for the sums
        (all are added on return but one waiting for its pair, counted in the state)
    out_sums : (E, SUMS_SIZE) array, the sums of each interval completed
    out_epoch : (E, 9) array, the state at each interval end: ``k``, ``q_m_n`` (4),
        ``v_E``, ``v_N``, latitude, longitude
    vertical_mode : int, :data:`VERTICAL_CHANNELS` (0 held, 1 free, 2 damped)
    vertical_gains : (3,) array, the damped loop's ``k1, k2, k3`` (:func:`vertical_update`)
    height_reference : (N,) array, m, a height reference measured at ``t_k`` of each row
        (the damped loop compares the next samples' height with it), NaN: none; read only
        when ``vertical_mode`` is 2 (any length otherwise)
    out_height : preallocated output of the height, as ``out_lat``

    Returns
    -------
    (int, int), the rows of the state outputs and of the interval sums written
    """
    height = state[HEIGHT]
    q_m_n = (state[QX], state[QY], state[QZ], state[QW])
    v_n = _triad_at(state, VE)
    latitude, longitude = state[LAT], state[LON]
    lat_comp, lon_comp = state[LAT_COMP], state[LON_COMP]
    dtheta_prev = _triad_at(state, DTHETA_PREV_X)
    dtheta_prev2 = _triad_at(state, DTHETA_PREV2_X)
    dv_prev = _triad_at(state, DV_PREV_X)
    delta_v_prev = _triad_at(state, DELTA_V_PREV_E)
    delta_lat_prev = state[DELTA_LAT_PREV]
    delta_h_prev = state[DELTA_HEIGHT_PREV]
    accel_correction = state[VERTICAL_ACCEL_CORRECTION]
    h_ref = state[HEIGHT_REFERENCE]
    h_ref_valid = state[HEIGHT_REFERENCE_VALID] != 0.0
    k = np.int64(state[SAMPLE])
    gyro_bias = _triad_at(gyro_bias_increment, 0)
    accel_bias = _triad_at(accel_bias_increment, 0)
    n_out = 0
    n_sums = 0
    # The attitude before the next sample, for the interval sums.
    sums_C = dcm_of(q_m_n)
    # Countdowns instead of k % every at each sample: a 64-bit division costs tens of cycles.
    to_output = output_every - int(k) % output_every
    into_interval = int(k) % sums_every if sums_every > 0 else 0
    # Samples of the interval staged in sums_scratch (the last ones), not yet in sums_acc:
    # the last call may have left one waiting for its pair.
    staged = int(state[SUMS_STAGED])
    for i in range(dtheta_m.shape[0]):
        k += 1
        to_output -= 1
        # The gimbal rate steps at t_{k-1}: restate the previous increments at the new
        # rate, so that the corrections extrapolate a motion smooth across t_{k-1}.
        rate_step = _row(gimbal_rate_change, i)
        dtheta_prev = _add(dtheta_prev, rate_step)
        dtheta_prev2 = _add(dtheta_prev2, rate_step)
        dtheta = compensate_increment(_row(dtheta_m, i), gyro_bias, gyro_matrix)
        dv = compensate_increment(_row(dv_m, i), accel_bias, accel_matrix)
        # Earth quantities at the interval midpoint, extrapolated from the last change of
        # latitude and velocity (the new state is not known yet).
        lat_mid = latitude + 0.5 * delta_lat_prev
        v_mid = (v_n[0] + 0.5 * delta_v_prev[0], v_n[1] + 0.5 * delta_v_prev[1],
                 v_n[2] + 0.5 * delta_v_prev[2])
        # Held channel: delta_h_prev is 0, so h_mid is the held height bit for bit.
        h_mid = height + 0.5 * delta_h_prev
        w_ie_n, w_en_n, R_M_h, R_N_h, cos_lat = earth_and_transport_rate(lat_mid, h_mid,
                                                                         v_mid)
        zeta = navigation_frame_rotation(w_ie_n, w_en_n, dt)
        dv_sf_m = specific_force_increment(dtheta, dv, dtheta_prev, dv_prev)
        dv_sf_n = specific_force_n(q_m_n, dv_sf_m, zeta)
        v_new = velocity_update(v_n, v_mid, dv_sf_n, w_ie_n, w_en_n, dt)
        if sums_every > 0:
            # The filter's f_n is the specific force this update integrates, summed in order.
            sums_acc[SUM_F_N] += dv_sf_n[0]
            sums_acc[SUM_F_N + 1] += dv_sf_n[1]
            sums_acc[SUM_F_N + 2] += dv_sf_n[2]
        if vertical_mode != 0:
            # The damped loop compares the height at t_{k-1} with the latest reference.
            error = height - h_ref if vertical_mode == 2 and h_ref_valid else 0.0
            v_new, new_height, accel_correction = vertical_update(
                v_new, v_n, v_mid, dv_sf_n, w_ie_n, w_en_n, lat_mid, h_mid, height,
                accel_correction, error, vertical_gains, dt)
            delta_h_prev = new_height - height
            height = new_height
            if vertical_mode == 2 and not math.isnan(height_reference[i]):
                h_ref = height_reference[i]
                h_ref_valid = True
        # Compensated sums: a slow drift adds ~1e-16 rad a sample, below an ulp of the
        # latitude and longitude themselves, which plain summation would round away (or
        # round systematically) sample after sample.
        delta_lat, delta_lon = position_increment(v_n, v_new, R_M_h, R_N_h, cos_lat, dt)
        latitude, lat_comp = _compensated_add(latitude, lat_comp, delta_lat)
        longitude, lon_comp = _compensated_add(longitude, lon_comp, delta_lon)
        # The three-sample form needs two previous samples (from the third sample on).
        phi = coning_rotation_vector(dtheta, dtheta_prev, dtheta_prev2,
                                     bool(coning_samples == 3 and k >= 3))
        q_m_n = attitude_update(q_m_n, phi, zeta)
        if sums_every > 0:
            # An interval ends after sample k with k % sums_every == 0: this sample is
            # (k - 1) % sums_every (into_interval) samples into its interval.
            stage_sample(sums_scratch, staged, q_m_n, dtheta, dv, sums_full)
            staged += 1
            into_interval += 1
            if staged == SUMS_ROWS or into_interval == sums_every:
                sums_C, staged = flush_staged(sums_acc, sums_scratch, staged,
                                              into_interval - staged, dt, sums_full, sums_C,
                                              into_interval == sums_every)
        # What the next sample's corrections and extrapolation need.
        delta_v_prev = (v_new[0] - v_n[0], v_new[1] - v_n[1], v_new[2] - v_n[2])
        delta_lat_prev = delta_lat
        v_n = v_new
        dtheta_prev2, dtheta_prev, dv_prev = dtheta_prev, dtheta, dv
        if to_output == 0:
            to_output = output_every
            out_sample[n_out] = k
            out_q[n_out, 0], out_q[n_out, 1], out_q[n_out, 2], out_q[n_out, 3] = q_m_n
            out_v[n_out, 0], out_v[n_out, 1], out_v[n_out, 2] = v_n
            out_lat[n_out] = latitude
            out_lon[n_out] = longitude
            out_height[n_out] = height
            n_out += 1
        if sums_every > 0 and into_interval == sums_every:
            into_interval = 0
            for m in range(SUMS_SIZE):
                out_sums[n_sums, m] = sums_acc[m]
                sums_acc[m] = 0.0
            out_epoch[n_sums, 0] = k
            out_epoch[n_sums, 1], out_epoch[n_sums, 2] = q_m_n[0], q_m_n[1]
            out_epoch[n_sums, 3], out_epoch[n_sums, 4] = q_m_n[2], q_m_n[3]
            out_epoch[n_sums, 5], out_epoch[n_sums, 6] = v_n[0], v_n[1]
            out_epoch[n_sums, 7], out_epoch[n_sums, 8] = latitude, longitude
            n_sums += 1

    if staged > 0:
        _, staged = flush_staged(sums_acc, sums_scratch, staged, into_interval - staged, dt,
                                 sums_full, sums_C, False)
    state[SUMS_STAGED] = float(staged)
    state[QX], state[QY], state[QZ], state[QW] = q_m_n
    state[VE], state[VN], state[VU] = v_n
    state[LAT], state[LON] = latitude, longitude
    state[HEIGHT], state[DELTA_HEIGHT_PREV] = height, delta_h_prev
    state[VERTICAL_ACCEL_CORRECTION] = accel_correction
    state[HEIGHT_REFERENCE] = h_ref
    state[HEIGHT_REFERENCE_VALID] = 1.0 if h_ref_valid else 0.0
    state[DTHETA_PREV_X], state[DTHETA_PREV_X + 1], state[DTHETA_PREV_X + 2] = dtheta_prev
    state[DTHETA_PREV2_X], state[DTHETA_PREV2_X + 1], state[DTHETA_PREV2_X + 2] = dtheta_prev2
    state[DV_PREV_X], state[DV_PREV_X + 1], state[DV_PREV_X + 2] = dv_prev
    state[DELTA_V_PREV_E], state[DELTA_V_PREV_E + 1], state[DELTA_V_PREV_E + 2] = delta_v_prev
    state[DELTA_LAT_PREV] = delta_lat_prev
    state[LAT_COMP], state[LON_COMP] = lat_comp, lon_comp
    state[SAMPLE] = float(k)
    return n_out, n_sums


NO_HEIGHT_REFERENCE = np.empty(0)
"""The height references passed to the kernel when the channel is not damped (never read)."""

DEFAULT_VERTICAL_TIME_CONSTANT_S = 100.0
"""The damped vertical loop's default time constant (s)."""


def damped_vertical_gains(time_constant_s: float, *, latitude: float, height: float
                          ) -> Array:
    """
    Gains ``k1, k2, k3`` of the third-order damped vertical loop, three poles at ``-1/tau``.

    With the height error ``dh``, the velocity error ``dv`` and the loop's acceleration
    correction ``a_c`` against a constant Up specific-force error ``b``,
    ``dh' = dv - k1 dh``, ``dv' = omega_s^2 dh + b - k2 dh - a_c``, ``a_c' = k3 dh``, so
    ``(s^3 + k1 s^2 + (k2 - omega_s^2) s + k3) dh = b`` (``b`` a step): matching
    ``(s + 1/tau)^3`` gives ``k1 = 3 / tau``, ``k2 = 3 / tau^2 + omega_s^2`` and
    ``k3 = 1 / tau^3``. The steady state of ``dh`` is 0 (``a_c -> b``); without ``k3`` it
    would be ``b / (k2 - omega_s^2)``. ``omega_s^2`` is
    :func:`rins_core.earth.vertical_gravity_gradient` at the start.

    Parameters
    ----------
    time_constant_s : float, s, > 0
    latitude : float, rad; height : float, m (where ``omega_s^2`` is taken)

    Returns
    -------
    (3,) array: ``k1`` (1/s), ``k2`` (1/s^2), ``k3`` (1/s^3)

    References
    ----------
    The third-order baro-inertial loop: Widnall & Sinha 1980, "Optimizing the gains of the
    baro-inertial vertical channel", J. Guidance and Control 3(2) (they optimise the gains;
    here they come from a chosen characteristic polynomial, a triple pole); Titterton &
    Weston 2004, Strapdown Inertial Navigation Technology, 2nd ed., the vertical channel
    aided by a height reference.
    """
    tau = float(time_constant_s)
    if isinstance(time_constant_s, bool) or not (math.isfinite(tau) and tau > 0.0):
        raise StrapdownError(f'vertical_time_constant_s = {time_constant_s!r}: allowed: a '
                             'finite number > 0 [s]')
    omega_s2 = vertical_gravity_gradient(latitude, height)
    return np.array([3.0 / tau, 3.0 / tau**2 + omega_s2, 1.0 / tau**3])


def damped_height_noise_sigma(time_constant_s: float, *, reference_sigma_m: float,
                              reference_period_s: float, latitude: float, height: float
                              ) -> float:
    """
    Steady-state sigma (m) of the damped channel's height error from the reference's noise.

    The loop of :func:`damped_vertical_gains` with the reference noise ``n`` in ``e = dh -
    n``: ``x = [dh, dv_U, a_c]``, ``x' = A x + B n`` with ``A = [[-k1, 1, 0], [omega_s^2 -
    k2, 0, -1], [k3, 0, 0]]`` and ``B = [k1, k2, -k3]``. A reference of noise ``sigma``
    every ``T``, held until the next, is white noise of density ``sigma^2 T`` well below
    ``1 / T`` (the loop's bandwidth, about ``1 / tau``, is): the variance of ``dh`` is
    ``X[0, 0]`` of the Lyapunov equation ``A X + X A^T + sigma^2 T B B^T = 0``. The IMU's
    own errors add to it (a changing Up specific-force error leaves transients).

    Parameters
    ----------
    time_constant_s : float, s, the loop's ``tau``
    reference_sigma_m : float, m; reference_period_s : float, s, ``T``
    latitude : float, rad; height : float, m (where ``omega_s^2`` is taken)

    Returns
    -------
    float, m
    """
    k1, k2, k3 = damped_vertical_gains(time_constant_s, latitude=latitude, height=height)
    omega_s2 = vertical_gravity_gradient(latitude, height)
    A = np.array([[-k1, 1.0, 0.0], [omega_s2 - k2, 0.0, -1.0], [k3, 0.0, 0.0]])
    B = np.array([k1, k2, -k3])
    density = float(reference_sigma_m) ** 2 * float(reference_period_s)
    # vec(A X + X A^T) = (I kron A + A kron I) vec(X), row-major vec as numpy's reshape.
    lyapunov = np.kron(A, np.eye(3)) + np.kron(np.eye(3), A)
    X = np.linalg.solve(lyapunov, -density * np.outer(B, B).reshape(9)).reshape(3, 3)
    return float(np.sqrt(X[0, 0]))


@jit
def _all_finite(a: Array) -> bool:
    """Whether every element of a C-contiguous array is finite, without temporaries."""
    flat = a.reshape(-1)
    finite = True
    # No early exit: a branch-free loop that LLVM vectorises (inputs are finite anyway).
    for i in range(flat.shape[0]):
        finite &= math.isfinite(flat[i])
    return finite


def _increments(value: ArrayLike, name: str) -> Array:
    a = np.ascontiguousarray(value, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 3:
        raise StrapdownError(f'{name}: expected shape (N, 3), got {a.shape}')
    if not _all_finite(a):
        raise StrapdownError(f'{name}: contains non-finite values')
    return a


class Strapdown:
    """
    Strapdown navigator of the IMU attitude ``C_m_n``, ``v_n``, latitude and longitude.

    Increments are fed with :meth:`run` in chunks of any length (one sample for a live
    node, 100k for a batch run); the navigator keeps the previous increments and state
    change between calls, so a chunked run equals one long run bit for bit. See the module
    docstring for the algorithm and for ``gimbal_rate_change`` (turntable rate steps).

    Parameters
    ----------
    initial : NavState
        State at sample 0, ``t_0 = 0`` (the truth, or :func:`perturbed_state` of it).
    rate_hz : float
        Sample rate; sample ``k`` covers ``((k-1)/rate_hz, k/rate_hz]``.
    calibration : Calibration or None
        Known IMU errors removed before integration; None: none.
    coning : 'three_sample' (default) or 'two_sample'
        The coning correction (module docstring): the design document's two-sample form, or the
        three-sample form exact to one order more.
    vertical_channel : 'held' (default), 'free' or 'damped'
        The vertical channel (module docstring, "Vertical channel"): held at the initial
        height with ``v_U = 0``; integrated with gravity of latitude and height (unstable,
        time constant about 570 s); or integrated and damped by a third-order loop driven
        by the height references passed to :meth:`run`.
    vertical_time_constant_s : float
        The damped loop's time constant ``tau`` (s): its three poles at ``-1/tau``
        (:func:`damped_vertical_gains`); used by ``damped`` only.
    """

    def __init__(
        self, *, initial: NavState, rate_hz: float, calibration: Calibration | None = None,
        coning: str = 'three_sample', vertical_channel: str = 'held',
        vertical_time_constant_s: float = DEFAULT_VERTICAL_TIME_CONSTANT_S,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise StrapdownError(f'rate_hz = {rate_hz!r}: allowed: finite, > 0')
        if coning not in CONING_SAMPLES:
            raise StrapdownError(f'coning = {coning!r}: allowed: '
                                 + ', '.join(map(repr, CONING_SAMPLES)))
        self._coning_samples = CONING_SAMPLES[coning]
        if vertical_channel not in VERTICAL_CHANNELS:
            raise StrapdownError(f'vertical_channel = {vertical_channel!r}: allowed: '
                                 + ', '.join(map(repr, VERTICAL_CHANNELS)))
        self._vertical_mode = VERTICAL_CHANNELS[vertical_channel]
        self._vertical_channel = vertical_channel
        self._vertical_gains = damped_vertical_gains(
            vertical_time_constant_s, latitude=initial.latitude, height=initial.height)
        self._rate_hz = float(rate_hz)
        self._dt = 1.0 / self._rate_hz
        self.set_calibration(calibration if calibration is not None else Calibration())
        # The running interval sums of run_with_interval_sums (untouched by run).
        self._sums_acc = np.zeros(SUMS_SIZE)
        self._sums_scratch = np.empty((SUMS_ROWS, SUMS_SCRATCH_WIDTH))
        orthogonality = float(np.max(np.abs(initial.C_m_n @ initial.C_m_n.T - np.eye(3))))
        if orthogonality > 1e-9:
            raise StrapdownError(f'initial C_m_n: not orthonormal (max |C C^T - I| = '
                                 f'{orthogonality:.3g}, allowed <= 1e-9)')
        if np.linalg.det(initial.C_m_n) < 0.0:
            raise StrapdownError('initial C_m_n: determinant -1, a reflection')
        state = np.zeros(STATE_SIZE)
        state[Q] = quat_from_dcm(initial.C_m_n)
        state[VE], state[VN] = initial.v_n[0], initial.v_n[1]
        state[LAT], state[LON], state[HEIGHT] = (
            initial.latitude, initial.longitude, initial.height)
        if self._vertical_mode != 0:
            state[VU] = initial.v_n[2]
        self._state = state

    @property
    def rate_hz(self) -> float:
        """Sample rate (Hz)."""
        return self._rate_hz

    @property
    def calibration(self) -> Calibration:
        """The known IMU errors being removed."""
        return self._calibration

    @property
    def vertical_channel(self) -> str:
        """The vertical channel mode: 'held', 'free' or 'damped'."""
        return self._vertical_channel

    @property
    def vertical_gains(self) -> Array:
        """The damped loop's gains ``k1`` (1/s), ``k2`` (1/s^2), ``k3`` (1/s^3) (a copy)."""
        return self._vertical_gains.copy()

    @property
    def vertical_accel_correction(self) -> float:
        """The damped loop's acceleration correction ``a_c`` (m/s^2; 0 unless damped)."""
        return float(self._state[VERTICAL_ACCEL_CORRECTION])

    @property
    def height(self) -> float:
        """Current height (m above the ellipsoid)."""
        return float(self._state[HEIGHT])

    @property
    def sample(self) -> int:
        """Index ``k`` of the last sample processed (0 before the first)."""
        return int(self._state[SAMPLE])

    @property
    def q_m_n(self) -> Array:
        """Current attitude quaternion ``[x, y, z, w]`` (a copy)."""
        return self._state[Q].copy()

    @property
    def finite(self) -> bool:
        """Whether every number of the navigation state is finite (once not, none will be)."""
        return bool(np.all(np.isfinite(self._state)))

    @property
    def v_n(self) -> Array:
        """Current velocity ``v_n`` (m/s, E N U; a copy)."""
        return self._state[V].copy()

    @property
    def latitude(self) -> float:
        """Current latitude (rad)."""
        return float(self._state[LAT])

    @property
    def longitude(self) -> float:
        """Current longitude (rad)."""
        return float(self._state[LON])

    @property
    def state(self) -> NavState:
        """Current navigation state (after sample :attr:`sample`)."""
        s = self._state
        return NavState(C_m_n=dcm_from_quat(s[Q]), v_n=s[V].copy(), latitude=float(s[LAT]),
                        longitude=float(s[LON]), height=float(s[HEIGHT]))

    def correct(
        self, *, attitude_error_n: ArrayLike = (0.0, 0.0, 0.0),
        velocity_error_n: ArrayLike = (0.0, 0.0, 0.0), latitude_error: float = 0.0,
        longitude_error: float = 0.0, height_error: float = 0.0,
    ) -> None:
        """
        Remove estimated errors from the current state (a Kalman filter's feedback).

        The errors are in the convention of :func:`perturbed_state` (navigation minus
        truth, ``C_m_n_nav = exp(-[phi x]) C_m_n_true``), so the corrected state is
        ``C_m_n <- exp([phi x]) C_m_n``, ``v_n <- v_n - dv`` (horizontal; ``v_U`` too when
        the vertical channel is integrated, else it stays 0), ``L <- L - dL``,
        ``lambda <- lambda - dlambda``, ``h <- h - dh`` (integrated channel only). The
        previous increments and state changes that the next sample's corrections use are
        kept: they describe the motion, which the correction does not change.

        Parameters
        ----------
        attitude_error_n : (3,) array, rad, ``phi`` E N U
        velocity_error_n : (3,) array, m/s, E N U (U ignored with the channel held)
        latitude_error, longitude_error : float, rad
        height_error : float, m; must be 0 with the channel held
        """
        phi_a = np.asarray(attitude_error_n, dtype=np.float64)
        dv_a = np.asarray(velocity_error_n, dtype=np.float64)
        if phi_a.shape != (3,) or dv_a.shape != (3,):
            raise StrapdownError('attitude_error_n and velocity_error_n: expected 3 finite '
                                 'numbers each')
        # As Python floats: the checks and the arithmetic below on scalars (at every filter
        # update, where numpy's per-call cost would dominate).
        phi: list[float] = phi_a.tolist()
        dv: list[float] = dv_a.tolist()
        if not all(map(math.isfinite, phi + dv)):
            raise StrapdownError('attitude_error_n and velocity_error_n: expected 3 finite '
                                 'numbers each')
        for name, value in (('latitude_error', latitude_error),
                            ('longitude_error', longitude_error), ('height_error', height_error)):
            if not math.isfinite(float(value)):
                raise StrapdownError(f'{name} = {value!r}: must be finite')
        if self._vertical_mode == 0 and float(height_error) != 0.0:
            raise StrapdownError(f'height_error = {height_error!r}: allowed: 0 with the '
                                 "vertical channel 'held'")
        correct_kernel(self._state, phi[0], phi[1], phi[2], dv[0], dv[1], dv[2],
                       float(latitude_error), float(longitude_error), float(height_error),
                       self._vertical_mode)

    def kernel_arguments(self) -> tuple[Array, Array, Array, Array, Array, float, int, Array,
                                        Array, int, Array]:
        """
        What :func:`strapdown_kernel` integrates with, for a compiled loop that calls it.

        ``state``, the gyro's and the accelerometers' compensation matrix and bias
        increment, ``dt``, the coning samples, the interval sums' running sums and scratch,
        the vertical mode and gains. The arrays are this strapdown's own, updated in place
        by the loop; a calibration it feeds back is handed back through
        :meth:`set_calibration` (which puts the same numbers there).
        """
        return (self._state, self._gyro_matrix, self._gyro_bias_increment,
                self._accel_matrix, self._accel_bias_increment, self._dt,
                self._coning_samples, self._sums_acc, self._sums_scratch,
                self._vertical_mode, self._vertical_gains)

    def set_calibration(self, calibration: Calibration) -> None:
        """
        Replace the known IMU errors removed from the next samples' increments.

        A Kalman filter feeds its sensor-error estimates back through this (the filter's
        residual bias added to the known bias, and so on).
        """
        gyro_matrix, accel_matrix = calibration.inverse_matrices()
        self._calibration = calibration
        # Writable copies: the kernels take one array type (the calibration's are read-only).
        self._gyro_matrix = np.array(gyro_matrix)
        self._accel_matrix = np.array(accel_matrix)
        self._gyro_bias_increment = np.array(calibration.gyro_bias * self._dt)
        self._accel_bias_increment = np.array(calibration.accel_bias * self._dt)

    def run(
        self, dtheta_m: ArrayLike, dv_m: ArrayLike, *, output_every: int = 1,
        gimbal_rate_change: ArrayLike | None = None,
        height_reference: ArrayLike | None = None,
    ) -> NavOutput:
        """
        Integrate the next ``N`` samples of measured increments.

        Parameters
        ----------
        dtheta_m : (N, 3) array, rad, angle increments in ``m``
        dv_m : (N, 3) array, m/s, velocity increments in ``m``
        output_every : int
            Record the state after every sample ``k`` (counted from the start of the
            navigation, across calls) with ``k % output_every == 0``.
        gimbal_rate_change : (N, 3) array or None, rad
            For a sample whose interval starts at a step of the gimbal rate (an ideal
            gimbal starting or stopping at ``t_{k-1}``), the step in ``m`` times ``dt``;
            zero rows elsewhere. None: the motion is smooth at every tick.
        height_reference : (N,) array or None, m
            Height references measured at ``t_k`` of each sample, NaN where there is none;
            the damped channel compares the height with the latest one from the next sample
            on (the other channels ignore them). None: none in this call.

        Returns
        -------
        NavOutput, the recorded states (possibly none)
        """
        dtheta, dv, every, steps = self.checked_inputs(dtheta_m, dv_m, output_every,
                                                gimbal_rate_change)
        out, _ = self._run(dtheta, dv, every, steps, 0, False,
                           self._height_reference(height_reference, dtheta.shape[0]))
        return out

    def run_with_interval_sums(
        self, dtheta_m: ArrayLike, dv_m: ArrayLike, *, interval: int, full: bool,
        output_every: int = 1, gimbal_rate_change: ArrayLike | None = None,
    ) -> tuple[NavOutput, 'EpochSums']:
        """
        :meth:`run`, accumulating a Kalman filter's interval sums in the same pass.

        The sums (:mod:`rins_core._filter_kernels`: ``integral C_m_n dt`` and the rate and
        specific-force terms, from the attitude before and after every sample and the
        compensated increments) run across calls; an interval ends after every sample
        ``k`` with ``k % interval == 0`` (counted as in :meth:`run`), and its sums and the
        state there are returned. The navigation itself is that of :meth:`run`, bit for bit.

        Parameters
        ----------
        dtheta_m, dv_m, output_every, gimbal_rate_change : as :meth:`run`
        interval : int >= 1, samples per interval
        full : bool, all sums; False: those that bias-only states need

        Returns
        -------
        NavOutput, the recorded states; EpochSums, the intervals completed
        """
        dtheta, dv, every, steps = self.checked_inputs(dtheta_m, dv_m, output_every,
                                                gimbal_rate_change)
        if isinstance(interval, bool) or not isinstance(interval, int | np.integer) \
                or interval < 1:
            raise StrapdownError(f'interval = {interval!r}: allowed: an integer >= 1')
        return self._run(dtheta, dv, every, steps, int(interval), bool(full),
                         self._height_reference(None, dtheta.shape[0]))

    def _height_reference(self, value: ArrayLike | None, n: int) -> Array:
        # Only the damped channel reads the references: the others get an empty array.
        if value is None:
            return np.full(n, np.nan) if self._vertical_mode == 2 else NO_HEIGHT_REFERENCE
        h = np.ascontiguousarray(value, dtype=np.float64)
        if h.shape != (n,):
            raise StrapdownError(f'height_reference: expected shape ({n},), got {h.shape}')
        if np.any(np.isinf(h)):
            raise StrapdownError('height_reference: contains infinite values (NaN: none)')
        return h if self._vertical_mode == 2 else NO_HEIGHT_REFERENCE

    def checked_inputs(self, dtheta_m: ArrayLike, dv_m: ArrayLike, output_every: int,
                       gimbal_rate_change: ArrayLike | None) -> tuple[Array, Array, int, Array]:
        """
        The inputs of :meth:`run` checked (shapes, finite values) and as the kernel takes them.

        Also for a compiled loop that runs the kernel itself (:meth:`kernel_arguments`).
        """
        dtheta = _increments(dtheta_m, 'dtheta_m')
        dv = _increments(dv_m, 'dv_m')
        if dtheta.shape != dv.shape:
            raise StrapdownError(f'dtheta_m {dtheta.shape} and dv_m {dv.shape}: '
                                 'expected the same number of samples')
        if isinstance(output_every, bool) or not isinstance(output_every, int | np.integer) \
                or output_every < 1:
            raise StrapdownError(f'output_every = {output_every!r}: allowed: an integer >= 1')
        n = dtheta.shape[0]
        if gimbal_rate_change is None:
            steps = np.zeros((n, 3))
        else:
            steps = _increments(gimbal_rate_change, 'gimbal_rate_change')
            if steps.shape != (n, 3):
                raise StrapdownError(f'gimbal_rate_change: expected shape ({n}, 3), got '
                                     f'{steps.shape}')
        return dtheta, dv, int(output_every), steps

    def _run(self, dtheta: Array, dv: Array, every: int, steps: Array, sums_every: int,
             sums_full: bool, height_reference: Array) -> tuple[NavOutput, 'EpochSums']:
        if sums_every == 0 and self._state[SUMS_STAGED] != 0.0:
            raise StrapdownError('run(): the interval sums hold a sample that waits for the '
                                 'next one, its pair: go on with run_with_interval_sums')
        n = dtheta.shape[0]
        k0 = self.sample
        m = (k0 + n) // every - k0 // every
        out_sample = np.empty(m, dtype=np.int64)
        out_q = np.empty((m, 4))
        out_v = np.empty((m, 3))
        out_lat = np.empty(m)
        out_lon = np.empty(m)
        out_height = np.empty(m)
        e = (k0 + n) // sums_every - k0 // sums_every if sums_every else 0
        out_sums = np.empty((e, SUMS_SIZE))
        out_epoch = np.empty((e, 9))
        written, sums_written = strapdown_kernel(
            self._state, self._gyro_matrix, self._gyro_bias_increment, self._accel_matrix,
            self._accel_bias_increment, self._dt, dtheta, dv, every,
            out_sample, out_q, out_v, out_lat, out_lon, steps, self._coning_samples,
            sums_every, sums_full, self._sums_acc, self._sums_scratch, out_sums, out_epoch,
            self._vertical_mode, self._vertical_gains, height_reference, out_height,
        )
        assert written == m and sums_written == e
        nav = NavOutput(
            sample=out_sample, time=out_sample / self._rate_hz, q_m_n=out_q, v_n=out_v,
            latitude=out_lat, longitude=out_lon, height=out_height,
        )
        sums = EpochSums(sample=out_epoch[:, 0].astype(np.int64), sums=out_sums,
                         q_m_n=out_epoch[:, 1:5], v_n=out_epoch[:, 5:7],
                         latitude=out_epoch[:, 7], longitude=out_epoch[:, 8])
        return nav, sums
