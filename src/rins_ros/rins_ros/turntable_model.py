"""
The turntable as ROS sees it: the frame tree (REP-105 style) and its URDF.

Frames (each name may carry a ``frame_prefix``, ``<prefix>/<name>``)::

    base_link                the vehicle, REP-103 (x forward, y left, z up)
      turntable_base         b: the turntable base, x right, y forward, z up (fixed)
        outer_gimbal         turns by alpha about turntable_base z   (joint ``outer``)
          inner_gimbal       p: turns by beta about outer_gimbal x   (joint ``inner``)
            imu_link         m: the IMU's sensitive axes, C_m_p      (fixed: the mounting)

A transform ``parent -> child`` holds the child's axes in the parent, i.e. the rotation
``C_child_parent`` (``v_parent = C_child_parent @ v_child``): ``C_p_b`` for
``turntable_base -> inner_gimbal`` and ``C_m_p`` for ``inner_gimbal -> imu_link``. The whole
chain ``base_link -> imu_link`` is ``C_b_baselink @ C_p_b @ C_m_p = C_b_baselink @ C_m_b``.
The gimbal axes are the ideal ones and the angles are the encoder readings, as the
navigator uses them.

The URDF is the same tree: revolute joints named as in ``/turntable/joint_states``
(``outer``, ``inner``) and fixed joints for the base and the mounting, so that
``robot_state_publisher`` or a viewer reproduces the transforms from the joint states. Its
link names carry no prefix, as URDFs do: a consumer applies the frame prefix
(``robot_state_publisher``'s ``frame_prefix``, a viewer's frame prefix setting).
"""

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core.rep103 import C_BASELINK_B
from rins_core.rotation import quat_from_dcm, rx, rz

Array = NDArray[np.float64]

BASE_LINK = 'base_link'
TURNTABLE_BASE = 'turntable_base'
OUTER_GIMBAL = 'outer_gimbal'
INNER_GIMBAL = 'inner_gimbal'
IMU_LINK = 'imu_link'
ODOM = 'odom'
OUTER_JOINT = 'outer'
INNER_JOINT = 'inner'

C_B_BASELINK = C_BASELINK_B.T
"""``turntable_base`` (b) axes in ``base_link``: ``v_baselink = C_B_BASELINK @ v_b``."""


def frame(prefix: str, name: str) -> str:
    """``name`` with the frame prefix: ``'ins_a/imu_link'``; no prefix, no slash."""
    prefix = prefix.strip('/')
    return f'{prefix}/{name}' if prefix else name


def static_transforms(C_m_p: ArrayLike, prefix: str = '') -> list[tuple[str, str, Array]]:
    """
    The fixed transforms: ``base_link -> turntable_base`` and the mounting.

    Returns
    -------
    list of (parent frame, child frame, quaternion [x, y, z, w] of C_child_parent)
    """
    return [
        (frame(prefix, BASE_LINK), frame(prefix, TURNTABLE_BASE), quat_from_dcm(C_B_BASELINK)),
        (frame(prefix, INNER_GIMBAL), frame(prefix, IMU_LINK),
         quat_from_dcm(np.asarray(C_m_p, dtype=np.float64))),
    ]


def gimbal_transforms(alpha: ArrayLike, beta: ArrayLike, prefix: str = ''
                      ) -> list[tuple[str, str, Array]]:
    """
    The moving transforms at gimbal angles ``alpha``, ``beta`` (rad, shape (...)).

    Returns
    -------
    list of (parent frame, child frame, quaternions (..., 4) [x, y, z, w])
    """
    return [
        (frame(prefix, TURNTABLE_BASE), frame(prefix, OUTER_GIMBAL), quat_from_dcm(rz(alpha))),
        (frame(prefix, OUTER_GIMBAL), frame(prefix, INNER_GIMBAL), quat_from_dcm(rx(beta))),
    ]


def rpy_from_dcm(C: ArrayLike) -> tuple[float, float, float]:
    """URDF's fixed-axis roll, pitch, yaw of a rotation: ``C = Rz(yaw) Ry(pitch) Rx(roll)``."""
    R = np.asarray(C, dtype=np.float64)
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) < 1e-12:  # pitch +-90 deg: put all of z into roll
        return math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0
    return math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])


def _origin(C: ArrayLike) -> str:
    roll, pitch, yaw = rpy_from_dcm(C)
    return f'<origin xyz="0 0 0" rpy="{roll!r} {pitch!r} {yaw!r}"/>'


def urdf(C_m_p: ArrayLike, *, name: str = 'rins_turntable') -> str:
    """
    The URDF of the turntable with the IMU mounted by ``C_m_p``.

    Links have small visual boxes (a base plate, two gimbal rings and the IMU cube) so a
    viewer shows the gimbals turn; masses are left out (nothing is simulated physically).
    """
    links = {
        BASE_LINK: '',
        TURNTABLE_BASE: _box('0.40 0.40 0.02', '0 0 -0.12', 'grey'),
        OUTER_GIMBAL: _box('0.30 0.30 0.02', '0 0 -0.09', 'blue'),
        INNER_GIMBAL: _box('0.02 0.22 0.22', '0 0 0', 'orange'),
        IMU_LINK: _box('0.08 0.08 0.08', '0 0 0', 'white'),
    }
    joints = [
        ('base_to_turntable', 'fixed', BASE_LINK, TURNTABLE_BASE, _origin(C_B_BASELINK), ''),
        (OUTER_JOINT, 'revolute', TURNTABLE_BASE, OUTER_GIMBAL, _origin(np.eye(3)),
         '<axis xyz="0 0 1"/>'),
        (INNER_JOINT, 'revolute', OUTER_GIMBAL, INNER_GIMBAL, _origin(np.eye(3)),
         '<axis xyz="1 0 0"/>'),
        ('mounting', 'fixed', INNER_GIMBAL, IMU_LINK, _origin(C_m_p), ''),
    ]
    out = ['<?xml version="1.0"?>', f'<robot name="{name}">',
           '  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>',
           '  <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>',
           '  <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>',
           '  <material name="white"><color rgba="0.95 0.95 0.95 1"/></material>']
    for link, visual in links.items():
        out.append(f'  <link name="{link}">{visual}</link>')
    for joint, kind, parent, child, origin, axis in joints:
        # The gimbals turn without end stops (the schemes turn them by 180 deg and more).
        limit = '<limit lower="-1e9" upper="1e9" effort="0" velocity="10"/>' \
            if kind == 'revolute' else ''
        out.append(f'  <joint name="{joint}" type="{kind}">'
                   f'<parent link="{parent}"/>'
                   f'<child link="{child}"/>{origin}{axis}{limit}</joint>')
    out.append('</robot>')
    return '\n'.join(out) + '\n'


def _box(size: str, xyz: str, material: str) -> str:
    return (f'<visual><origin xyz="{xyz}" rpy="0 0 0"/><geometry><box size="{size}"/>'
            f'</geometry><material name="{material}"/></visual>')
