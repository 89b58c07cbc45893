#!/usr/bin/env python3
"""
Pool the ``study.json`` of several ``rins calibrate --study`` runs (seed groups of one study).

Each job of a study is seeded by its seed alone, so groups of seeds run one after another
pool into the study of all of them. Prints the calibration term table of the pooled runs
(``rins calibrate --study``'s) and, per mounting and navigation case, the 72 h final
position error without and with the calibration over the seeds that navigated: mean and
median of each, the calibrated / uncalibrated ratio per seed (mean, median, largest, seeds at
most the target) and the ratio of the means. Refuses a seed and mounting given twice.

Usage: .venv/bin/python scripts/pool_calibrate_studies.py STUDY_JSON [STUDY_JSON ...]
    [--terms] [--json FILE]
"""

import argparse
import json
from typing import Any

import numpy as np

from rins_bringup.calibrate_cli import (
    DETERMINISTIC_ERRORS,
    MOUNTS,
    NAV_RATIO_TARGET,
    format_term_table,
    study_term_table,
)


def navigation_rows(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per mounting and case (``all``, deterministic): the pooled figures."""
    rows = []
    for mount in MOUNTS:
        group = sorted((r for r in runs if r['mount'] == mount and 'navigation' in r),
                       key=lambda r: r['seed'])
        for errors in ('all', DETERMINISTIC_ERRORS):
            have = [r for r in group if f'{errors}/calibrated' in r['navigation']]
            if not have:
                continue
            unc = np.array([r['navigation'][f'{errors}/uncalibrated']['final_position_nmi']
                            for r in have])
            cal = np.array([r['navigation'][f'{errors}/calibrated']['final_position_nmi']
                            for r in have])
            ratio = cal / unc
            worst = int(np.argmax(ratio))
            rows.append({
                'mount': mount, 'errors': errors, 'seeds': len(have),
                'uncalibrated_mean_nmi': float(np.mean(unc)),
                'uncalibrated_median_nmi': float(np.median(unc)),
                'calibrated_mean_nmi': float(np.mean(cal)),
                'calibrated_median_nmi': float(np.median(cal)),
                'calibrated_range_nmi': [float(np.min(cal)), float(np.max(cal))],
                'ratio_of_means': float(np.mean(cal) / np.mean(unc)),
                'ratio_of_medians': float(np.median(cal) / np.median(unc)),
                'ratio_mean': float(np.mean(ratio)), 'ratio_median': float(np.median(ratio)),
                'ratio_largest': float(ratio[worst]), 'ratio_largest_seed': have[worst]['seed'],
                'seeds_within_target': int(np.sum(ratio <= NAV_RATIO_TARGET)),
                'per_seed': {r['seed']: [float(u), float(c)]
                             for r, u, c in zip(have, unc, cal, strict=True)}})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('studies', nargs='+', metavar='STUDY_JSON')
    parser.add_argument('--terms', action='store_true', help='also the term table')
    parser.add_argument('--json', metavar='FILE', help='write the pooled figures here')
    args = parser.parse_args()
    runs: list[dict[str, Any]] = []
    for path in args.studies:
        with open(path) as f:
            runs += json.load(f)['runs']
    keys = [(r['mount'], r['seed']) for r in runs]
    if len(set(keys)) != len(keys):
        raise SystemExit('a seed and mounting is in more than one study')
    if args.terms:
        print(format_term_table(study_term_table(runs)))
    rows = navigation_rows(runs)
    print(f'{"mount":14s} {"errors":31s} {"n":>2s} {"uncal mean/median":>18s} '
          f'{"cal mean/median":>16s} {"ratio of means":>14s} {"per seed mean/median/max":>25s}'
          f' {"<= " + format(NAV_RATIO_TARGET, "g"):>7s}')
    for r in rows:
        print(f'{r["mount"]:14s} {r["errors"]:31s} {r["seeds"]:2d} '
              f'{r["uncalibrated_mean_nmi"]:8.4f} / {r["uncalibrated_median_nmi"]:.4f} '
              f'{r["calibrated_mean_nmi"]:7.4f} / {r["calibrated_median_nmi"]:.4f} '
              f'{r["ratio_of_means"]:14.3f} {r["ratio_mean"]:7.3f} / {r["ratio_median"]:.3f} / '
              f'{r["ratio_largest"]:.3f} (seed {r["ratio_largest_seed"]}) '
              f'{r["seeds_within_target"]:3d}/{r["seeds"]}')
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({'navigation': rows, 'studies': args.studies}, f, indent=1)


if __name__ == '__main__':
    main()
