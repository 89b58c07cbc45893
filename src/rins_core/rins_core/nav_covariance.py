"""
The filter's covariance in the frames of the ROS outputs: odometry pose and twist, fix.

The error state of :mod:`rins_core.ins_filter` (attitude error ``phi`` in ``n`` with
``C_nav = exp(-[phi x]) C_true``, velocity error E N, latitude and longitude error, sensor
errors) is mapped linearly, ``e = T x``, onto the errors of what the messages carry, and
``T P T^T`` is their covariance (all errors are navigated minus true):

- ``/nav/odometry`` pose (6 x 6, ``odom`` = local ENU at the origin, REP-103): position
  ``[x, y, z]`` from :func:`rins_core.earth.local_enu` (``x = dlambda (R_N0 + h0) cos L0``,
  ``y = dL (R_M0 + h0)``: its Jacobian is constant), then the orientation error as a rotation
  about the ``odom`` axes, ``R_nav = exp([theta x]) R_true``, so ``theta = -phi`` (the
  orientation of ``base_link`` and of ``m`` differ by the encoder rotation only, taken as
  known).
- twist (6 x 6, ``base_link``): linear velocity ``v_b = C_n_b v_n``, whose error is
  ``C_n_b dv - C_n_b [v_n x] phi`` (:func:`rins_core.ins_filter.velocity_b_measurement`);
  angular velocity ``w_nb_b = C_m_b (w_im_m - C_n_m w_in_n) - C_p_b w_bp_p``
  (:func:`rins_core.compensation.vehicle_rate_b`), whose error is ``C_m_b G x`` (the gyro
  sensor-error states at the measured rate, as :class:`~rins_core.ins_filter.StateBlock`
  applies them) ``+ C_n_b [w_in_n x] phi - C_n_b (dw_in_n/dL dL + dw_in_n/dv dv)``, plus
  the white noise of a one-sample mean rate, ``ARW^2 / dt`` per gyro axis.
- ``/nav/fix`` (3 x 3, ENU at the fix, m^2): ``[dE, dN] = [(R_N + h) cos L dlambda,
  (R_M + h) dL]``.

With the vertical channel held (DESIGN section 4) the filter has no vertical state; the
height's and the vertical velocity's errors then enter with the standard deviations given
for the held channel (uncorrelated with the rest), so that no variance is zero. With the
vertical channel integrated (``layout.vertical``) the filter's own ``dh`` and ``dv_U``
states give them: ``z`` of the pose and ``U`` of the fix are ``dh`` (the ``odom`` z is the
height above the origin's), and the linear twist is ``C_n_b dv`` with the Up component, and
the held sigmas are not used.
"""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core.earth import OMEGA_IE, earth_rate_n, radii_of_curvature, transport_rate_n
from rins_core.ins_filter import (
    DH,
    DLAT,
    DLON,
    DV,
    GYRO,
    PHI,
    StateLayout,
    velocity_b_measurement,
)
from rins_core.rep103 import C_BASELINK_B
from rins_core.rotation import skew

Array = NDArray[np.float64]


def gyro_error_map(layout: StateLayout, w_im_m: ArrayLike) -> Array:
    """
    ``G`` (3, n): the gyro rate error in ``m`` caused by the sensor-error states.

    ``delta_w_m = G x`` with ``w_im_m`` the rate the errors scale (the measured one stands
    for the true one: the difference is second order).
    """
    w = np.asarray(w_im_m, dtype=np.float64).reshape(3)
    G = np.zeros((3, layout.size))
    columns = np.arange(layout.size)
    for block in layout.blocks:
        if block.triad != GYRO:
            continue
        for col, term in zip(columns[layout.index(block.name)], block.terms, strict=True):
            for i, j in term:
                G[i, col] += 1.0 if j is None else w[j]
    return G


