"""Tests for rins_core.compensation: vehicle attitude and rate from the IMU's and the gimbals'."""

import copy
import itertools
import math

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal
import pytest

from rins_core import compensation, rotation, schedule, turntable
from rins_core.units import DEG

EPS = np.finfo(np.float64).eps
# Products of a few 3x3 rotations: each element rounds a handful of times.
MATRIX_TOL = 8 * EPS


@pytest.mark.parametrize('mounting', ['traditional', 'body_diagonal'])
def test_vehicle_attitude_inverts_the_chain(mounting):
    rng = np.random.default_rng(3)
    n = 50
    heading = rng.uniform(-np.pi, np.pi, n)
    pitch = rng.uniform(-0.5, 0.5, n)
    roll = rng.uniform(-0.5, 0.5, n)
    alpha = rng.uniform(-2 * np.pi, 2 * np.pi, n)
    beta = rng.uniform(-2 * np.pi, 2 * np.pi, n)
    C_m_p = turntable.mounting_matrix(mounting)
    C_b_n = rotation.dcm_from_euler(heading, pitch, roll)
    C_m_n = C_b_n @ turntable.C_p_b(alpha, beta) @ C_m_p
    assert_allclose(compensation.vehicle_attitude(C_m_n, alpha, beta, C_m_p), C_b_n,
                    rtol=0, atol=MATRIX_TOL)
    h, p, r = compensation.vehicle_euler(C_m_n, alpha, beta, C_m_p)
    # Angles from elements accurate to 8 eps, away from the pitch singularity (|p| < 0.5).
    assert_allclose(h, heading, rtol=0, atol=20 * EPS)
    assert_allclose(p, pitch, rtol=0, atol=20 * EPS)
    assert_allclose(r, roll, rtol=0, atol=20 * EPS)
    # Scalar inputs give a single matrix.
    one = compensation.vehicle_attitude(C_m_n[0], float(alpha[0]), float(beta[0]), C_m_p)
    assert one.shape == (3, 3)


def test_vehicle_attitude_during_step_two():
    # The design's check: during zha16 step 2 (alpha = 180 deg, beta = w t), with traditional
    # mounting C_m_b = [[-1,0,0],[0,-cos,sin],[0,sin,cos]]; a level vehicle heading North
    # then has C_m_n = C_m_b, and the compensation returns the identity.
    wt = 0.3
    C_m_b = np.array([[-1.0, 0.0, 0.0], [0.0, -math.cos(wt), math.sin(wt)],
                      [0.0, math.sin(wt), math.cos(wt)]])
    C_b_n = compensation.vehicle_attitude(C_m_b, math.pi, wt, np.eye(3))
    assert_allclose(C_b_n, np.eye(3), rtol=0, atol=MATRIX_TOL)


def _zha16(acceleration_deg_per_s2=None):
    doc = copy.deepcopy(schedule.BUILTIN_SCHEMES['zha16'])
    if acceleration_deg_per_s2 is not None:
        doc['defaults']['acceleration_deg_per_s2'] = acceleration_deg_per_s2
    return turntable.Turntable(schedule.scheme_from_mapping(doc))


def _ticks(tt: turntable.Turntable, k0: int, k1: int, rate_hz: float):
    """Joint states at the ticks t_k0 .. t_k1: the inputs for samples k0+1 .. k1."""
    state = tt.state(np.arange(k0, k1 + 1) / rate_hz)
    return state.beta[:-1], np.stack([state.alpha_rate, state.beta_rate], axis=1)


N_SAMPLES = 200_000


@pytest.mark.parametrize('mount', ['traditional', 'body_diagonal'])
def test_rate_steps_of_zha16_at_ticks(mount):
    tt = _zha16()
    C_m_p = turntable.mounting_matrix(mount)
    changes = compensation.GimbalRateSteps(C_m_p, 100.0).changes(*_ticks(tt, 0, N_SAMPLES,
                                                                         100.0))
    # Every 30 s a gimbal starts or stops (turn 30 s, rest 30 s): the sample whose interval
    # starts at t = 30, 60, ... s, i.e. k = 3000 j + 1 (the very first sample has no
    # previous interval; the navigator integrates it without corrections anyway).
    steps = np.nonzero(np.any(changes != 0.0, axis=1))[0]
    assert_array_equal(steps + 1, np.arange(3000, N_SAMPLES, 3000) + 1)
    # Each is the step of the gimbal's increment in m, 6 deg/s for 10 ms, about the axis
    # that starts or stops: at t = 60 s the inner gimbal (p's x axis) starts at +6 deg/s
    # (zha16 step 2), at 90 s it stops; at 180 s the outer (b's z, seen through the inner
    # gimbal, back at 0 deg after step 3) starts at -6 deg/s (step 4).
    step = 6.0 * DEG * 0.01
    inner_axis_m = C_m_p.T @ [1.0, 0.0, 0.0]
    assert_allclose(changes[6000], step * inner_axis_m, rtol=0, atol=1e-17)
    assert_allclose(changes[9000], -step * inner_axis_m, rtol=0, atol=1e-17)
    beta = float(tt.state(180.0).beta)
    assert abs(math.remainder(beta, 2.0 * np.pi)) < 1e-12
    outer_axis_m = C_m_p.T @ rotation.rx(beta).T @ [0.0, 0.0, 1.0]
    assert_allclose(changes[18000], -step * outer_axis_m, rtol=0, atol=1e-16)
    assert_allclose(np.linalg.norm(changes[steps], axis=1), step, rtol=1e-14)
    # Chunked calls, of any size, give the same changes.
    detector = compensation.GimbalRateSteps(C_m_p, 100.0)
    parts = [detector.changes(*_ticks(tt, k0, min(k0 + size, N_SAMPLES), 100.0))
             for k0, size in _chunks([1, 2, 7777, 1, 3000, 50_000])]
    assert_array_equal(np.concatenate(parts), changes)


