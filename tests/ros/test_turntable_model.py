"""
The turntable's frame tree and URDF against the core's kinematics.

The URDF's forward kinematics are computed here from the XML alone (URDF conventions:
fixed-axis rpy, revolute joints about their axis), independently of rins_core.rotation, and
the transforms the turntable publishes are composed the way a tf2 consumer composes them.
"""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from rins_core.rep103 import C_BASELINK_B
from rins_core.turntable import C_p_b, mounting_matrix
from rins_ros import turntable_model as model

MOUNTS = ('traditional', 'body_diagonal')
# A product of four rotations, each with elements rounded to an ulp: a few 1e-16.
TOLERANCE = 1e-12


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch),
                              math.sin(pitch), math.cos(yaw), math.sin(yaw))
    # URDF: R = Rz(yaw) Ry(pitch) Rx(roll), written out.
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


def _urdf_chain(text: str, joints: dict[str, float], tip: str) -> np.ndarray:
    root = ET.fromstring(text)
    by_child = {j.find('child').get('link'): j for j in root.iter('joint')}
    R = np.eye(3)
    link = tip
    while link in by_child:
        joint = by_child[link]
        origin = joint.find('origin')
        step = _rpy_matrix(*(float(v) for v in origin.get('rpy').split()))
        if joint.get('type') == 'revolute':
            axis = np.array([float(v) for v in joint.find('axis').get('xyz').split()])
            step = step @ _axis_angle(axis, joints[joint.get('name')])
        R = step @ R
        link = joint.find('parent').get('link')
    assert link == model.BASE_LINK
    return R


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize('mount', MOUNTS)
def test_urdf_forward_kinematics_is_the_cores_C_m_b(mount: str) -> None:
    C_m_p = mounting_matrix(mount)
    text = model.urdf(C_m_p)
    rng = np.random.default_rng(5)
    worst = 0.0
    for alpha, beta in rng.uniform(-2 * math.pi, 2 * math.pi, size=(200, 2)):
        chain = _urdf_chain(text, {model.OUTER_JOINT: alpha, model.INNER_JOINT: beta},
                            model.IMU_LINK)
        expected = C_BASELINK_B.T @ C_p_b(alpha, beta) @ C_m_p
        worst = max(worst, float(np.max(np.abs(chain - expected))))
    assert worst < TOLERANCE, worst


@pytest.mark.parametrize('mount', MOUNTS)
def test_published_transforms_compose_to_the_cores_C_m_b(mount: str) -> None:
    C_m_p = mounting_matrix(mount)
    prefix = 'ins_a'
    static = model.static_transforms(C_m_p, prefix)
    rng = np.random.default_rng(6)
    alpha, beta = rng.uniform(-4 * math.pi, 4 * math.pi, size=(2, 300))
    moving = model.gimbal_transforms(alpha, beta, prefix)
    worst = 0.0
    for i in range(alpha.size):
        # As tf2 does: walk from imu_link up to base_link, child by child.
        edges = {child: (parent, q) for parent, child, q in static}
        edges.update({child: (parent, q[i]) for parent, child, q in moving})
        R, link = np.eye(3), model.frame(prefix, model.IMU_LINK)
        while link in edges:
            parent, q = edges[link]
            R = _quat_matrix(q) @ R
            link = parent
        assert link == 'ins_a/base_link'
        expected = C_BASELINK_B.T @ C_p_b(alpha[i], beta[i]) @ C_m_p
        worst = max(worst, float(np.max(np.abs(R - expected))))
    assert worst < TOLERANCE, worst


def test_urdf_joints_match_the_joint_state_names() -> None:
    root = ET.fromstring(model.urdf(np.eye(3)))
    revolute = [j.get('name') for j in root.iter('joint') if j.get('type') == 'revolute']
    assert revolute == ['outer', 'inner']


def test_frame_prefix() -> None:
    assert model.frame('', 'imu_link') == 'imu_link'
    assert model.frame('/traditional/', 'imu_link') == 'traditional/imu_link'


@pytest.mark.parametrize('mount', MOUNTS)
def test_installed_urdf_is_the_generated_one(mount: str) -> None:
    # After changing the model: .venv/bin/python -c "from rins_ros.turntable_model import
    # urdf; ..." writes src/rins_bringup/urdf/rins_turntable_<mount>.urdf (see this test).
    from pathlib import Path

    path = (Path(__file__).resolve().parents[2] / 'src' / 'rins_bringup' / 'urdf'
            / f'rins_turntable_{mount}.urdf')
    assert path.read_text() == model.urdf(mounting_matrix(mount), name=f'rins_turntable_{mount}')
