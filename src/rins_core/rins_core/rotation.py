"""
Rotations: direction cosine matrices, quaternions, rotation vectors, Euler angles.

Quaternions are ``[x, y, z, w]``; Euler angles follow docs/design.md section 1.4:
``C_b_n = Rz(psi) @ Rx(theta) @ Ry(gamma)``.

Every function is vectorised over leading axes: vectors are ``(..., 3)``, matrices
``(..., 3, 3)``, quaternions ``(..., 4)`` and angles ``(...)``.
"""

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

# Below this rotation angle (rad) the Rodrigues coefficients sin(x)/x and (1-cos(x))/x^2 are
# evaluated by their Taylor series: the terms dropped are below x^6/5040 ~ 1e-26 relative.
_SMALL_ANGLE = 1.0e-4


def _as_array(x: ArrayLike) -> Array:
    return np.asarray(x, dtype=np.float64)


def skew(v: ArrayLike) -> Array:
    """
    Cross-product matrix: ``skew(a) @ b == cross(a, b)``.

    Parameters
    ----------
    v : (..., 3) array

    Returns
    -------
    (..., 3, 3) array
    """
    v = _as_array(v)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    zero = np.zeros_like(x)
    return np.stack(
        [
            np.stack([zero, -z, y], axis=-1),
            np.stack([z, zero, -x], axis=-1),
            np.stack([-y, x, zero], axis=-1),
        ],
        axis=-2,
    )


def vee(m: ArrayLike) -> Array:
    """
    Inverse of :func:`skew`, taking the antisymmetric part of ``m``.

    Parameters
    ----------
    m : (..., 3, 3) array

    Returns
    -------
    (..., 3) array
    """
    m = _as_array(m)
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]],
        axis=-1,
    )


def _axis_rotation(angle: ArrayLike, axis: int) -> Array:
    a = _as_array(angle)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., i, j] = -s
    out[..., j, i] = s
    return out


def rx(angle: ArrayLike) -> Array:
    """Right-handed active rotation about x by ``angle`` (rad): ``(...,)`` to ``(..., 3, 3)``."""
    return _axis_rotation(angle, 0)


def ry(angle: ArrayLike) -> Array:
    """Right-handed active rotation about y by ``angle`` (rad): ``(...,)`` to ``(..., 3, 3)``."""
    return _axis_rotation(angle, 1)


def rz(angle: ArrayLike) -> Array:
    """Right-handed active rotation about z by ``angle`` (rad): ``(...,)`` to ``(..., 3, 3)``."""
    return _axis_rotation(angle, 2)


def dcm_from_euler(heading: ArrayLike, pitch: ArrayLike, roll: ArrayLike) -> Array:
    """
    Vehicle attitude ``C_b_n = Rz(heading) @ Rx(pitch) @ Ry(roll)`` (docs/design.md section 1).

    Parameters
    ----------
    heading, pitch, roll : (...) arrays, rad
        Heading about Up (0 = body y axis North, counter-clockwise positive), pitch about
        body x, roll about body y.

    Returns
    -------
    C_b_n : (..., 3, 3) array
    """
    return rz(heading) @ rx(pitch) @ ry(roll)


