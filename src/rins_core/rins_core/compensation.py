"""
Rotation compensation and the ROS attitude convention.

The navigator integrates the IMU's attitude ``C_m_n``; the vehicle's attitude follows from
the encoder angles and the mounting (DESIGN section 4):
``C_b_n = C_m_n @ C_m_b.T`` with ``C_m_b = C_p_b(alpha, beta) @ C_m_p``. The ideal gimbal
axes are used: the navigator knows the encoder angles, not the axis tilt.

At the ROS boundary the vehicle frame ``b`` (x right, y forward, z up) is replaced by
REP-103's ``base_link`` (x forward, y left, z up) in ENU. The ``base_link`` axes in ``b``
are forward = ``b_y``, left = ``-b_x``, up = ``b_z``; as the columns of a matrix they give

    C_baselink_b = [[0, -1, 0],
                    [1,  0, 0],
                    [0,  0, 1]]   (= Rz(+90 deg))

which maps ``base_link`` coordinates to ``b`` coordinates (``v_b = C_baselink_b @
v_baselink``; its first column is the forward axis ``b_y``). The chain rule
``C_a_c = C_b_c @ C_a_b`` then gives ``C_baselink_n = C_b_n @ C_baselink_b``, whose
quaternion is the ``orientation`` of ``/nav/odometry``.

References
----------
REP-103, Standard Units of Measure and Coordinate Conventions (ROS Enhancement Proposal).
Wei, Zha & Chang 2022, Meas. Sci. Technol. 33 095105: the vehicle attitude of a dual-axis
RINS from the IMU attitude and the gimbal angles.
"""

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core.earth import local_enu
from rins_core.params import ConfigError
from rins_core.rotation import dcm_from_quat, euler_from_dcm, quat_from_dcm
from rins_core.strapdown import NavState
from rins_core.trajectory import Scenario
from rins_core.turntable import C_p_b, w_bp_p

Array = NDArray[np.float64]

C_BASELINK_B = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
"""``C_baselink_b``: columns are the ``base_link`` axes (forward, left, up) in ``b``."""
C_BASELINK_B.setflags(write=False)


def vehicle_attitude(
    C_m_n: ArrayLike, alpha: ArrayLike, beta: ArrayLike, C_m_p: ArrayLike
) -> Array:
    """
    Vehicle attitude ``C_b_n = C_m_n @ (C_p_b(alpha, beta) @ C_m_p).T``.

    Parameters
    ----------
    C_m_n : (..., 3, 3) array, IMU attitude from the navigator
    alpha, beta : (...) arrays, rad, outer and inner encoder angles
    C_m_p : (3, 3) or (..., 3, 3) array, IMU mounting on the inner gimbal

    Returns
    -------
    C_b_n : (..., 3, 3) array
    """
    C_m_b = C_p_b(alpha, beta) @ np.asarray(C_m_p, dtype=np.float64)
    result: Array = np.asarray(C_m_n, dtype=np.float64) @ np.swapaxes(C_m_b, -1, -2)
    return result


def initial_state_from_truth(
    scenario: Scenario, *, C_p_b: ArrayLike, C_m_p: ArrayLike, t: float = 0.0
) -> NavState:
    """
    The true navigation state at ``t``: the navigator starts from it (DESIGN section 4).

    ``C_m_n = C_b_n(t) @ C_p_b @ C_m_p`` with the scenario's vehicle attitude; velocity and
    position are the scenario's. The batch runner passes the true ``C_p_b`` of the
    turntable, the nav node the ideal ``C_p_b`` of the first joint state's encoder angles
    (the same matrix for an ideal turntable with exact encoders).

    Parameters
    ----------
    scenario : Scenario, the vehicle truth
    C_p_b : (3, 3) array, gimbal attitude (rotation frame ``p`` to vehicle ``b``) at ``t``
    C_m_p : (3, 3) array, IMU mounting
    t : float, s

    Returns
    -------
    NavState
    """
    C_b_n = scenario.C_b_n(t)
    latitude, longitude, height = scenario.position(t)
    C_m_n = C_b_n @ np.asarray(C_p_b, dtype=np.float64) @ np.asarray(C_m_p, dtype=np.float64)
    return NavState(C_m_n=C_m_n, v_n=scenario.velocity_n(t).reshape(3),
                    latitude=float(latitude), longitude=float(longitude), height=float(height))


def vehicle_euler(
    C_m_n: ArrayLike, alpha: ArrayLike, beta: ArrayLike, C_m_p: ArrayLike
) -> tuple[Array, Array, Array]:
    """
    Vehicle heading, pitch and roll (rad) in DESIGN's convention, from the IMU attitude.

    See :func:`vehicle_attitude` and :func:`rins_core.rotation.euler_from_dcm`.
    """
    return euler_from_dcm(vehicle_attitude(C_m_n, alpha, beta, C_m_p))


