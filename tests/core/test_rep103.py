"""Tests of rins_core.rep103: base_link, ENU orientation and vector conversions."""

import math

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest
from scipy.spatial.transform import Rotation

from rins_core import rep103, rotation
from rins_core.units import DEG

EPS = np.finfo(np.float64).eps
# Products of a few 3x3 rotations: each element rounds a handful of times.
MATRIX_TOL = 8 * EPS


def _ros_rpy(q):
    """ROS roll, pitch, yaw of [x, y, z, w] (tf2 getRPY: C = Rz(yaw) Ry(pitch) Rx(roll))."""
    yaw, pitch, roll = Rotation.from_quat(q).as_euler('ZYX')
    return roll, pitch, yaw


def test_base_link_axes_in_b():
    # Columns of C_baselink_b are the base_link axes in b: forward = b_y, left = -b_x,
    # up = b_z; it is the rotation Rz(+90 deg) and maps base_link coordinates to b.
    C = rep103.C_BASELINK_B
    assert_array_equal(C[:, 0], [0.0, 1.0, 0.0])
    assert_array_equal(C[:, 1], [-1.0, 0.0, 0.0])
    assert_array_equal(C[:, 2], [0.0, 0.0, 1.0])
    assert_allclose(C, rotation.rz(math.pi / 2), rtol=0, atol=EPS)
    assert np.linalg.det(C) == 1.0


def test_heading_north_is_ros_yaw_plus_half_pi():
    q = rep103.ros_orientation_enu_flu(np.eye(3))
    roll, pitch, yaw = _ros_rpy(q)
    # Geometry: base_link x (forward) in ENU is the first column; for heading 0 it is North.
    forward_n = rotation.dcm_from_quat(q)[:, 0]
    assert_allclose(forward_n, [0.0, 1.0, 0.0], rtol=0, atol=4 * EPS)
    assert_allclose([roll, pitch, yaw], [0.0, 0.0, math.pi / 2], rtol=0, atol=4 * EPS)


def test_heading_west_is_ros_yaw_pi():
    # Heading +90 deg is counter-clockwise from North seen from above: West.
    C_b_n = rotation.dcm_from_euler(math.pi / 2, 0.0, 0.0)
    assert_allclose(C_b_n[:, 1], [-1.0, 0.0, 0.0], rtol=0, atol=4 * EPS)
    q = rep103.ros_orientation_enu_flu(C_b_n)
    assert_allclose(rotation.dcm_from_quat(q)[:, 0], [-1.0, 0.0, 0.0], rtol=0, atol=4 * EPS)
    _, _, yaw = _ros_rpy(q)
    assert abs(abs(yaw) - math.pi) < 4 * EPS


def test_nose_up_is_negative_ros_pitch():
    theta = 10.0 * DEG
    C_b_n = rotation.dcm_from_euler(0.0, theta, 0.0)
    # Geometry first: positive pitch raises the forward axis b_y (nose up).
    assert C_b_n[2, 1] == pytest.approx(math.sin(theta), abs=4 * EPS)
    C_bl_n = rotation.dcm_from_quat(rep103.ros_orientation_enu_flu(C_b_n))
    forward_up = C_bl_n[2, 0]
    assert forward_up == pytest.approx(math.sin(theta), abs=4 * EPS)
    # REP-103 pitch turns about y (left): Ry(p) [1, 0, 0] = [cos p, 0, -sin p], so a raised
    # nose is a negative pitch, and the RPY extraction agrees.
    assert_allclose(rotation.ry(-theta) @ [1.0, 0.0, 0.0], [math.cos(theta), 0, math.sin(theta)],
                    rtol=0, atol=4 * EPS)
    roll, pitch, yaw = _ros_rpy(rep103.ros_orientation_enu_flu(C_b_n))
    assert_allclose([roll, pitch, yaw], [0.0, -theta, math.pi / 2], rtol=0, atol=8 * EPS)


def test_right_side_down_is_positive_ros_roll():
    gamma = 7.0 * DEG
    # Roll is about the forward axis b_y: Ry(gamma) tilts the up axis to the right
    # (+b_x), i.e. the right side goes down. REP-103 roll about x (forward) with
    # Rx(r) [0, 0, 1] = [0, -sin r, cos r] tilts up towards -y (right): the same sense.
    C_b_n = rotation.dcm_from_euler(0.0, 0.0, gamma)
    assert C_b_n[0, 2] == pytest.approx(math.sin(gamma), abs=4 * EPS)
    roll, pitch, yaw = _ros_rpy(rep103.ros_orientation_enu_flu(C_b_n))
    assert_allclose([roll, pitch, yaw], [gamma, 0.0, math.pi / 2], rtol=0, atol=8 * EPS)


def test_ros_orientation_round_trip_and_axes():
    rng = np.random.default_rng(11)
    C_b_n = rotation.dcm_from_euler(rng.uniform(-np.pi, np.pi, 20), rng.uniform(-1, 1, 20),
                                    rng.uniform(-np.pi, np.pi, 20))
    q = rep103.ros_orientation_enu_flu(C_b_n)
    assert q.shape == (20, 4)
    assert np.all(q[:, 3] >= 0.0)
    C_bl_n = rotation.dcm_from_quat(q)
    # base_link axes in ENU: forward = b_y, left = -b_x, up = b_z of the vehicle.
    assert_allclose(C_bl_n[:, :, 0], C_b_n[:, :, 1], rtol=0, atol=MATRIX_TOL)
    assert_allclose(C_bl_n[:, :, 1], -C_b_n[:, :, 0], rtol=0, atol=MATRIX_TOL)
    assert_allclose(C_bl_n[:, :, 2], C_b_n[:, :, 2], rtol=0, atol=MATRIX_TOL)
    assert_allclose(rep103.C_b_n_from_ros_orientation(q), C_b_n, rtol=0,
                    atol=MATRIX_TOL)


def test_twist_vectors_b_to_base_link():
    # Driving forward at 5 m/s: b velocity [0, 5, 0] is base_link x = 5.
    assert_array_equal(rep103.vector_b_to_base_link([0.0, 5.0, 0.0]), [5.0, 0.0, 0.0])
    # Moving to the right, b_x: base_link -y.
    assert_array_equal(rep103.vector_b_to_base_link([1.0, 0.0, 0.0]), [0.0, -1.0, 0.0])
    # A yaw rate about b_z is the same about base_link z.
    assert_array_equal(rep103.vector_b_to_base_link([0.0, 0.0, 0.2]), [0.0, 0.0, 0.2])
    rng = np.random.default_rng(12)
    v_b = rng.standard_normal((10, 3))
    v_bl = rep103.vector_b_to_base_link(v_b)
    assert_array_equal(rep103.vector_base_link_to_b(v_bl), v_b)
    # The same vector in n either way: C_baselink_n v_baselink = C_b_n v_b.
    C_b_n = rotation.dcm_from_euler(0.7, 0.1, -0.2)
    C_bl_n = rotation.dcm_from_quat(rep103.ros_orientation_enu_flu(C_b_n))
    assert_allclose(v_bl @ C_bl_n.T, v_b @ C_b_n.T, rtol=0, atol=MATRIX_TOL * 4)


# ------------------------------------------------------------------------- rate steps
