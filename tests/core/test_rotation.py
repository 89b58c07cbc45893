"""Tests for rins_core.rotation: closed forms, identities against scipy, round trips."""

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest
from scipy.spatial.transform import Rotation

from rins_core import rotation as rot

EPS = np.finfo(np.float64).eps
EX, EY, EZ = np.eye(3)


def _wrap(angle):
    """Wrap angles to (-pi, pi] so that differences of headings can be compared."""
    return np.pi - np.mod(np.pi - np.asarray(angle), 2.0 * np.pi)


def _random_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _unit_vectors(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _same_rotation_quat(q, expected, atol):
    """Compare quaternions up to the sign ambiguity q ~ -q."""
    q, expected = np.asarray(q), np.asarray(expected)
    d = np.minimum(
        np.abs(q - expected).max(axis=-1), np.abs(q + expected).max(axis=-1)
    )
    assert np.all(d <= atol), d.max()


# ---------------------------------------------------------------------------- skew / vee


def test_skew_is_the_cross_product_matrix():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(2, 200, 3))
    # Same two products per component; BLAS may fuse or reorder them: a few ulps of
    # |a||b| (<= ~25 for standard normal vectors).
    assert_allclose((rot.skew(a) @ b[..., None])[..., 0], np.cross(a, b), rtol=0, atol=2e-14)
    # Antisymmetric with an exactly zero diagonal: entries are copies and negations.
    S = rot.skew(a)
    assert_array_equal(np.swapaxes(S, -1, -2), -S)
    assert_array_equal(np.diagonal(S, axis1=-2, axis2=-1), 0.0)


def test_vee_inverts_skew():
    rng = np.random.default_rng(2)
    v = rng.normal(size=(100, 3))
    # Exact: 0.5 * (v - (-v)) = v in binary floating point.
    assert_array_equal(rot.vee(rot.skew(v)), v)
    # vee keeps the antisymmetric part only: a symmetric addition is ignored.
    M = rng.normal(size=(100, 3, 3))
    sym = M + np.swapaxes(M, -1, -2)
    # The symmetric part cancels to round-off of |sym| ~ 3: a few ulps.
    assert_allclose(rot.vee(rot.skew(v) + sym), v, rtol=0, atol=4e-15)


# ------------------------------------------------------------------------ axis rotations


def test_axis_rotations_closed_forms():
    rng = np.random.default_rng(3)
    a = rng.uniform(-np.pi, np.pi, size=50)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    # docs/design.md section 1, written out independently; the same cos and sin values, so exact.
    Rx = np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)
    Ry = np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)
    Rz = np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)
    assert_array_equal(rot.rx(a), Rx)
    assert_array_equal(rot.ry(a), Ry)
    assert_array_equal(rot.rz(a), Rz)


def test_axis_rotations_are_right_handed_active():
    # cos(fl(pi/2)) = 6.1e-17: the only error is that of the rounded quarter turn.
    tol = 2e-16
    q = np.pi / 2
    assert_allclose(rot.rz(q) @ EX, EY, rtol=0, atol=tol)
    assert_allclose(rot.rz(q) @ EY, -EX, rtol=0, atol=tol)
    assert_allclose(rot.rx(q) @ EY, EZ, rtol=0, atol=tol)
    assert_allclose(rot.rx(q) @ EZ, -EY, rtol=0, atol=tol)
    assert_allclose(rot.ry(q) @ EZ, EX, rtol=0, atol=tol)
    assert_allclose(rot.ry(q) @ EX, -EZ, rtol=0, atol=tol)


def test_axis_rotations_match_scipy_rotvec():
    rng = np.random.default_rng(4)
    a = rng.uniform(-np.pi, np.pi, size=50)
    for f, axis in [(rot.rx, EX), (rot.ry, EY), (rot.rz, EZ)]:
        expected = Rotation.from_rotvec(a[:, None] * axis).as_matrix()
        # scipy goes through a quaternion: a few ulps of O(1) entries.
        assert_allclose(f(a), expected, rtol=0, atol=2e-15)