def error_maps(
    layout: StateLayout, *, latitude: ArrayLike, height: ArrayLike,
    origin: tuple[float, float, float], C_b_n: ArrayLike, v_n: ArrayLike, C_m_b: ArrayLike,
    w_im_m: ArrayLike,
) -> tuple[Array, Array, Array]:
    """
    ``T`` of the pose (6, n), twist (6, n) and fix (3, n) errors: ``e = T x`` (module docstring).

    Parameters as :func:`ros_covariances`, for one output or for several along leading axes
    (``latitude`` and ``height`` of shape ``S``, ``C_b_n``, ``C_m_b`` of ``S + (3, 3)``,
    ``v_n``, ``w_im_m`` of ``S + (3,)``); the maps then have the leading axes ``S`` too.
    """
    n = layout.size
    lat = np.asarray(latitude, dtype=np.float64)
    h = np.asarray(height, dtype=np.float64)
    lead = lat.shape
    C = np.asarray(C_b_n, dtype=np.float64).reshape(lead + (3, 3))
    C_n_b = np.swapaxes(C, -1, -2)
    v = np.asarray(v_n, dtype=np.float64).reshape(lead + (3,))
    C_mb = np.asarray(C_m_b, dtype=np.float64).reshape(lead + (3, 3))
    w = np.asarray(w_im_m, dtype=np.float64).reshape(lead + (3,))
    lat0, _, h0 = origin
    R_M0, R_N0 = (float(r) for r in radii_of_curvature(lat0))
    R_M, R_N = radii_of_curvature(lat)

    T_pose = np.zeros(lead + (6, n))
    T_pose[..., 0, DLON] = (R_N0 + h0) * np.cos(lat0)
    T_pose[..., 1, DLAT] = R_M0 + h0
    T_pose[..., 3:6, PHI] = -np.eye(3)

    T_fix = np.zeros(lead + (3, n))
    T_fix[..., 0, DLON] = (R_N + h) * np.cos(lat)
    T_fix[..., 1, DLAT] = R_M + h
    if layout.vertical:
        T_pose[..., 2, DH] = 1.0
        T_fix[..., 2, DH] = 1.0

    # G is affine in the rate: G(w) = G(0) + sum_j w_j (G(e_j) - G(0)), so one map per
    # axis serves every output.
    G0 = gyro_error_map(layout, np.zeros(3))
    G = G0 + np.einsum('...j,jin->...in', w, np.stack(
        [gyro_error_map(layout, np.eye(3)[j]) - G0 for j in range(3)]))
    # Rates of n relative to i and their derivatives (earth.earth_rate_n, transport_rate_n);
    # the radii's change with latitude (~v / R^2 dR/dL) is left out.
    w_in_n = earth_rate_n(lat) + transport_rate_n(lat, h, v)
    d_w_in = np.zeros(lead + (3, n))
    d_w_in[..., 1, DLAT] = -OMEGA_IE * np.sin(lat)
    d_w_in[..., 2, DLAT] = OMEGA_IE * np.cos(lat) + v[..., 0] / ((R_N + h) * np.cos(lat)**2)
    d_w_in[..., 1, DV.start] = 1.0 / (R_N + h)
    d_w_in[..., 2, DV.start] = np.tan(lat) / (R_N + h)
    d_w_in[..., 0, DV.start + 1] = -1.0 / (R_M + h)
    angular = C_mb @ G - C_n_b @ d_w_in
    angular[..., PHI] += C_n_b @ skew(w_in_n)
    T_twist = np.concatenate([C_BASELINK_B.T @ velocity_b_measurement(
                                  n, C, v, vertical=layout.vertical),
                              C_BASELINK_B.T @ angular], axis=-2)
    return T_pose, T_twist, T_fix


