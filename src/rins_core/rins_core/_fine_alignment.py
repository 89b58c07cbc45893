"""
The fine alignment's epochs in one compiled loop (:meth:`FilterNavigator.run`'s fast path).

A 30 min alignment has 1800 epochs of one second, each: the strapdown over its samples
with the interval sums, the covariance's time update, the mooring measurements (zero
velocity and the known position) and their update, the feedback of the estimated errors
into the strapdown and its known IMU errors, and the epoch's record. Called from Python
one epoch at a time, the glue between these steps cost about 200 microseconds an epoch,
on the critical path of a run (design 5.6). This loop calls the same kernels in the same
order with the same numbers, so its results are those of the epoch-by-epoch path bit for
bit (a test compares the two): the strapdown (:func:`rins_core.strapdown.strapdown_kernel`),
the time update (:mod:`rins_core._filter_kernels`), the measurement update
(:func:`~rins_core._filter_kernels.update_kernel`), the feedback
(:func:`~rins_core.strapdown.correct_kernel`,
:func:`~rins_core._filter_kernels.triad_feedback_kernel`,
:func:`~rins_core.imu_model.triad_matrix_kernel`,
:func:`~rins_core._filter_kernels.inverse3_kernel`).

The measured values come in precomputed (they depend on the sample only, not on the
state). The loop stops early, after the epoch concerned, when Python has to decide:
see :data:`DONE`.
"""

import math

import numpy as np
from numpy.typing import NDArray

from rins_core._filter_kernels import (
    SUMS_SIZE,
    inverse3_kernel,
    position_noise_kernel,
    propagate_epochs_kernel,
    propagate_grouped_kernel,
    triad_feedback_kernel,
    update_kernel,
)
from rins_core._jit import jit
from rins_core.imu_model import INSTALLATION_COLUMNS, INSTALLATION_ROWS, triad_matrix_kernel
from rins_core.strapdown import (
    HEIGHT,
    LAT,
    LON,
    SAMPLE,
    VE,
    VN,
    correct_kernel,
    strapdown_kernel,
)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

DONE = 0
"""Status: every epoch asked for was run."""
NOT_POSITIVE_DEFINITE = 1
"""Status: the last epoch's ``H P H^T + R`` was not positive definite (its update not made)."""
NOT_FINITE = 2
"""Status: the last epoch's fed-back sensor errors (or their I + K + A) were not finite."""
CHECK_CONDITION = 3
"""Status: the last epoch's new ``I + K + A`` has a Frobenius norm of ``K + A`` above 0.5:
Python checks its condition (:meth:`rins_core.strapdown.Calibration.inverse_matrices`)."""

CALIBRATION_WIDTH = 12
"""A triad's known errors in a row: bias (3), scale factor (3), installation (6)."""

_NEVER = 2**62
"""The strapdown's output interval here: the loop records the epochs, not the samples."""