RATE_STEP_THRESHOLD = 0.1 * math.pi / 180.0
"""A change of a gimbal rate (rad/s) between consecutive sample intervals larger than this
is a rate step. 0.1 deg/s in one 10 ms sample would be an acceleration of 10 deg/s^2, more
than turntables of this class do; the ideal profile's steps are 6 deg/s."""


class GimbalRateSteps:
    """
    The ``gimbal_rate_change`` input of :meth:`rins_core.strapdown.Strapdown.run`.

    The coning and sculling corrections take the previous intervals as evidence about the
    current one; across a jump of a gimbal rate (the ideal profile jumps between rest and
    cruise on sample ticks) that evidence is wrong by the jump, about 4e-8 rad of attitude
    error each time. The joint states give the jump: their velocities are the gimbal rates,
    the one at ``t_{k-1}`` that of interval ``k``. Sample ``k`` is a step when the rate
    jumps at ``t_{k-1}`` by more than ``threshold`` and holds on either side (at
    ``t_{k-3}``, ``t_{k-2}`` and at ``t_{k-1}``, ``t_k``); it then gets the change of the
    IMU's rate in ``m``, ``C_m_p^T w_bp_p(beta_{k-1}, d alpha_rate, d beta_rate)``, times
    ``dt``. A finite acceleration, however large, changes the rate at consecutive ticks and
    is left to the corrections, which follow smooth rates.

    The live navigator and the batch runner both feed it the joint states at the ticks
    (encoder angle, commanded rates; ideal axes, as the navigation knows them), so both
    pass the same input to the strapdown.

    Parameters
    ----------
    C_m_p : (3, 3) array, IMU mounting
    rate_hz : float, sample rate
    threshold : float, rad/s
    """

    def __init__(self, C_m_p: ArrayLike, rate_hz: float,
                 threshold: float = RATE_STEP_THRESHOLD) -> None:
        self.C_m_p = np.array(C_m_p, dtype=np.float64)
        self.dt = 1.0 / float(rate_hz)
        self.threshold = threshold
        self._earlier: Array | None = None

    def changes(self, beta_start: ArrayLike, tick_rates: ArrayLike) -> Array:
        """
        The ``gimbal_rate_change`` rows of the next ``N`` samples.

        Parameters
        ----------
        beta_start : (N,) array, rad, inner encoder angle at each interval start
        tick_rates : (N + 1, 2) array, rad/s, outer and inner joint-state velocities at the
            ticks from the first interval's start to the last interval's end

        Returns
        -------
        (N, 3) array, rad: zero rows except at rate steps
        """
        rates = np.asarray(tick_rates, dtype=np.float64).reshape(-1, 2)
        beta = np.asarray(beta_start, dtype=np.float64).reshape(-1)
        n = beta.shape[0]
        if rates.shape[0] != n + 1:
            raise ConfigError(f'tick_rates has {rates.shape[0]} rows for {n} samples: '
                              'expected one per interval start plus the last end')
        changes = np.zeros((n, 3))
        if n == 0:
            return changes
        # The two ticks before the first interval start (at the start of a run: the rate
        # held, as nothing is known before it).
        earlier = np.repeat(rates[:1], 2, axis=0) if self._earlier is None else self._earlier
        seq = np.concatenate([earlier, rates])  # seq[i + 2] is the rate of sample i's interval
        self._earlier = seq[-3:-1].copy()
        # change[i + 1] is the jump at sample i's interval start, change[i] the one before,
        # change[i + 2] the one after.
        change = np.diff(seq, axis=0)
        big = np.abs(change) > self.threshold
        moved = big[:, 0] | big[:, 1]
        steps = np.nonzero(moved[1:n + 1] & ~moved[:n] & ~moved[2:n + 2])[0]
        jump = change[1:n + 1]
        # C_m_p^T w_bp_p dt, row by row: the step of the gimbal's increment in m.
        changes[steps] = w_bp_p(beta[steps], jump[steps, 0], jump[steps, 1]) @ self.C_m_p \
            * self.dt
        return changes


def ros_orientation_enu_flu(C_b_n: ArrayLike) -> Array:
    """
    REP-103 orientation of ``base_link`` (x forward, y left, z up) in ENU.

    ``C_baselink_n = C_b_n @ C_BASELINK_B``. A vehicle heading North (DESIGN heading 0)
    has ROS yaw +pi/2; nose up (positive DESIGN pitch) is negative ROS pitch, since ROS
    pitch turns about the left axis and turns the forward axis down.

    Parameters
    ----------
    C_b_n : (..., 3, 3) array, vehicle attitude (``b``: x right, y forward, z up)

    Returns
    -------
    (..., 4) array, quaternion ``[x, y, z, w]`` of ``C_baselink_n``, with ``w >= 0``
    """
    return quat_from_dcm(np.asarray(C_b_n, dtype=np.float64) @ C_BASELINK_B)