def euler_from_dcm(C_b_n: ArrayLike) -> tuple[Array, Array, Array]:
    """
    Heading, pitch and roll (rad) of ``C_b_n = Rz(heading) @ Rx(pitch) @ Ry(roll)``.

    Heading and roll are in ``(-pi, pi]``, pitch in ``[-pi/2, pi/2]``. At pitch = +-pi/2
    only heading +- roll is defined; the split returned there is arbitrary but the matrix
    it rebuilds is the same.

    Parameters
    ----------
    C_b_n : (..., 3, 3) array

    Returns
    -------
    heading, pitch, roll : (...) arrays, rad
    """
    C = _as_array(C_b_n)
    # C[2,1] = sin(pitch); C[2,0] = -cos(pitch) sin(roll); C[2,2] = cos(pitch) cos(roll).
    # arctan2, not arcsin: arcsin(C[2,1]) loses half the digits of pitch near +-pi/2.
    cos_pitch = np.hypot(C[..., 2, 0], C[..., 2, 2])
    pitch = np.arctan2(C[..., 2, 1], cos_pitch)
    roll = np.arctan2(-C[..., 2, 0], C[..., 2, 2])
    # At the singularity row 2 carries no roll; set roll to zero there.
    roll = np.where(cos_pitch < 1e-12, 0.0, roll)
    # Heading from the first column of C @ Ry(-roll) = Rz(heading) @ Rx(pitch) @ Ry(d), which
    # is [cos(heading), sin(heading), 0] for d = 0; heading absorbs a roll error d near the
    # singularity, so the matrix rebuilt from the three angles stays accurate to round-off.
    c, s = np.cos(roll), np.sin(roll)
    heading = np.arctan2(c * C[..., 1, 0] + s * C[..., 1, 2], c * C[..., 0, 0] + s * C[..., 0, 2])
    return heading, pitch, roll


def dcm_from_rotvec(rotvec: ArrayLike) -> Array:
    """
    Rodrigues' formula: the rotation by ``|r|`` about ``r / |r|``.

    Parameters
    ----------
    rotvec : (..., 3) array, rad

    Returns
    -------
    (..., 3, 3) array ``I + a [r x] + b [r x]^2`` with ``a = sin(x)/x``, ``b = (1-cos x)/x^2``.
    """
    r = _as_array(rotvec)
    x2 = np.sum(r * r, axis=-1)
    x = np.sqrt(x2)
    small = x < _SMALL_ANGLE
    safe_x = np.where(small, 1.0, x)
    a = np.where(small, 1.0 - x2 / 6.0 + x2 * x2 / 120.0, np.sin(safe_x) / safe_x)
    b = np.where(small, 0.5 - x2 / 24.0 + x2 * x2 / 720.0, (1.0 - np.cos(safe_x)) / safe_x**2)
    K = skew(r)
    eye = np.broadcast_to(np.eye(3), K.shape)
    result: Array = eye + a[..., None, None] * K + b[..., None, None] * (K @ K)
    return result


def quat_from_rotvec(rotvec: ArrayLike) -> Array:
    """Quaternion ``[x, y, z, w]`` of the rotation vector ``rotvec`` ``(..., 3)`` (rad)."""
    r = _as_array(rotvec)
    x2 = np.sum(r * r, axis=-1)
    x = np.sqrt(x2)
    small = x < _SMALL_ANGLE
    safe_x = np.where(small, 1.0, x)
    # sin(x/2)/x, whose series is 1/2 - x^2/48 + x^4/3840.
    k = np.where(small, 0.5 - x2 / 48.0 + x2 * x2 / 3840.0, np.sin(0.5 * safe_x) / safe_x)
    return np.concatenate([k[..., None] * r, np.cos(0.5 * x)[..., None]], axis=-1)


def rotvec_from_quat(q: ArrayLike) -> Array:
    """Rotation vector (rad, angle in ``[0, pi]``) of the quaternion ``[x, y, z, w]``."""
    q = quat_normalize(q)
    # The quaternions q and -q are the same rotation; pick w >= 0 so the angle is <= pi.
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    v = q[..., :3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, q[..., 3])
    small = s < 0.5 * _SMALL_ANGLE
    safe_s = np.where(small, 1.0, s)
    # angle / s, with series 2/w (1 - s^2/(3 w^2)) for small s (from atan(u) = u - u^3/3).
    w = q[..., 3]
    factor = np.where(small, 2.0 / w * (1.0 - s * s / (3.0 * w * w)), angle / safe_s)
    result: Array = factor[..., None] * v
    return result