@jit
def fine_epochs_kernel(
    epochs: int, interval: int, held_height: float, T: float,
    state: Array, gyro_matrix: Array, gyro_bias_increment: Array, accel_matrix: Array,
    accel_bias_increment: Array, dt: float, dtheta_m: Array, dv_m: Array,
    gimbal_rate_change: Array, coning_samples: int, sums_full: bool, sums_acc: Array,
    sums_scratch: Array, vertical_mode: int, vertical_gains: Array, height_reference: Array,
    P: Array, M: Array, Q_acc: Array, x: Array, grouped: bool, triad: IntArray,
    term_i: IntArray, term_j: IntArray, random_walk: Array, gyro_arw: Array,
    accel_vrw: Array,
    values: Array, velocity_sigma: Array, position_sigma: Array, H: Array,
    block_stops: IntArray,
    triad_terms: IntArray, triad_term_stops: IntArray, calibration: Array,
    error_matrices: Array,
    out_sample: IntArray, out_state: Array, out_sigma: Array, out_P: Array,
    out_calibration: Array, out_changed: NDArray[np.bool_], out_nis: Array,
) -> tuple[int, int]:
    """
    Run up to ``epochs`` fine-alignment epochs over the samples given; update in place.

    Parameters
    ----------
    epochs : int, the epochs to run (the samples hold at least that many)
    interval : int, samples per epoch (an epoch ends after nav sample ``k`` with
        ``k % interval == 0``)
    held_height : float, m, the mooring height of the time update and the position's
        noise with the vertical channel held; NaN: the channel is integrated (its height)
    T : float, s, the epoch's length
    state ... height_reference : the strapdown's arrays and settings, as
        :func:`rins_core.strapdown.strapdown_kernel` takes them (matrices and bias
        increments rewritten at each feedback)
    P, M, Q_acc, x : the filter's covariance, pending transition and noise, error state
    grouped : bool, the time update of random-constant sensor states
        (:func:`~rins_core._filter_kernels.propagate_grouped_kernel`), else epoch by epoch
    triad ... accel_vrw : the sensor-error states and the process noise
    values : (epochs, m) array, each epoch's measured zero velocity (2, or 3 with the
        channel integrated) and mooring position (latitude, longitude, and height with it)
    velocity_sigma, position_sigma : (3,) arrays, their configured noise (m/s; m)
    H : (m, n) array, the measurement rows; block_stops : (2,) the two blocks' ends
    triad_terms : (3, K) array, the state, the axis (bias) or row (matrix term) and the
        column (matrix term) of each term of
        :func:`~rins_core._filter_kernels.triad_feedback_kernel`: the gyro's bias terms,
        its matrix terms, then the accelerometers' likewise
    triad_term_stops : (5,) array, where each of those four groups starts, and the end
    calibration : (2, CALIBRATION_WIDTH) array, the known errors now (updated)
    error_matrices : (2, 3, 3) array, their ``I + K + A`` (updated)
    out_sample ... out_nis : each epoch's record: nav sample, the state after the feedback
        (``q_m_n``, ``v_E``, ``v_N``, latitude, longitude), sigma, ``P``, the known errors,
        whether the feedback changed them, and each block's NIS

    Returns
    -------
    (epochs run, status): :data:`DONE`, or why it stopped after the last of them
    """
    n = P.shape[0]
    m = H.shape[0]
    nv = m - 2 - (1 if vertical_mode != 0 else 0)
    nav = n - triad.shape[0]
    out_q = np.empty((0, 4))
    out_v = np.empty((0, 3))
    out_none = np.empty(0)
    out_none_sample = np.empty(0, dtype=np.int64)
    sums = np.empty((1, SUMS_SIZE))
    epoch = np.empty((1, 9))
    ones = np.ones(1)
    sigma = np.empty((1, n))
    kept = np.empty((1, n, n))
    residual = np.empty(m)
    R = np.zeros((m, m))
    innovation = np.empty(m)
    S = np.empty((m, m))
    nis = np.empty(block_stops.shape[0])
    new = np.empty((2, CALIBRATION_WIDTH))
    position = 0
    for e in range(epochs):
        # The strapdown up to the epoch's end (the first may have begun in the last call).
        k = np.int64(state[SAMPLE])
        take = interval - int(k % interval)
        stop = position + take
        strapdown_kernel(
            state, gyro_matrix, gyro_bias_increment, accel_matrix, accel_bias_increment, dt,
            dtheta_m[position:stop], dv_m[position:stop], _NEVER, out_none_sample, out_q,
            out_v, out_none, out_none, gimbal_rate_change[position:stop], coning_samples,
            interval, sums_full, sums_acc, sums_scratch, sums, epoch, vertical_mode,
            vertical_gains, height_reference, out_none)
        position = stop
        height = held_height if vertical_mode == 0 else state[HEIGHT]
        if grouped:
            propagate_grouped_kernel(
                P, M, Q_acc, sums, epoch[:, 7], epoch[:, 5], epoch[:, 6], height, T, triad,
                term_i, term_j, gyro_arw, accel_vrw, ones, sigma, ones, kept)
        else:
            propagate_epochs_kernel(P, sums, epoch[:, 7], epoch[:, 5], epoch[:, 6], height,
                                    T, triad, term_i, term_j, gyro_arw, accel_vrw,
                                    random_walk, sigma)
        # The mooring measurements: navigation minus measured, their noise independent.
        latitude = state[LAT]
        for i in range(nv):
            residual[i] = state[VE + i] - values[e, i]
            R[i, i] = velocity_sigma[i] * velocity_sigma[i]
        residual[nv] = latitude - values[e, nv]
        residual[nv + 1] = state[LON] - values[e, nv + 1]
        R[nv, nv], R[nv + 1, nv + 1] = position_noise_kernel(
            position_sigma[0], position_sigma[1], latitude, height)
        if vertical_mode != 0:
            residual[nv + 2] = height - values[e, nv + 2]
            R[nv + 2, nv + 2] = position_sigma[2] * position_sigma[2]
        if not update_kernel(P, x, residual, H, R, block_stops, innovation, S, nis):
            return e, NOT_POSITIVE_DEFINITE
        # The feedback: the navigation errors into the state, the sensor errors into the
        # known errors (and the strapdown's compensation), then the error state is zero.
        if vertical_mode != 0:
            correct_kernel(state, x[0], x[1], x[2], x[3], x[4], x[7], x[5], x[6], x[8],
                           vertical_mode)
        else:
            correct_kernel(state, x[0], x[1], x[2], x[3], x[4], 0.0, x[5], x[6], 0.0,
                           vertical_mode)
        changed = False
        for i in range(nav, n):
            if x[i] != 0.0:
                changed = True
        status = DONE
        if changed:
            for t in range(2):
                b0 = triad_term_stops[2 * t]
                b1 = triad_term_stops[2 * t + 1]
                m0 = b1
                m1 = triad_term_stops[2 * t + 2]
                row = calibration[t]
                if not triad_feedback_kernel(
                        x, triad_terms[0, b0:b1], triad_terms[1, b0:b1],
                        triad_terms[0, m0:m1], triad_terms[1, m0:m1], triad_terms[2, m0:m1],
                        error_matrices[t], row[0:3], row[3:6], row[6:12], INSTALLATION_ROWS,
                        INSTALLATION_COLUMNS, new[t, 0:3], new[t, 3:6], new[t, 6:12]):
                    return e, NOT_FINITE
            for t in range(2):
                calibration[t, :] = new[t, :]
                triad_matrix_kernel(1.0, calibration[t, 3:6], calibration[t, 6:12],
                                    error_matrices[t])
                frobenius2 = 0.0
                for i in range(3, CALIBRATION_WIDTH):
                    frobenius2 += calibration[t, i] * calibration[t, i]
                if not math.sqrt(frobenius2) <= 0.5:
                    status = CHECK_CONDITION
            gyro_det = inverse3_kernel(error_matrices[0], gyro_matrix)
            accel_det = inverse3_kernel(error_matrices[1], accel_matrix)
            if not (math.isfinite(gyro_det) and gyro_det != 0.0 and math.isfinite(accel_det)
                    and accel_det != 0.0):
                return e, NOT_FINITE
            for i in range(3):
                gyro_bias_increment[i] = calibration[0, i] * dt
                accel_bias_increment[i] = calibration[1, i] * dt
        for i in range(n):
            x[i] = 0.0
        # The epoch's record: the state after its feedback.
        out_sample[e] = np.int64(state[SAMPLE])
        for i in range(4):
            out_state[e, i] = state[i]
        out_state[e, 4] = state[VE]
        out_state[e, 5] = state[VN]
        out_state[e, 6] = state[LAT]
        out_state[e, 7] = state[LON]
        for i in range(n):
            out_sigma[e, i] = math.sqrt(max(P[i, i], 0.0))
            for j in range(n):
                out_P[e, i, j] = P[i, j]
        out_calibration[e] = calibration
        out_changed[e] = changed
        for b in range(nis.shape[0]):
            out_nis[e, b] = nis[b]
        if status != DONE:
            return e + 1, status
    return epochs, DONE
