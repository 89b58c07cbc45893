#!/usr/bin/env python3
"""
Consistency of the filter's vertical states (issue 14): Monte Carlo over seeds.

Each seed is a batch run (``rins simulate`` without bags) of zha16 with the Table 4 errors,
``start: align`` and ``vertical_channel: free``, the filter damping the channel with a
height reference every ``--height-period`` seconds (sigma ``--height-sigma``). At every
height epoch after the alignment (the outputs there carry their own covariance, kept after
the update) the vertical errors ``e = [dv_U, dh]`` are compared with the filter's 2 x 2
covariance: ``NEES = e^T P^-1 e`` (chi-square, 2 degrees of freedom), its mean over the
seeds against the chi-square 95 % band of ``2 N`` degrees of freedom, and the share of
the epochs with both errors within 3 sigma. Prints a table; ``--plot`` writes
``filter_vertical_nees.png`` and ``filter_vertical_height.png``.

    nice -n 10 .venv/bin/python scripts/filter_vertical_study.py --seeds 10 --hours 1
"""

import argparse
import dataclasses
from pathlib import Path
import sys
import tempfile
import time

import numpy as np
from scipy import stats
import yaml

from rins_bringup.run_config import RunOptions, build_run_config
from rins_core.batch import BatchRun
from rins_core.ins_filter import DH, DV_U

VERTICAL = [DV_U, DH]