def dcm_from_quat(q: ArrayLike) -> Array:
    """
    Direction cosine matrix of a quaternion ``[x, y, z, w]``.

    The quaternion is normalised first, so a slightly denormalised input still gives an
    orthonormal matrix.
    """
    q = quat_normalize(q)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def quat_from_dcm(C: ArrayLike) -> Array:
    """
    Quaternion ``[x, y, z, w]`` (with ``w >= 0``) of a direction cosine matrix.

    Uses the largest of the four squared components as pivot (Shepperd's method), so the
    result is accurate for every rotation, including 180 degrees.
    """
    C = _as_array(C)
    tr = C[..., 0, 0] + C[..., 1, 1] + C[..., 2, 2]
    candidates = np.stack([C[..., 0, 0], C[..., 1, 1], C[..., 2, 2], tr], axis=-1)
    pivot = np.argmax(candidates, axis=-1)
    q = np.empty(C.shape[:-2] + (4,))
    # Each branch computes 4*q_pivot*q from sums and differences of elements of C.
    branches = [
        (1 + 2 * C[..., 0, 0] - tr, C[..., 0, 1] + C[..., 1, 0], C[..., 0, 2] + C[..., 2, 0],
         C[..., 2, 1] - C[..., 1, 2]),
        (C[..., 0, 1] + C[..., 1, 0], 1 + 2 * C[..., 1, 1] - tr, C[..., 1, 2] + C[..., 2, 1],
         C[..., 0, 2] - C[..., 2, 0]),
        (C[..., 0, 2] + C[..., 2, 0], C[..., 1, 2] + C[..., 2, 1], 1 + 2 * C[..., 2, 2] - tr,
         C[..., 1, 0] - C[..., 0, 1]),
        (C[..., 2, 1] - C[..., 1, 2], C[..., 0, 2] - C[..., 2, 0], C[..., 1, 0] - C[..., 0, 1],
         1 + tr),
    ]
    for k, branch in enumerate(branches):
        mask = pivot == k
        if np.any(mask):
            q[mask] = np.stack([b[mask] for b in branch], axis=-1)
    q = quat_normalize(q)
    return np.where(q[..., 3:4] < 0.0, -q, q)


def quat_multiply(p: ArrayLike, q: ArrayLike) -> Array:
    """
    Hamilton product ``p * q`` of quaternions ``[x, y, z, w]``.

    Composition follows the matrices: ``dcm_from_quat(quat_multiply(p, q)) ==
    dcm_from_quat(p) @ dcm_from_quat(q)``, so ``q_a_c = quat_multiply(q_b_c, q_a_b)``.
    """
    p = _as_array(p)
    q = _as_array(q)
    pv, pw = p[..., :3], p[..., 3:4]
    qv, qw = q[..., :3], q[..., 3:4]
    vec = pw * qv + qw * pv + np.cross(pv, qv)
    w = pw * qw - np.sum(pv * qv, axis=-1, keepdims=True)
    return np.concatenate([vec, w], axis=-1)


def quat_conjugate(q: ArrayLike) -> Array:
    """Conjugate ``[-x, -y, -z, w]``: the inverse rotation of a unit quaternion."""
    q = _as_array(q)
    return np.concatenate([-q[..., :3], q[..., 3:4]], axis=-1)


def quat_normalize(q: ArrayLike) -> Array:
    """Scale quaternions ``(..., 4)`` to unit norm."""
    q = _as_array(q)
    result: Array = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return result


def rotvec_from_dcm(C: ArrayLike) -> Array:
    """Rotation vector (rad, angle in ``[0, pi]``) of a direction cosine matrix."""
    return rotvec_from_quat(quat_from_dcm(C))


def orthonormalize(C: ArrayLike) -> Array:
    """
    Nearest rotation matrix in the Frobenius norm (polar decomposition by SVD).

    Parameters
    ----------
    C : (..., 3, 3) array close to a rotation

    Returns
    -------
    (..., 3, 3) array with ``R.T @ R = I`` and ``det R = +1``
    """
    C = _as_array(C)
    u, _, vt = np.linalg.svd(C)
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, 2] *= d[..., None]
    result: Array = u @ vt
    return result