def test_axis_rotations_compose_by_adding_angles():
    rng = np.random.default_rng(5)
    a, b = rng.uniform(-np.pi, np.pi, size=(2, 50))
    for f in (rot.rx, rot.ry, rot.rz):
        # Angle-addition identities evaluated in floating point: a few ulps.
        assert_allclose(f(a) @ f(b), f(a + b), rtol=0, atol=2e-15)


# -------------------------------------------------------------------------------- Euler


def test_dcm_from_euler_is_rz_rx_ry_and_scipy_intrinsic_zxy():
    rng = np.random.default_rng(6)
    psi = rng.uniform(-np.pi, np.pi, 200)
    theta = rng.uniform(-np.pi / 2, np.pi / 2, 200)
    gamma = rng.uniform(-np.pi, np.pi, 200)
    C = rot.dcm_from_euler(psi, theta, gamma)
    # Two 3x3 products of O(1) entries, possibly grouped differently: a few ulps.
    assert_allclose(C, rot.rz(psi) @ rot.rx(theta) @ rot.ry(gamma), rtol=0, atol=2e-15)
    angles = np.stack([psi, theta, gamma], -1)
    scipy_C = Rotation.from_euler('ZXY', angles).as_matrix()
    # scipy composes quaternions then converts: a few ulps of O(1) entries.
    assert_allclose(C, scipy_C, rtol=0, atol=4e-15)


def test_euler_trap_lowercase_is_extrinsic():
    rng = np.random.default_rng(7)
    angles = rng.uniform(-1.0, 1.0, size=(50, 3))
    C = rot.dcm_from_euler(*angles.T)
    wrong = Rotation.from_euler('zxy', angles).as_matrix()
    # Generic angles of ~0.5 rad: the two conventions differ by O(0.1) somewhere.
    assert np.all(np.abs(C - wrong).max(axis=(-1, -2)) > 1e-3)
    # Lowercase (extrinsic) 'zxy' applies the elementary rotations in the reverse order.
    psi, theta, gamma = angles.T
    # Same round-off budget as the intrinsic comparison above.
    assert_allclose(wrong, rot.ry(gamma) @ rot.rx(theta) @ rot.rz(psi), rtol=0, atol=4e-15)


def test_heading_convention():
    # Components that should vanish are products with cos(fl(pi/2)) ~ 6e-17.
    tol = 2e-16
    forward_b, right_b = EY, EX
    # Heading 0: the forward axis points North.
    assert_allclose(rot.dcm_from_euler(0.0, 0.0, 0.0) @ forward_b, EY, rtol=0, atol=tol)
    # Heading +90 deg, counter-clockwise seen from above: forward points West, right North.
    C = rot.dcm_from_euler(np.pi / 2, 0.0, 0.0)
    assert_allclose(C @ forward_b, -EX, rtol=0, atol=tol)
    assert_allclose(C @ right_b, EY, rtol=0, atol=tol)
    # Heading -90 deg: forward points East.
    assert_allclose(rot.dcm_from_euler(-np.pi / 2, 0.0, 0.0) @ forward_b, EX, rtol=0, atol=tol)


def test_pitch_and_roll_signs():
    t = 0.3
    # Right-handed about body x (right): positive pitch raises the nose.
    # One sin/cos each: 1 ulp.
    assert_allclose(
        rot.dcm_from_euler(0.0, t, 0.0) @ EY, [0.0, np.cos(t), np.sin(t)], rtol=0, atol=EPS
    )
    # Right-handed about body y (forward): positive roll lowers the right wing.
    assert_allclose(
        rot.dcm_from_euler(0.0, 0.0, t) @ EX, [np.cos(t), 0.0, -np.sin(t)], rtol=0, atol=EPS
    )
    # Roll is about the body y axis after pitching: the forward axis stays put.
    C = rot.dcm_from_euler(0.4, t, 0.7)
    # A few ulps from two products of O(1) entries.
    assert_allclose(C @ EY, rot.dcm_from_euler(0.4, t, 0.0) @ EY, rtol=0, atol=2e-15)