def run_seed(seed: int, *, hours: float, align_minutes: float, period: float, sigma: float,
             mount: str) -> dict[str, np.ndarray]:
    """The vertical errors, their covariance and NEES at the height epochs of one seed."""
    nav = {'vertical_channel': 'free', 'aiding_height_period_s': period,
           'aiding_height_sigma_m': sigma}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'vertical.yaml'
        path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'mount': mount}},
                                        'nav_node': {'ros__parameters': nav}}))
        config = build_run_config(path, RunOptions(hours=hours, seed=seed, start='align',
                                                   align_minutes=align_minutes))
    config = dataclasses.replace(config, label=f'seed {seed}')
    align_s = config.align_s
    rows: dict[str, list[np.ndarray]] = {'time': [], 'error': [], 'P': []}
    for out in BatchRun(config).chunks():
        assert out.nav_P is not None and out.nav_P_index is not None
        # The height epochs: each output there carries the covariance kept after its update.
        on = (out.time > align_s + 0.5) & (np.abs(np.remainder(out.time - align_s, period))
                                          < 1e-6)
        if not np.any(on):
            continue
        error = np.stack([out.nav_v_n[on, 2] - out.true_v_n[on, 2],
                          out.nav_height[on] - out.true_height[on]], axis=1)
        P = out.nav_P[out.nav_P_index[on]][:, VERTICAL][:, :, VERTICAL]
        rows['time'].append(out.time[on] - align_s)
        rows['error'].append(error)
        rows['P'].append(P)
    result = {k: np.concatenate(v) for k, v in rows.items()}
    e, P = result['error'], result['P']
    result['nees'] = np.einsum('ei,ei->e', e, np.linalg.solve(P, e[..., None])[..., 0])
    sd = np.sqrt(np.stack([P[:, 0, 0], P[:, 1, 1]], axis=1))
    result['inside'] = np.all(np.abs(e) <= 3.0 * sd, axis=1)
    result['sigma'] = sd
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seeds', type=int, default=10)
    parser.add_argument('--hours', type=float, default=1.0, help='navigation after alignment')
    parser.add_argument('--align-minutes', type=float, default=30.0)
    parser.add_argument('--height-period', type=float, default=10.0, help='s')
    parser.add_argument('--height-sigma', type=float, default=1.0, help='m')
    parser.add_argument('--mount', default='traditional')
    parser.add_argument('--plot', action='store_true')
    args = parser.parse_args()
    runs = []
    for seed in range(1, args.seeds + 1):
        t0 = time.time()
        r = run_seed(seed, hours=args.hours, align_minutes=args.align_minutes,
                     period=args.height_period, sigma=args.height_sigma, mount=args.mount)
        runs.append(r)
        print(f'seed {seed}: mean NEES {np.mean(r["nees"]):.3f}, inside 3 sigma '
              f'{np.mean(r["inside"]):.4f}, dh RMS {np.sqrt(np.mean(r["error"][:, 1]**2)):.3f}'
              f' m (sigma {np.mean(r["sigma"][:, 1]):.3f}), dv_U RMS '
              f'{np.sqrt(np.mean(r["error"][:, 0]**2)):.5f} m/s (sigma '
              f'{np.mean(r["sigma"][:, 0]):.5f}), {time.time() - t0:.0f} s', flush=True)
    n = len(runs)
    length = min(len(r['nees']) for r in runs)
    nees = np.stack([r['nees'][:length] for r in runs])  # (seeds, epochs)
    mean_over_seeds = nees.mean(axis=0)
    low, high = stats.chi2.ppf([0.025, 0.975], 2 * n) / n
    inside_band = np.mean((mean_over_seeds >= low) & (mean_over_seeds <= high))
    per_seed = nees.mean(axis=1)
    # Per-seed means are correlated over time within a seed; their spread over the seeds is
    # what the grand mean's uncertainty is judged by.
    grand, spread = float(per_seed.mean()), float(per_seed.std(ddof=1) / np.sqrt(n))
    inside = np.mean([np.mean(r['inside']) for r in runs])
    print(f'\n{n} seeds x {args.hours:g} h after a {args.align_minutes:g} min alignment, '
          f'{args.mount}, height {args.height_sigma:g} m every {args.height_period:g} s; '
          f'{length} epochs per seed')
    print(f'mean NEES (2 dof, expected 2): {grand:.3f} +- {spread:.3f} (standard error over '
          f'seeds; per seed {per_seed.min():.3f} to {per_seed.max():.3f})')
    print(f'seed-mean NEES inside the chi-square 95 % band [{low:.3f}, {high:.3f}] at '
          f'{inside_band:.3f} of the epochs (expected 0.95)')
    print(f'epochs with dv_U and dh within 3 sigma: {inside:.4f} (a consistent filter: '
          f'{(stats.chi2.cdf(9.0, 1))**2:.4f} for independent components)')
    if args.plot:
        import matplotlib
        matplotlib.use('Agg')
        import matplotlib.pyplot as plt
        t = runs[0]['time'][:length] / 3600.0
        fig, ax = plt.subplots(figsize=(8, 4))
        ax.plot(t, mean_over_seeds, lw=0.6, label=f'mean NEES over {n} seeds')
        ax.axhline(low, color='k', ls='--', lw=0.8, label='chi-square 95 % band')
        ax.axhline(high, color='k', ls='--', lw=0.8)
        ax.set_xlabel('time after alignment (h)')
        ax.set_ylabel('NEES of (dv_U, dh)')
        ax.legend()
        fig.tight_layout()
        fig.savefig('filter_vertical_nees.png', dpi=120)
        fig, ax = plt.subplots(figsize=(8, 4))
        r = runs[0]
        ax.plot(r['time'] / 3600.0, r['error'][:, 1], lw=0.6, label='height error, seed 1')
        ax.plot(r['time'] / 3600.0, 3.0 * r['sigma'][:, 1], 'k', lw=0.8, label='3 sigma')
        ax.plot(r['time'] / 3600.0, -3.0 * r['sigma'][:, 1], 'k', lw=0.8)
        ax.set_xlabel('time after alignment (h)')
        ax.set_ylabel('m')
        ax.legend()
        fig.tight_layout()
        fig.savefig('filter_vertical_height.png', dpi=120)
        print('wrote filter_vertical_nees.png, filter_vertical_height.png')


if __name__ == '__main__':
    sys.exit(main())
