#!/usr/bin/env python3
"""
The calibration filter rate's figures (docs/design.md 9.2), printed as tables.

1. The transition of one filter interval against a product of one-sample transitions: an IMU
   turning about the vertical at rest, gyro-bias states, the velocity rows of the filter's
   transition (with the first-moment sums) and of ``I + A + A^2 / 2`` (the IMU taken at its
   mean attitude, the filter before the first moments) against the product of the 100 Hz
   steps, relative error per turn per interval.
2. Noise-free calibrations (drawn errors, ``bias,scale_factor,installation``, gaussian draw,
   no noise, exact mooring measurements) on a scheme at several filter rates, every
   measurement sigma times ``sqrt(rate / 1 Hz)`` so that the measurements carry the same
   information per second: the largest change of any sensor-error estimate against the
   fastest rate, in its sigma, for the observable states (final sigma at most 0.3 of the
   first epoch's) and the others.

Usage: .venv/bin/python scripts/calibration_rate_study.py [--scheme calib90] [--hours 1]
    [--rates 1,2,5,10] [--seed 1] [--imu-rate-hz 100]
"""

import argparse
import dataclasses
import math
import time

import numpy as np

from rins_bringup.run_config import RunOptions, build_run_config
from rins_core import batch
from rins_core import calibration as cal
from rins_core.aiding import ExactMooring
from rins_core.ins_filter import (
    NAV_SIZE,
    StateLayout,
    bias_block,
    discretise,
    error_dynamics,
    interval_sums,
    sensor_moments,
)
from rins_core.rotation import quat_from_dcm
from rins_core.units import DEG


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def transition_table(rate_hz: float = 100.0) -> None:
    dt = 1.0 / rate_hz
    g = 9.79
    layout = StateLayout([bias_block('gyro', 1e-8)])
    eye = np.eye(layout.size)

    def sums(w: float, t0: float, n: int):
        ts = t0 + dt * np.arange(n + 1)
        q = np.array([quat_from_dcm(_rot_z(w * t)) for t in ts])
        dtheta = np.tile([0.0, 0.0, w * dt], (n, 1))
        dv = np.array([_rot_z(w * (t + dt / 2)).T @ [0.0, 0.0, g * dt] for t in ts[:-1]])
        return interval_sums(q, dtheta, dv, dt)

    def step(s, mean_attitude=False):
        A = error_dynamics(layout, s, latitude=30.0 * DEG, height=0.0, v_n=[0.0, 0.0])
        if mean_attitude:
            return eye + A + A @ A / 2
        return discretise(A, np.zeros_like(A), s.duration, B=sensor_moments(layout, s),
                          nav_size=NAV_SIZE)[0]

    print('1. one-interval transition against the product of one-sample steps '
          '(velocity rows, gyro-bias columns), relative error')
    print(f'{"deg/s":>6s} {"T s":>5s} {"deg/interval":>13s} {"first moments":>14s} '
          f'{"mean attitude":>14s}')
    block = (slice(3, 5), slice(NAV_SIZE, NAV_SIZE + 3))
    for w_deg, T in ((90.0, 1.0), (90.0, 0.5), (90.0, 0.2), (18.0, 1.0), (6.0, 1.0)):
        w = w_deg * DEG
        n = int(round(T * rate_hz))
        fine = eye
        for k in range(n):
            fine = step(sums(w, k * dt, 1)) @ fine
        rel = []
        for mean_attitude in (False, True):
            one = step(sums(w, 0.0, n), mean_attitude)
            rel.append(np.abs(one[block] - fine[block]).max() / np.abs(fine[block]).max())
        print(f'{w_deg:6.0f} {T:5.1f} {w_deg * T:13.1f} {rel[0]:14.3g} {rel[1]:14.3g}')


def noise_free(mount: str, scheme: str, hours: float, rate: float, seed: int,
               imu_rate_hz: float | None):
    config = build_run_config(None, RunOptions(
        mount=mount, errors='bias,scale_factor,installation', error_draw='gaussian',
        seed=seed, start='align', scheme=scheme, hours=1.0 / 3600.0, rate_hz=imu_rate_hz))
    f = config.nav_filter
    k = math.sqrt(rate)
    config = dataclasses.replace(config, nav_filter=dataclasses.replace(
        f, filter_rate_hz=rate, zero_velocity_sigma=f.zero_velocity_sigma * k,
        mooring_position_sigma=f.mooring_position_sigma * k,
        vertical_velocity_sigma=f.vertical_velocity_sigma * k))
    result = cal.run_calibration(config, hours)
    keep = np.nonzero(np.isfinite(result.state_error))[0]
    return (result.state_error[keep], np.sqrt(np.diag(result.covariance))[keep],
            result.track.sigma[0][keep], [result.track.labels[i] for i in keep],
            max(m.peak_rate for m in config.turntable.scheme.moves))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scheme', default='calib90')
    parser.add_argument('--hours', type=float, default=1.0)
    parser.add_argument('--rates', default='1,2,5,10')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--imu-rate-hz', type=float, default=None)
    parser.add_argument('--transition-only', action='store_true',
                        help='table 1 only')
    args = parser.parse_args()
    rates = [float(r) for r in args.rates.split(',')]
    transition_table()
    if args.transition_only:
        return
    batch.SimulatedAiding = ExactMooring  # type: ignore[misc]
    # The rate as given, not the calibration's own choice.
    cal.calibration_filter_rate = lambda scheme, rate_hz, configured_hz: configured_hz
    print(f'\n2. noise-free calibrations, {args.scheme}, {args.hours:g} h, seed {args.seed}: '
          f'largest |change| / sigma against {rates[-1]:g} Hz')
    print(f'{"mount":14s} {"rate Hz":>7s} {"deg/interval":>12s} {"observable":>11s} '
          f'{"others":>8s} {"sigma change":>12s} {"wall s":>7s}')
    for mount in ('traditional', 'body_diagonal'):
        runs = {}
        for rate in rates:
            start = time.perf_counter()
            runs[rate] = (*noise_free(mount, args.scheme, args.hours, rate, args.seed,
                                      args.imu_rate_hz), time.perf_counter() - start)
        e_ref, s_ref, first, _, _, _ = runs[rates[-1]]
        observable = s_ref <= 0.3 * first
        for rate in rates:
            e, s, _, _, fastest, wall = runs[rate]
            d = np.abs(e - e_ref) / s_ref
            print(f'{mount:14s} {rate:7g} {fastest / DEG / rate:12.1f} '
                  f'{d[observable].max():11.4f} {d[~observable].max():8.4f} '
                  f'{np.abs(s / s_ref - 1.0).max():12.4f} {wall:7.0f}')


if __name__ == '__main__':
    main()
