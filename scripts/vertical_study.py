#!/usr/bin/env python3
"""
The integrated vertical channel's figures (docs/design.md section 8.9), printed as a table.

1. free channel, 1 h, exact increments of an IMU at rest (30.58 deg N): an initial height
   error of 1 m and an Up accelerometer bias of 10 micro-g, against the closed forms
   ``cosh(omega_s t)`` and the Coriolis-coupled ``cosh(omega_v t)``;
2. damped channel, 1 m / 1 Hz reference, tau (default 100 s): the height error RMS over
   seeds against the loop's Lyapunov sigma, at rest (reference noise only);
3. the same on zha16 runs with the Table 4 errors (the batch runner, free and damped).

Usage: .venv/bin/python scripts/vertical_study.py [--hours 1] [--seeds 8] [--tau 100]
"""

import argparse
import dataclasses
import math
from pathlib import Path
import tempfile

import numpy as np
import yaml

from rins_bringup.run_config import RunOptions, build_run_config
from rins_core import earth, rotation
from rins_core.batch import BatchRun
from rins_core.strapdown import NavState, Strapdown, damped_height_noise_sigma
from rins_core.units import DEG, HOUR, MICRO_G

LAT0 = 30.58 * DEG
RATE_HZ = 100.0
DT = 1.0 / RATE_HZ
C_M_N = rotation.dcm_from_euler(30.0 * DEG, 2.0 * DEG, -3.0 * DEG)


def stationary(mode: str, seconds: float, *, height0: float = 0.0, bias: float = 0.0,
               tau: float = 100.0, rng: np.random.Generator | None = None,
               sigma: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Time and height (every second) of the strapdown at rest, exact increments."""
    g0 = float(earth.normal_gravity(LAT0))
    dtheta = C_M_N.T @ earth.earth_rate_n(LAT0) * DT
    dv = C_M_N.T @ np.array([0.0, 0.0, g0 + bias]) * DT
    nav = Strapdown(initial=NavState(C_m_n=C_M_N, v_n=np.zeros(3), latitude=LAT0,
                                     longitude=114.23 * DEG, height=height0),
                    rate_hz=RATE_HZ, vertical_channel=mode, vertical_time_constant_s=tau)
    n, chunk = round(seconds * RATE_HZ), 60000
    t, h = [], []
    for k0 in range(0, n, chunk):
        m = min(chunk, n - k0)
        ref = None
        if rng is not None:
            k = np.arange(k0 + 1, k0 + m + 1)
            ref = np.full(m, np.nan)
            on = k % 100 == 0
            ref[on] = sigma * rng.standard_normal(int(np.count_nonzero(on)))
        out = nav.run(np.tile(dtheta, (m, 1)), np.tile(dv, (m, 1)), output_every=100,
                      height_reference=ref)
        t.append(out.time)
        h.append(out.height)
    return np.concatenate(t), np.concatenate(h)


def batch_height_error(channel: str, hours: float, seed: int, tau: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Time and height error of a zha16 batch run (Table 4 errors)."""
    nav = {'vertical_channel': channel, 'vertical_time_constant_s': tau}
    if channel == 'damped':
        nav.update(aiding_height_period_s=1.0, aiding_height_sigma_m=1.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'vertical.yaml'
        path.write_text(yaml.safe_dump({'nav_node': {'ros__parameters': nav}}))
        config = build_run_config(path, RunOptions(hours=hours, seed=seed))
    config = dataclasses.replace(config, label=f'{channel} seed {seed}')
    t, e = [], []
    for out in BatchRun(config).chunks():
        t.append(out.time)
        e.append(out.nav_height - out.true_height)
    return np.concatenate(t), np.concatenate(e)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--hours', type=float, default=1.0)
    parser.add_argument('--seeds', type=int, default=8)
    parser.add_argument('--tau', type=float, default=100.0)
    args = parser.parse_args()
    seconds = args.hours * HOUR
    omega_s2 = earth.vertical_gravity_gradient(LAT0, 0.0)
    omega_s = math.sqrt(omega_s2)
    coupling = 4.0 * (earth.OMEGA_IE * math.cos(LAT0)) ** 2
    omega_v = math.sqrt(omega_s2 - coupling)
    print(f'omega_s^2 = {omega_s2:.6e} 1/s^2, 1/omega_s = {1.0 / omega_s:.1f} s, '
          f'omega_v / omega_s = {omega_v / omega_s:.6f}')

    t, h = stationary('free', seconds, height0=1.0)
    p = -coupling / omega_v ** 2
    coupled = (1.0 - p) * math.cosh(omega_v * t[-1]) + p
    print(f'free, dh0 = 1 m, {args.hours:g} h: {h[-1]:.3f} m; cosh(omega_s t) '
          f'{math.cosh(omega_s * t[-1]):.3f} m ({h[-1] / math.cosh(omega_s * t[-1]) - 1:+.2%}); '
          f'coupled closed form {coupled:.3f} m ({h[-1] / coupled - 1:+.2%})')
    b = 10.0 * MICRO_G
    t, h = stationary('free', seconds, bias=b)
    plain = b / omega_s2 * (math.cosh(omega_s * t[-1]) - 1.0)
    coupled = b / omega_v ** 2 * (math.cosh(omega_v * t[-1]) - 1.0)
    print(f'free, 10 micro-g Up, {args.hours:g} h: {h[-1]:.1f} m; b/omega_s^2 (cosh - 1) '
          f'{plain:.1f} m ({h[-1] / plain - 1:+.2%}); coupled {coupled:.1f} m '
          f'({h[-1] / coupled - 1:+.2%})')

    predicted = damped_height_noise_sigma(args.tau, reference_sigma_m=1.0,
                                          reference_period_s=1.0, latitude=LAT0, height=0.0)
    rms = []
    for seed in range(args.seeds):
        t, h = stationary('damped', seconds, tau=args.tau, rng=np.random.default_rng(seed))
        rms.append(float(np.sqrt(np.mean(h[t > 15 * args.tau] ** 2))))
    ms = np.array(rms) ** 2
    print(f'damped at rest, 1 m / 1 Hz, tau {args.tau:g} s, {args.seeds} seeds x '
          f'{args.hours:g} h (after 15 tau): RMS {math.sqrt(ms.mean()):.4f} m '
          f'(per seed {min(rms):.4f}..{max(rms):.4f}); Lyapunov sigma {predicted:.4f} m; '
          f'variance ratio {ms.mean() / predicted ** 2:.3f} +- '
          f'{ms.std(ddof=1) / np.sqrt(len(ms)) / predicted ** 2:.3f}')

    for channel in ('free', 'damped'):
        t, e = batch_height_error(channel, args.hours, 1, args.tau)
        settled = t > 15 * args.tau if channel == 'damped' else t >= 0
        print(f'zha16 traditional, Table 4 errors, seed 1, {channel}: height error at the '
              f'end {e[-1]:+.3f} m, largest {np.max(np.abs(e)):.3f} m, RMS'
              f'{" after 15 tau" if channel == "damped" else ""} '
              f'{np.sqrt(np.mean(e[settled] ** 2)):.3f} m')


if __name__ == '__main__':
    main()