def test_euler_round_trip():
    rng = np.random.default_rng(8)
    n = 2000
    psi = rng.uniform(-np.pi, np.pi, n)
    theta = rng.uniform(-1.5, 1.5, n)
    gamma = rng.uniform(-np.pi, np.pi, n)
    h, p, r = rot.euler_from_dcm(rot.dcm_from_euler(psi, theta, gamma))
    # Angles are recovered to a few ulps / cos(pitch); cos(1.5) = 0.07 gives ~1e-14.
    tol = 4e-14
    assert_allclose(_wrap(h - psi), 0.0, rtol=0, atol=tol)
    assert_allclose(p, theta, rtol=0, atol=tol)
    assert_allclose(_wrap(r - gamma), 0.0, rtol=0, atol=tol)
    # Documented ranges.
    assert np.all(np.abs(p) <= np.pi / 2)
    assert np.all((h > -np.pi - EPS) & (h <= np.pi)) and np.all(np.abs(r) <= np.pi)


def test_euler_round_trip_of_generic_matrices():
    rng = np.random.default_rng(9)
    C = Rotation.from_quat(_random_quats(rng, 2000)).as_matrix()
    # The matrix rebuilt from the angles equals the input to a few ulps of O(1) entries.
    assert_allclose(rot.dcm_from_euler(*rot.euler_from_dcm(C)), C, rtol=0, atol=4e-15)


@pytest.mark.parametrize('sign', [1.0, -1.0])
@pytest.mark.parametrize('offset', [1e-4, 1e-6, 1e-8, 1e-10, 0.0])
def test_euler_near_and_at_gimbal_lock_rebuilds_the_matrix(sign, offset):
    rng = np.random.default_rng(10)
    n = 200
    psi = rng.uniform(-np.pi, np.pi, n)
    gamma = rng.uniform(-np.pi, np.pi, n)
    theta = np.full(n, sign * (np.pi / 2 - offset))
    # Built by scipy, so the input carries its own independent round-off.
    C = Rotation.from_euler('ZXY', np.stack([psi, theta, gamma], -1)).as_matrix()
    # Heading and roll are ill-conditioned here, the matrix is not: compare matrices,
    # to a few ulps of O(1) entries (pitch from arcsin was off by up to 3e-8 here).
    assert_allclose(rot.dcm_from_euler(*rot.euler_from_dcm(C)), C, rtol=0, atol=4e-15)


def test_euler_at_gimbal_lock_returns_zero_roll_and_the_combined_heading():
    rng = np.random.default_rng(11)
    psi, gamma = rng.uniform(-np.pi, np.pi, size=(2, 100))
    for sign in (1.0, -1.0):
        C = rot.dcm_from_euler(psi, sign * np.pi / 2, gamma)
        h, p, r = rot.euler_from_dcm(C)
        assert_array_equal(r, 0.0)
        # Only heading + sign * roll is defined at pitch = sign * pi/2; a few ulps.
        assert_allclose(_wrap(h - (psi + sign * gamma)), 0.0, rtol=0, atol=4e-15)
        # fl(pi/2) is recovered to 1 ulp.
        assert_allclose(p, sign * np.pi / 2, rtol=0, atol=2 * EPS)
        # Different angles, same matrix: a few ulps.
        assert_allclose(rot.dcm_from_euler(h, p, r), C, rtol=0, atol=4e-15)


# --------------------------------------------------------------------------- quaternions


