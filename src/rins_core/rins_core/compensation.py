"""
Rotation compensation: the vehicle's attitude and rate from the IMU's and the gimbals'.

The navigator integrates the IMU's attitude ``C_m_n``; the vehicle's attitude follows from
the encoder angles and the mounting (docs/design.md section 4):
``C_b_n = C_m_n @ C_m_b.T`` with ``C_m_b = C_p_b(alpha, beta) @ C_m_p``. The ideal gimbal
axes are used: the navigator knows the encoder angles, not the axis tilt. The ROS frame
conventions are in :mod:`rins_core.rep103`.

References
----------
Wei, Zha & Chang 2022, Meas. Sci. Technol. 33 095105: the vehicle attitude of a dual-axis
RINS from the IMU attitude and the gimbal angles.
"""

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._jit import jit
from rins_core.params import ConfigError
from rins_core.rotation import euler_from_dcm
from rins_core.strapdown import NavState
from rins_core.trajectory import Scenario
from rins_core.turntable import C_p_b, w_bp_p

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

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
    The true navigation state at ``t``: the navigator starts from it (docs/design.md section 4).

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
    Vehicle heading, pitch and roll (rad) in the design's convention, from the IMU attitude.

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
        self._earlier = np.concatenate([earlier, rates[-3:]])[-3:-1].copy()
        rates = np.ascontiguousarray(rates)
        steps = np.empty(n, dtype=np.int64)
        jump = np.empty((n, 2))
        found = _rate_steps(np.ascontiguousarray(earlier), rates, self.threshold, steps, jump)
        steps, jump = steps[:found], jump[:found]
        # C_m_p^T w_bp_p dt, row by row: the step of the gimbal's increment in m.
        changes[steps] = w_bp_p(beta[steps], jump[:, 0], jump[:, 1]) @ self.C_m_p * self.dt
        return changes


@jit
def _rate_steps(earlier: Array, rates: Array, threshold: float, steps: IntArray, jump: Array
                ) -> int:
    """
    The samples whose interval starts at a rate step, and the jumps: :class:`GimbalRateSteps`.

    ``seq`` is ``earlier`` (the two ticks before) then ``rates``: ``seq[i + 2]`` is the
    rate of sample ``i``'s interval, ``change[j] = seq[j + 1] - seq[j]``, and sample ``i``
    is a step when ``change[i + 1]`` moved (either gimbal beyond ``threshold``) but neither
    ``change[i]`` nor ``change[i + 2]`` did. Writes the steps' indices and their
    ``change[i + 1]`` into the first rows of ``steps`` and ``jump``; returns how many.
    """
    n = rates.shape[0] - 1
    found = 0
    # seq rows j, j + 1 and whether change[j] moved, rolled along with j = i + 1.
    a0, b0 = earlier[0, 0], earlier[0, 1]
    a1, b1 = earlier[1, 0], earlier[1, 1]
    a2, b2 = rates[0, 0], rates[0, 1]
    moved_before = abs(a1 - a0) > threshold or abs(b1 - b0) > threshold
    change_a, change_b = a2 - a1, b2 - b1
    moved = abs(change_a) > threshold or abs(change_b) > threshold
    for i in range(n):
        next_a, next_b = rates[i + 1, 0] - rates[i, 0], rates[i + 1, 1] - rates[i, 1]
        moved_after = abs(next_a) > threshold or abs(next_b) > threshold
        if moved and not moved_before and not moved_after:
            steps[found] = i
            jump[found, 0], jump[found, 1] = change_a, change_b
            found += 1
        moved_before, moved = moved, moved_after
        change_a, change_b = next_a, next_b
    return found


def vehicle_imu_b(
    w_im_m: ArrayLike, f_m: ArrayLike, alpha: ArrayLike, beta: ArrayLike,
    alpha_rate: ArrayLike, beta_rate: ArrayLike, C_m_p: ArrayLike,
) -> tuple[Array, Array]:
    """
    What an IMU fixed to the vehicle would read: ``w_ib_b`` and ``f_b``, from the turning IMU.

    ``w_im = w_ib + w_bp`` (the IMU is fixed to ``p``), so
    ``w_ib_b = C_m_b w_im_m - C_p_b w_bp_p``; the specific force at the turntable's centre
    (no lever arm) is ``f_b = C_m_b f_m``. Rates as in :func:`vehicle_rate_b` (those that
    hold over the sample interval).

    Returns
    -------
    w_ib_b : (..., 3) rad/s
    f_b : (..., 3) m/s^2
    """
    C_pb = C_p_b(alpha, beta)
    C_mb = C_pb @ np.asarray(C_m_p, dtype=np.float64)
    w_bp = np.einsum('...ij,...j->...i', C_pb, w_bp_p(beta, alpha_rate, beta_rate))
    w_ib_b: Array = np.einsum('...ij,...j->...i', C_mb, np.asarray(w_im_m,
                                                                   dtype=np.float64)) - w_bp
    f_b: Array = np.einsum('...ij,...j->...i', C_mb, np.asarray(f_m, dtype=np.float64))
    return w_ib_b, f_b


def vehicle_rate_b(
    w_im_m: ArrayLike, C_m_n: ArrayLike, w_in_n: ArrayLike, alpha: ArrayLike, beta: ArrayLike,
    alpha_rate: ArrayLike, beta_rate: ArrayLike, C_m_p: ArrayLike,
) -> Array:
    """
    Vehicle angular rate ``w_nb_b`` from the IMU rate and the gimbal motion.

    ``w_nm = w_nb + w_bp`` (the IMU is fixed to ``p``), so
    ``w_nb_b = C_m_b (w_im_m - C_n_m w_in_n) - C_p_b w_bp_p`` with ``C_m_b = C_p_b C_m_p``.
    With interval-mean IMU rates the result is the interval mean, not the value at the
    interval end: pass the gimbal rates that hold over the interval (those of the joint
    state at its start: an ideal profile changes rate on a tick, and the rate a joint state
    reports is the one from its tick on).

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