def ros_covariances(
    P: ArrayLike, layout: StateLayout, *, latitude: ArrayLike, height: ArrayLike,
    origin: tuple[float, float, float], C_b_n: ArrayLike, v_n: ArrayLike, C_m_b: ArrayLike,
    w_im_m: ArrayLike, gyro_arw: ArrayLike, dt: float, height_sigma: float,
    vertical_velocity_sigma: float,
) -> tuple[Array, Array, Array]:
    """
    Pose, twist and fix covariances of one output (module docstring), or of several.

    Parameters
    ----------
    P : (n, n) array, the filter's covariance (SI, state order of ``layout``)
    layout : StateLayout of the filter
    latitude, height : rad, m, navigated position
    origin : (latitude, longitude, height) of ``odom``, rad and m
    C_b_n : (3, 3) vehicle attitude; v_n : (3,) m/s, E N U
    C_m_b : (3, 3) IMU to vehicle (encoders)
    w_im_m : (3,) rad/s, the IMU rate (interval mean, compensated)
    gyro_arw : (3,) rad/sqrt(s), gyro white noise the filter assumes
    dt : s, the interval the published rate is the mean of
    height_sigma, vertical_velocity_sigma : m and m/s, of the held vertical channel (not
        used when ``layout.vertical``: the filter's states give them)

    Several outputs: ``P`` and the per-output arguments with the same leading axes, as
    :func:`error_maps` takes them (:func:`output_covariances`).

    Returns
    -------
    pose : (6, 6) array, x y z (m) and rotation about x y z of ``odom`` (rad)
    twist : (6, 6) array, linear (m/s) and angular (rad/s) velocity in ``base_link``
    fix : (3, 3) array, m^2, E N U at the fix
    """
    Pm = np.asarray(P, dtype=np.float64)
    T_pose, T_twist, T_fix = error_maps(layout, latitude=latitude, height=height,
                                        origin=origin, C_b_n=C_b_n, v_n=v_n, C_m_b=C_m_b,
                                        w_im_m=w_im_m)
    lead = T_pose.shape[:-2]
    pose = T_pose @ Pm @ _transposed(T_pose)
    fix = T_fix @ Pm @ _transposed(T_fix)
    twist = T_twist @ Pm @ _transposed(T_twist)
    if not layout.vertical:
        pose[..., 2, 2] += height_sigma**2
        fix[..., 2, 2] += height_sigma**2
        C_n_b = _transposed(np.asarray(C_b_n, dtype=np.float64).reshape(lead + (3, 3)))
        up_bl = C_BASELINK_B.T @ C_n_b[..., :, 2:3]
        twist[..., 0:3, 0:3] += vertical_velocity_sigma**2 * (up_bl @ _transposed(up_bl))
    C_bl_m = C_BASELINK_B.T @ np.asarray(C_m_b, dtype=np.float64).reshape(lead + (3, 3))
    white = np.asarray(gyro_arw, dtype=np.float64).reshape(3)**2 / dt
    twist[..., 3:6, 3:6] += (C_bl_m * white) @ _transposed(C_bl_m)
    # Symmetric to the last bit (T P T^T is only to round-off), as consumers expect.
    return _symmetric(pose), _symmetric(twist), _symmetric(fix)


def output_covariances(
    P: ArrayLike, P_index: ArrayLike, layout: StateLayout, *, latitude: ArrayLike,
    height: ArrayLike, origin: tuple[float, float, float], C_b_n: ArrayLike, v_n: ArrayLike,
    C_m_b: ArrayLike, w_im_m: ArrayLike, gyro_arw: ArrayLike, dt: float, height_sigma: float,
    vertical_velocity_sigma: float,
) -> tuple[Array, Array, Array]:
    """
    :func:`ros_covariances` of ``M`` outputs at once, output ``i`` with ``P[P_index[i]]``.

    A batch run writes one a second for days, and one call per output costs about 0.3 ms.

    Parameters
    ----------
    P : (K, n, n) array, the filter's covariances
    P_index : (M,) int, the row of ``P`` of each output
    latitude, height : (M,) arrays; C_b_n, C_m_b : (M, 3, 3); v_n, w_im_m : (M, 3)
    the others : as :func:`ros_covariances`, the same for every output

    Returns
    -------
    pose (M, 6, 6), twist (M, 6, 6), fix (M, 3, 3) arrays
    """
    index = np.asarray(P_index, dtype=np.int64).reshape(-1)
    return ros_covariances(
        np.asarray(P, dtype=np.float64)[index], layout,
        latitude=np.asarray(latitude, dtype=np.float64).reshape(index.shape),
        height=height, origin=origin, C_b_n=C_b_n, v_n=v_n, C_m_b=C_m_b, w_im_m=w_im_m,
        gyro_arw=gyro_arw, dt=dt, height_sigma=height_sigma,
        vertical_velocity_sigma=vertical_velocity_sigma)


def _transposed(A: Array) -> Array:
    return np.swapaxes(A, -1, -2)


def _symmetric(A: Array) -> Array:
    result: Array = 0.5 * (A + _transposed(A))
    return result