def test_quaternion_order_matches_scipy():
    rng = np.random.default_rng(12)
    q = _random_quats(rng, 500)
    # Both evaluate the same quadratic form of unit q: a few ulps of O(1) entries.
    assert_allclose(rot.dcm_from_quat(q), Rotation.from_quat(q).as_matrix(), rtol=0, atol=2e-15)
    C = Rotation.from_quat(q).as_matrix()
    expected = Rotation.from_matrix(C).as_quat(canonical=True)
    q_ours = rot.quat_from_dcm(C)
    # Same pivoted algorithm family, both w >= 0: a few ulps.
    assert_allclose(q_ours, expected, rtol=0, atol=2e-15)
    assert np.all(q_ours[..., 3] >= 0.0)
    # Identity is [0, 0, 0, 1] (scalar last); exact for the identity matrix.
    assert_array_equal(rot.quat_from_dcm(np.eye(3)), [0.0, 0.0, 0.0, 1.0])
    # A quarter turn about z: [0, 0, sin(pi/4), cos(pi/4)], to 1 ulp of each entry.
    assert_allclose(
        rot.quat_from_dcm(rot.rz(np.pi / 2)), [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=2 * EPS
    )


def test_quaternion_agrees_with_euler_convention():
    rng = np.random.default_rng(13)
    angles = rng.uniform(-1.5, 1.5, size=(100, 3))
    q = rot.quat_from_dcm(rot.dcm_from_euler(*angles.T))
    # q_b_n from C_b_n is scipy's intrinsic 'ZXY' quaternion; a few ulps.
    _same_rotation_quat(q, Rotation.from_euler('ZXY', angles).as_quat(), atol=4e-15)


def test_dcm_from_quat_normalises_its_input():
    rng = np.random.default_rng(14)
    q = _random_quats(rng, 100)
    scale = rng.uniform(0.5, 2.0, size=(100, 1))
    # Normalising a scaled quaternion costs an ulp or two per component.
    assert_allclose(rot.dcm_from_quat(scale * q), rot.dcm_from_quat(q), rtol=0, atol=2e-15)
    # Unit norm to 1 ulp after quat_normalize.
    assert_allclose(np.linalg.norm(rot.quat_normalize(scale * q), axis=-1), 1.0, atol=2 * EPS)


def test_quat_multiply_composes_like_matrices():
    rng = np.random.default_rng(15)
    p, q = _random_quats(rng, 500), _random_quats(rng, 500)
    pq = rot.quat_multiply(p, q)
    # One extra product of O(1) numbers on each side: a few ulps.
    assert_allclose(
        rot.dcm_from_quat(pq), rot.dcm_from_quat(p) @ rot.dcm_from_quat(q), rtol=0, atol=4e-15
    )
    # The product of unit quaternions is a unit quaternion (round-off of 16 products).
    assert_allclose(np.linalg.norm(pq, axis=-1), 1.0, rtol=0, atol=4 * EPS)
    # scipy's composition r_p * r_q, up to the sign of the quaternion; a few ulps.
    _same_rotation_quat(pq, (Rotation.from_quat(p) * Rotation.from_quat(q)).as_quat(), 4e-15)
    # The identity [0, 0, 0, 1] is neutral; exact (multiplications by 0 and 1 only).
    identity = np.array([0.0, 0.0, 0.0, 1.0])
    assert_array_equal(rot.quat_multiply(identity, q), q)
    assert_array_equal(rot.quat_multiply(q, identity), q)
    # Order matters: rotations about different axes do not commute.
    qx = rot.quat_from_rotvec([0.5, 0.0, 0.0])
    qy = rot.quat_from_rotvec([0.0, 0.5, 0.0])
    assert np.abs(rot.quat_multiply(qx, qy) - rot.quat_multiply(qy, qx)).max() > 0.1


def test_quat_conjugate_inverts():
    rng = np.random.default_rng(16)
    q = _random_quats(rng, 500)
    qc = rot.quat_conjugate(q)
    identity = np.broadcast_to([0.0, 0.0, 0.0, 1.0], q.shape)
    # Sums of four products of O(1) numbers: a few ulps.
    assert_allclose(rot.quat_multiply(q, qc), identity, rtol=0, atol=4 * EPS)
    assert_allclose(rot.quat_multiply(qc, q), identity, rtol=0, atol=4 * EPS)
    # Exact: the matrix of the conjugate is computed from negated entries, sign by sign.
    assert_array_equal(rot.dcm_from_quat(qc), np.swapaxes(rot.dcm_from_quat(q), -1, -2))


@pytest.mark.parametrize('axis_index', [0, 1, 2])
@pytest.mark.parametrize('delta', [0.0, 1e-12, 1e-8, 1e-4])
def test_quat_from_dcm_near_half_turns(axis_index, delta):
    # Angles pi - delta about (mostly) one axis: the pivot is that axis' component.
    rng = np.random.default_rng(17)
    axes = np.eye(3)[axis_index] + 0.2 * _unit_vectors(rng, 50)
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    angle = np.pi - delta
    expected = np.concatenate([axes * np.sin(angle / 2), np.full((50, 1), np.cos(angle / 2))], -1)
    C = Rotation.from_quat(expected).as_matrix()
    q = rot.quat_from_dcm(C)
    # The pivot keeps every component accurate to a few ulps, even w ~ delta/2 (the trace
    # alone would give w = sqrt(1 + tr) / 2 with an absolute error of ~1e-8).
    _same_rotation_quat(q, expected, atol=4e-15)
    if delta > 0.0:
        # w = sin(delta/2) is resolved (>= 5e-13 >> round-off), so the sign is determined.
        assert_allclose(q, expected, rtol=0, atol=4e-15)
    assert_allclose(rot.dcm_from_quat(q), C, rtol=0, atol=4e-15)


def test_quat_from_dcm_exercises_all_four_pivots_in_one_call():
    # Pivot x, y, z (half turns about x, y, z) and w (a small rotation), mixed in one batch
    # so that the per-branch masks are exercised together.
    rotvecs = np.array([
        [np.pi, 0.0, 0.0],
        [0.0, np.pi - 1e-9, 0.0],
        [0.0, 0.0, -(np.pi - 1e-6)],
        [0.1, -0.2, 0.3],
        [3.0, 0.1, 0.0],
        [0.0, 0.05, 3.1],
    ])
    C = Rotation.from_rotvec(rotvecs).as_matrix()
    q = rot.quat_from_dcm(C)
    expected = Rotation.from_rotvec(rotvecs).as_quat(canonical=True)
    # A few ulps, as for single rotations (the first case is ambiguous in sign).
    _same_rotation_quat(q, expected, atol=4e-15)
    for k in range(len(C)):
        # The batch is computed exactly as one by one.
        assert_array_equal(q[k], rot.quat_from_dcm(C[k]))
    # The first four cases land on pivots x, y, z and w respectively.
    diag = np.stack([C[:, 0, 0], C[:, 1, 1], C[:, 2, 2], np.trace(C, axis1=1, axis2=2)], -1)
    assert_array_equal(np.argmax(diag[:4], axis=-1), [0, 1, 2, 3])


# ----------------------------------------------------------------------- rotation vectors


def test_dcm_from_rotvec_matches_scipy():
    rng = np.random.default_rng(18)
    axes = _unit_vectors(rng, 700)
    angles = np.concatenate([
        rng.uniform(0.0, np.pi, 400),
        np.full(100, 1e-9),  # series branch
        rng.uniform(0.9e-4, 1.1e-4, 100),  # either side of the branch switch at 1e-4
        np.pi - rng.uniform(0.0, 1e-6, 100),  # near a half turn
    ])
    r = axes * angles[:, None]
    # Rodrigues and scipy's quaternion route differ by a few ulps of O(1) entries.
    expected = Rotation.from_rotvec(r).as_matrix()
    assert_allclose(rot.dcm_from_rotvec(r), expected, rtol=0, atol=4e-15)
    # Zero rotation is exactly the identity.
    assert_array_equal(rot.dcm_from_rotvec(np.zeros(3)), np.eye(3))


def test_small_rotvec_dcm_is_first_order_exact():
    # For |r| = 1e-9 the matrix is I + [r x] to well below round-off (the next term is
    # |r|^2 / 2 = 5e-19); off-diagonal entries keep full relative precision.
    r = np.array([3e-10, -4e-10, 1.2e-9])
    C = rot.dcm_from_rotvec(r)
    off = C - np.eye(3)
    # Relative precision of the tiny off-diagonal entries: a few ulps of |r|.
    assert_allclose(rot.vee(off), r, rtol=0, atol=4 * EPS * 1.3e-9)


@pytest.mark.parametrize('angle', [3e-5, 9.9e-5])
def test_dcm_from_rotvec_series_coefficients(angle):
    # Below 1e-4 rad Rodrigues' a = sin(x)/x and b = (1 - cos x)/x^2 come from series. The
    # off-diagonal entries are ~x and carry ulp(x) ~ 1e-20, so their antisymmetric part
    # a r and their symmetric part b r_i r_j (~x^2/2) are both resolved, and a slip in the
    # series (~x^2/24 relative in b) would show as ~x^4/24 = 4e-18.
    rng = np.random.default_rng(26)
    r = _unit_vectors(rng, 50) * angle
    C = rot.dcm_from_rotvec(r)
    x = np.linalg.norm(r, axis=-1)
    a = (np.sin(x) / x)[:, None]
    b = (2.0 * np.sin(x / 2) ** 2 / x**2)[:, None, None]
    # A few ulps of the off-diagonal entries, which are ~x.
    tol = 8 * EPS * angle
    assert_allclose(rot.vee(C), a * r, rtol=0, atol=tol)
    sym = 0.5 * (C + np.swapaxes(C, -1, -2))
    off = ~np.eye(3, dtype=bool)
    assert_allclose(sym[:, off], (b * r[:, :, None] * r[:, None, :])[:, off], rtol=0, atol=tol)


@pytest.mark.parametrize(
    'angle', [1e-12, 1e-9, 1e-6, 9.9e-5, 1.01e-4, 0.3, 2.0, np.pi - 1e-6, np.pi - 1e-9]
)
def test_rotvec_quat_round_trips(angle):
    rng = np.random.default_rng(19)
    r = _unit_vectors(rng, 100) * angle
    q = rot.quat_from_rotvec(r)
    # quat_from_rotvec against scipy, up to sign; a few ulps of O(1) components.
    _same_rotation_quat(q, Rotation.from_rotvec(r).as_quat(), atol=2e-15)
    # w >= 0 for angles <= pi, so the round trip is unambiguous; relative to the angle,
    # a few ulps (a wrong small-angle series shows up here as ~1e-9 at 1e-4 rad).
    assert_allclose(rot.rotvec_from_quat(q), r, rtol=0, atol=8 * EPS * angle)
    # Unit norm to an ulp or two.
    assert_allclose(np.linalg.norm(q, axis=-1), 1.0, rtol=0, atol=2 * EPS)


@pytest.mark.parametrize(
    'angle', [1e-12, 1e-9, 1e-6, 9.9e-5, 1.01e-4, 0.3, 2.0, np.pi - 1e-6, np.pi - 1e-9]
)
def test_rotvec_dcm_round_trips(angle):
    rng = np.random.default_rng(20)
    r = _unit_vectors(rng, 100) * angle
    C = rot.dcm_from_rotvec(r)
    # Small angles: the off-diagonal entries carry r with full relative precision, so a few
    # ulps of the angle; near pi the angle comes from w ~ delta/2 with an absolute error of
    # a few ulps of O(1) entries.
    tol = 8 * EPS * angle if angle < 1.0 else 8 * EPS
    assert_allclose(rot.rotvec_from_dcm(C), r, rtol=0, atol=tol)
    # Through the quaternion as well: dcm -> quat -> dcm, a few ulps of O(1) entries.
    assert_allclose(rot.dcm_from_quat(rot.quat_from_dcm(C)), C, rtol=0, atol=4e-15)


def test_rotvec_from_quat_picks_the_short_way():
    rng = np.random.default_rng(21)
    r = _unit_vectors(rng, 100) * rng.uniform(0.0, np.pi, (100, 1))
    q = rot.quat_from_rotvec(r)
    # q and -q are the same rotation; both give the angle in [0, pi]. A few ulps of pi.
    assert_allclose(rot.rotvec_from_quat(-q), r, rtol=0, atol=8 * EPS * np.pi)
    # The series branch also takes w < 0 (a tiny rotation written as -q).
    tiny = np.array([1e-9, -2e-9, 0.5e-9])
    # A few ulps of |tiny|.
    assert_allclose(
        rot.rotvec_from_quat(-rot.quat_from_rotvec(tiny)), tiny, rtol=0, atol=8 * EPS * 2.3e-9
    )


def test_rotvec_from_quat_is_continuous_across_the_series_switch():
    # The series is used for |q_v| < 5e-5 (angle < 1e-4): on both sides of the switch the
    # factor angle / |q_v| must agree with 2 asin(s) / s to round-off.
    axis = np.array([2.0, -1.0, 2.0]) / 3.0
    s = np.array([4.99999e-5, 5.00001e-5, 1e-7, 1e-3])
    q = np.concatenate([axis * s[:, None], np.sqrt(1.0 - s * s)[:, None]], axis=-1)
    expected = axis * (2.0 * np.arcsin(s))[:, None]
    err = np.abs(rot.rotvec_from_quat(q) - expected).max(axis=-1) / (2.0 * s)
    # arcsin and arctan2 routes agree to a few ulps of the angle (a sign slip in the series
    # gives 2 s^2 / 3 = 1.7e-9 at the switch).
    assert np.all(err < 8 * EPS), err


# ------------------------------------------------------------------------ orthonormalize


def test_orthonormalize_projects_onto_rotations():
    rng = np.random.default_rng(22)
    R0 = Rotation.from_quat(_random_quats(rng, 200)).as_matrix()
    C = R0 + 1e-6 * rng.normal(size=R0.shape)
    R = rot.orthonormalize(C)
    eye = np.broadcast_to(np.eye(3), R.shape)
    # Orthonormal and proper to a few ulps (SVD factors are orthonormal to round-off;
    # 3e-15 is the largest seen over 20000 cases).
    assert_allclose(np.swapaxes(R, -1, -2) @ R, eye, rtol=0, atol=8e-15)
    assert_allclose(np.linalg.det(R), 1.0, rtol=0, atol=8e-15)
    # Polar factor: C = R S with S symmetric, to the LAPACK SVD backward error p(n) eps |C|
    # (largest seen 1.3e-14 over 20000 cases); a wrong factor is off by ~1e-6 or more.
    S = np.swapaxes(R, -1, -2) @ C
    assert_allclose(S, np.swapaxes(S, -1, -2), rtol=0, atol=3e-14)
    # The correction has the size of the perturbation (1e-6 per entry, ~3 sigma).
    assert np.abs(R - R0).max() < 1e-5


def test_orthonormalize_leaves_rotations_unchanged():
    rng = np.random.default_rng(23)
    R = Rotation.from_quat(_random_quats(rng, 200)).as_matrix()
    # An SVD round trip of an exact rotation: a few ulps of O(1) entries.
    assert_allclose(rot.orthonormalize(R), R, rtol=0, atol=4e-15)


def test_orthonormalize_never_returns_a_reflection():
    rng = np.random.default_rng(24)
    R = Rotation.from_quat(_random_quats(rng, 50)).as_matrix()
    reflected = R @ np.diag([1.0, 1.0, -1.0]) + 1e-3 * rng.normal(size=R.shape)
    out = rot.orthonormalize(reflected)
    # det +1 to a few ulps, orthonormal to a few ulps.
    assert_allclose(np.linalg.det(out), 1.0, rtol=0, atol=4e-15)
    assert_allclose(
        np.swapaxes(out, -1, -2) @ out, np.broadcast_to(np.eye(3), out.shape), rtol=0, atol=4e-15
    )


# ------------------------------------------------------------------------- vectorisation


def _rotvec_batch(rng, shape):
    """Rotation vectors mixing the series branch, ordinary angles and near half turns."""
    axes = rng.normal(size=shape + (3,))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    angles = rng.choice([1e-9, 5e-5, 0.7, 2.5, np.pi - 1e-7], size=shape)
    return axes * angles[..., None]


def _dcm_batch(rng, shape):
    """Rotation matrices covering all quat_from_dcm pivots and the gimbal lock."""
    C = Rotation.from_rotvec(_rotvec_batch(rng, shape).reshape(-1, 3)).as_matrix()
    C = C.reshape(shape + (3, 3))
    flat = C.reshape(-1, 3, 3)
    flat[0] = rot.dcm_from_euler(0.3, np.pi / 2, -0.4)
    flat[-1] = rot.dcm_from_euler(-1.0, -np.pi / 2, 2.0)
    return C


def _quat_batch(rng, shape):
    q = rng.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _near_rotation_batch(rng, shape):
    return _dcm_batch(rng, shape) + 1e-3 * rng.normal(size=shape + (3, 3))


def _angle_batch(rng, shape):
    return rng.uniform(-np.pi, np.pi, size=shape)


CASES = {
    'skew': (rot.skew, [lambda g, s: g.normal(size=s + (3,))]),
    'vee': (rot.vee, [lambda g, s: g.normal(size=s + (3, 3))]),
    'rx': (rot.rx, [_angle_batch]),
    'ry': (rot.ry, [_angle_batch]),
    'rz': (rot.rz, [_angle_batch]),
    'dcm_from_euler': (rot.dcm_from_euler, [_angle_batch, _angle_batch, _angle_batch]),
    'euler_from_dcm': (rot.euler_from_dcm, [_dcm_batch]),
    'dcm_from_rotvec': (rot.dcm_from_rotvec, [_rotvec_batch]),
    'quat_from_rotvec': (rot.quat_from_rotvec, [_rotvec_batch]),
    'rotvec_from_quat': (rot.rotvec_from_quat, [_quat_batch]),
    'dcm_from_quat': (rot.dcm_from_quat, [_quat_batch]),
    'quat_from_dcm': (rot.quat_from_dcm, [_dcm_batch]),
    'rotvec_from_dcm': (rot.rotvec_from_dcm, [_dcm_batch]),
    'quat_multiply': (rot.quat_multiply, [_quat_batch, _quat_batch]),
    'quat_conjugate': (rot.quat_conjugate, [_quat_batch]),
    'quat_normalize': (rot.quat_normalize, [_quat_batch]),
    'orthonormalize': (rot.orthonormalize, [_near_rotation_batch]),
}


@pytest.mark.parametrize('shape', [(7,), (4, 5)])
@pytest.mark.parametrize('name', sorted(CASES))
def test_vectorised_equals_loop(name, shape):
    func, makers = CASES[name]
    rng = np.random.default_rng(25)
    args = [make(rng, shape) for make in makers]
    batched = func(*args)
    batched = batched if isinstance(batched, tuple) else (batched,)
    for idx in np.ndindex(*shape):
        single = func(*[a[idx] for a in args])
        single = single if isinstance(single, tuple) else (single,)
        for b, s in zip(batched, single, strict=True):
            assert b[idx].shape == np.shape(s)
            # Batched kernels (SIMD transcendental functions, stacked matmul, batched SVD)
            # may round differently from the single call: a few ulps of O(1) values.
            assert_allclose(b[idx], s, rtol=0, atol=4e-15)