def _chunks(sizes):
    k0, i = 0, 0
    while k0 < N_SAMPLES:
        yield k0, sizes[i % len(sizes)]
        k0 += sizes[i % len(sizes)]
        i += 1


def _rate_steps_oracle(beta, rates, C_m_p, dt, threshold):
    """GimbalRateSteps of one call from the start of a run, in plain numpy array algebra."""
    seq = np.concatenate([rates[:1], rates[:1], rates])
    change = np.diff(seq, axis=0)
    moved = np.any(np.abs(change) > threshold, axis=1)
    n = beta.shape[0]
    steps = np.nonzero(moved[1:n + 1] & ~moved[:n] & ~moved[2:n + 2])[0]
    jump = change[1:n + 1][steps]
    changes = np.zeros((n, 3))
    changes[steps] = turntable.w_bp_p(beta[steps], jump[:, 0], jump[:, 1]) @ C_m_p * dt
    return changes


def test_rate_steps_are_the_oracle_bit_for_bit_in_any_chunks():
    # Rates that jump at random ticks, alone or at neighbouring ticks (not steps), by
    # amounts around the threshold, either gimbal or both; chunks of 1 to 5000 samples.
    rng = np.random.default_rng(5)
    n = 20_000
    jumps = rng.choice([0.0, 0.0, 0.0, 1.0], size=(n + 1, 2)) * rng.uniform(-0.01, 0.01,
                                                                            (n + 1, 2))
    rates = np.cumsum(jumps, axis=0)
    beta = rng.uniform(-np.pi, np.pi, n)
    C_m_p = turntable.mounting_matrix('body_diagonal')
    threshold = compensation.RATE_STEP_THRESHOLD
    expected = _rate_steps_oracle(beta, rates, C_m_p, 0.01, threshold)
    assert 100 < np.count_nonzero(np.any(expected != 0.0, axis=1)) < n // 4
    detector = compensation.GimbalRateSteps(C_m_p, 100.0)
    parts, k0 = [], 0
    for size in itertools.cycle([1, 2, 3, 5000, 1, 777]):
        k1 = min(k0 + size, n)
        parts.append(detector.changes(beta[k0:k1], rates[k0:k1 + 1]))
        k0 = k1
        if k0 == n:
            break
    assert_array_equal(np.concatenate(parts), expected)


@pytest.mark.parametrize('acceleration', [6.0, 60.0, 300.0])
def test_finite_accelerations_are_not_steps(acceleration):
    # 6 deg/s^2 changes a rate by 0.06 deg/s per 10 ms sample, below the 0.1 deg/s
    # threshold; 60 and 300 deg/s^2 exceed it, but at two or more consecutive ticks, which
    # a step (the rate holding on either side) does not.
    tt = _zha16(acceleration)
    changes = compensation.GimbalRateSteps(np.eye(3), 100.0).changes(*_ticks(tt, 0, N_SAMPLES,
                                                                               100.0))
    assert not np.any(changes)
    empty = compensation.GimbalRateSteps(np.eye(3), 100.0).changes(np.zeros(0),
                                                                   np.zeros((1, 2)))
    assert empty.shape == (0, 3)
    with pytest.raises(ValueError, match='tick_rates has 3 rows for 3 samples'):
        compensation.GimbalRateSteps(np.eye(3), 100.0).changes(np.zeros(3), np.zeros((3, 2)))


def test_vehicle_rate_b_inverts_the_rate_chain():
    # w_im_m = C_n_m w_in_n + C_b_m (w_nb_b + C_p_b w_bp_p): the IMU on the inner gimbal
    # turns with the vehicle and the gimbals; vehicle_rate_b undoes it.
    rng = np.random.default_rng(21)
    n = 30
    alpha, beta = rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)
    alpha_rate, beta_rate = rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n)
    w_nb_b = rng.uniform(-0.05, 0.05, (n, 3))
    w_in_n = rng.uniform(-1e-4, 1e-4, (n, 3))
    C_m_p = turntable.mounting_matrix('body_diagonal')
    C_b_n = rotation.dcm_from_euler(rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.2, 0.2, n),
                                    rng.uniform(-0.2, 0.2, n))
    C_p_b = turntable.C_p_b(alpha, beta)
    C_m_b = C_p_b @ C_m_p
    C_m_n = C_b_n @ C_m_b
    w_bp_b = np.einsum('kij,kj->ki', C_p_b, turntable.w_bp_p(beta, alpha_rate, beta_rate))
    w_im_m = (np.einsum('kji,kj->ki', C_m_n, w_in_n)
              + np.einsum('kji,kj->ki', C_m_b, w_nb_b + w_bp_b))
    recovered = compensation.vehicle_rate_b(w_im_m, C_m_n, w_in_n, alpha, beta, alpha_rate,
                                            beta_rate, C_m_p)
    # Rates up to 0.2 rad/s through a few 3x3 products: round-off of 0.2 * 8 eps.
    assert_allclose(recovered, w_nb_b, rtol=0, atol=0.2 * MATRIX_TOL)