def C_b_n_from_ros_orientation(q_baselink_n: ArrayLike) -> Array:
    """
    Inverse of :func:`ros_orientation_enu_flu`: ``C_b_n = C_baselink_n @ C_BASELINK_B.T``.

    Parameters
    ----------
    q_baselink_n : (..., 4) array, quaternion ``[x, y, z, w]``

    Returns
    -------
    C_b_n : (..., 3, 3) array
    """
    result: Array = dcm_from_quat(q_baselink_n) @ C_BASELINK_B.T
    return result


def vector_b_to_base_link(v_b: ArrayLike) -> Array:
    """
    Coordinates of a vector from ``b`` to ``base_link``, e.g. a twist's two parts.

    ``v_baselink = C_BASELINK_B.T @ v_b = [v_y, -v_x, v_z]``.

    Parameters
    ----------
    v_b : (..., 3) array

    Returns
    -------
    (..., 3) array
    """
    result: Array = np.asarray(v_b, dtype=np.float64) @ C_BASELINK_B
    return result


def vector_base_link_to_b(v_baselink: ArrayLike) -> Array:
    """
    Inverse of :func:`vector_b_to_base_link`: ``v_b = C_BASELINK_B @ v_baselink``.

    Parameters
    ----------
    v_baselink : (..., 3) array

    Returns
    -------
    (..., 3) array
    """
    result: Array = np.asarray(v_baselink, dtype=np.float64) @ C_BASELINK_B.T
    return result


def vehicle_rate_b(
    w_im_m: ArrayLike, C_m_n: ArrayLike, w_in_n: ArrayLike, alpha: ArrayLike, beta: ArrayLike,
    alpha_rate: ArrayLike, beta_rate: ArrayLike, C_m_p: ArrayLike,
) -> Array:
    """
    Vehicle angular rate ``w_nb_b`` from the IMU rate and the gimbal motion.

    ``w_nm = w_nb + w_bp`` (the IMU is fixed to ``p``), so
    ``w_nb_b = C_m_b (w_im_m - C_n_m w_in_n) - C_p_b w_bp_p`` with ``C_m_b = C_p_b C_m_p``.
    With interval-mean IMU rates the result is the interval mean, not the value at the
    interval end.

    Parameters
    ----------
    w_im_m : (..., 3) rad/s, IMU angular rate (compensated measurement)
    C_m_n : (..., 3, 3), IMU attitude
    w_in_n : (..., 3) rad/s, rate of ``n`` relative to inertial space
    alpha, beta, alpha_rate, beta_rate : (...) encoder angles (rad) and rates (rad/s)
    C_m_p : (3, 3), mounting

    Returns
    -------
    (..., 3) array, rad/s
    """
    C_pb = C_p_b(alpha, beta)
    C_mb = C_pb @ np.asarray(C_m_p, dtype=np.float64)
    C_nm = np.swapaxes(np.asarray(C_m_n, dtype=np.float64), -1, -2)
    w_nm_m = np.asarray(w_im_m, dtype=np.float64) - np.einsum(
        '...ij,...j->...i', C_nm, np.asarray(w_in_n, dtype=np.float64))
    w_bp = np.einsum('...ij,...j->...i', C_pb, w_bp_p(beta, alpha_rate, beta_rate))
    result: Array = np.einsum('...ij,...j->...i', C_mb, w_nm_m) - w_bp
    return result


def odometry_arrays(
    latitude: ArrayLike, longitude: ArrayLike, height: ArrayLike, C_b_n: ArrayLike,
    v_n: ArrayLike, w_nb_b: ArrayLike, *, origin: tuple[float, float, float],
) -> tuple[Array, Array, Array, Array]:
    """
    The numbers of ``/nav/odometry`` and ``/truth/odometry``: one builder for every writer.

    Parameters
    ----------
    latitude, longitude : (M,) arrays, rad
    height : (M,) array, m
    C_b_n : (M, 3, 3) array, vehicle attitude
    v_n : (M, 3) array, m/s, velocity E N U
    w_nb_b : (M, 3) array, rad/s, vehicle rate relative to ``n``, in ``b``
    origin : (latitude, longitude, height) of the local ENU ``odom`` frame, rad and m

    Returns
    -------
    position_enu : (M, 3) array, m, in ``odom``
    orientation : (M, 4) array, quaternion ``[x, y, z, w]`` of ``base_link`` in ENU
    linear_velocity : (M, 3) array, m/s, in ``base_link``
    angular_velocity : (M, 3) array, rad/s, in ``base_link``
    """
    C = np.asarray(C_b_n, dtype=np.float64)
    position = local_enu(latitude, longitude, height, origin_latitude=origin[0],
                         origin_longitude=origin[1], origin_height=origin[2])
    orientation = ros_orientation_enu_flu(C)
    # v_b = C_n_b v_n = C_b_n^T v_n, then from b to base_link coordinates.
    linear = vector_b_to_base_link(np.einsum('...ji,...j->...i', C,
                                             np.asarray(v_n, dtype=np.float64)))
    angular = vector_b_to_base_link(w_nb_b)
    return position, orientation, linear, angular
