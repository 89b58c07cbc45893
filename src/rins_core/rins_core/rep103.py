"""
The ROS frame conventions (REP-103) at the boundary of the core.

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
"""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core.earth import local_enu
from rins_core.rotation import dcm_from_quat, quat_from_dcm

Array = NDArray[np.float64]

C_BASELINK_B = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
"""``C_baselink_b``: columns are the ``base_link`` axes (forward, left, up) in ``b``."""
C_BASELINK_B.setflags(write=False)


def ros_orientation_enu_flu(C_b_n: ArrayLike) -> Array:
    """
    REP-103 orientation of ``base_link`` (x forward, y left, z up) in ENU.

    ``C_baselink_n = C_b_n @ C_BASELINK_B``. A vehicle heading North (heading 0,
    docs/design.md 1.4) has ROS yaw +pi/2; nose up (positive pitch) is negative ROS pitch,
    since ROS pitch turns about the left axis and turns the forward axis down.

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
