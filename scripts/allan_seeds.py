#!/usr/bin/env python3
"""
Spread of the ``rins allan`` readings over seeds, against the EDF-derived uncertainty.

For each seed a static record is simulated and analysed exactly as ``rins allan
--simulate-static`` does; per term the ratio of the reading to the configured value is
collected over the seeds and the three axes, and its mean and standard deviation are
printed next to the mean relative sigma the EDF predicts (``1 / sqrt(2 EDF)``).

Usage (about 3 s per seed)::

    .venv/bin/python scripts/allan_seeds.py --seeds 10 [--config gm.yaml] [--hours 3]
"""

import argparse

import numpy as np

from rins_bringup.allan import analyse, simulate_static
from rins_core.imu_model import TRIADS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    parser.add_argument('--seeds', type=int, default=10)
    parser.add_argument('--first-seed', type=int, default=100)
    parser.add_argument('--hours', type=float, default=3.0)
    parser.add_argument('--config', help='params file (e.g. with a Gauss-Markov bias)')
    args = parser.parse_args()
    ratios: dict[str, list[float]] = {}
    sigmas: dict[str, list[float]] = {}
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        record, model = simulate_static(args.config, hours=args.hours, seed=seed, errors=None)
        results = analyse(record, progress=False)
        for triad in TRIADS:
            errors = model.triad(triad)
            for axis, result in enumerate(results[triad]):
                pairs = [('white_noise', errors.white_noise[axis])]
                if errors.bias_instability[axis] > 0.0:
                    pairs.append(('bias_instability', errors.bias_instability[axis]))
                for term, configured in pairs:
                    fit = getattr(result.terms, term)
                    key = f'{triad} {term}' + (' (bound)' if fit.bound else '')
                    ratios.setdefault(key, []).append(fit.value / configured)
                    sigmas.setdefault(key, []).append(fit.relative_sigma)
        print(f'seed {seed} done', flush=True)
    print(f'\n{args.seeds} seeds x 3 axes, {args.hours:g} h records'
          + (f', config {args.config}' if args.config else ''))
    print(f'{"term":36s} {"mean ratio":>11s} {"std":>8s} {"max |r-1|":>10s} '
          f'{"EDF sigma":>10s}')
    for key, values in ratios.items():
        r = np.array(values)
        print(f'{key:36s} {r.mean():11.4f} {r.std(ddof=1):8.4f} {np.max(np.abs(r - 1)):10.4f} '
              f'{np.mean(sigmas[key]):10.4f}')


if __name__ == '__main__':
    main()
