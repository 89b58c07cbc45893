#!/usr/bin/env python3
"""
What decides the calibrated 72 h position error (docs/design.md 9.4): one term at a time.

For each seed and mounting of a ``rins calibrate --study`` (its ``study.json`` files, the
calibration estimates and the true values of every term in the accelerometers' frame), the
deterministic 72 h navigation of the study (``--errors bias,scale_factor,installation``,
zha16, from its own 30 min alignment) is run with the calibration's estimates (the study's
calibrated run), then with one term's estimate replaced by its true value (that term's
estimation error removed, the others kept), with every term true, and without any IMU error
(``--errors none``, uncalibrated: what the own alignment's measurement noise and the
navigation leave). The term whose truth removes most of the final position error is what
decides the residual, unless every term true leaves about as much: then it is not the
calibration.

Usage: .venv/bin/python scripts/calibrated_residual_study.py STUDY_JSON [STUDY_JSON ...]
    [--mount traditional|body_diagonal] [--seeds 1,2,3] [--worst N] [--hours 72]
"""

import argparse
import dataclasses
import json
import time
from typing import Any

import numpy as np

from rins_bringup.calibrate_cli import DETERMINISTIC_ERRORS, MOUNTS
from rins_bringup.run_config import RunOptions, build_run_config
from rins_core.batch import run_batch
from rins_core.calibration import TERMS
from rins_core.strapdown import Calibration


def _calibration(terms: dict[str, Any], true_keys: set[str]) -> Calibration:
    values = {}
    for term in TERMS:
        entry = terms[term.key]
        source = entry['truth'] if term.key in true_keys else entry['estimate']
        values[f'{term.triad}_{term.kind}'] = np.asarray(source, dtype=np.float64) * term.unit
    return Calibration(**values)


def _final_position_nmi(run: dict[str, Any], true_keys: set[str] | None, hours: float,
                        align_minutes: float) -> tuple[float, float, float]:
    """72 h final position error; ``true_keys`` None: no IMU error and no calibration."""
    options = RunOptions(mount=run['mount'],
                         errors='none' if true_keys is None else DETERMINISTIC_ERRORS,
                         error_draw='gaussian', seed=run['seed'], hours=hours, start='align',
                         align_minutes=align_minutes)
    base = build_run_config(None, options)
    if true_keys is not None:
        base = dataclasses.replace(base, calibration=_calibration(run['terms'], true_keys))
    result = run_batch(base)
    e = result.errors
    return (float(np.hypot(e.lat_nmi[-1], e.lon_nmi[-1])), float(e.lat_nmi[-1]),
            float(e.lon_nmi[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('studies', nargs='+', metavar='STUDY_JSON')
    parser.add_argument('--mount', choices=MOUNTS, action='append')
    parser.add_argument('--seeds', help='comma list (default: --worst)')
    parser.add_argument('--worst', type=int, default=3,
                        help='the seeds with the largest calibrated final error per mounting')
    parser.add_argument('--hours', type=float, default=72.0)
    parser.add_argument('--align-minutes', type=float, default=30.0)
    parser.add_argument('--cases', help='comma list of case numbers to run (default all: '
                        '0 the estimates, 1-6 one term true, 7 every term, 8 no IMU error)')
    args = parser.parse_args()
    runs = [r for path in args.studies for r in json.load(open(path))['runs']
            if 'navigation' in r]
    key = f'{DETERMINISTIC_ERRORS}/calibrated'
    print(f'{"mount":14s} {"seed":>4s} {"case":30s} {"final nmi":>10s} {"lat nmi":>9s} '
          f'{"lon nmi":>9s} {"wall s":>7s}')
    for mount in args.mount or MOUNTS:
        group = [r for r in runs if r['mount'] == mount]
        if args.seeds:
            wanted = {int(s) for s in args.seeds.split(',')}
            group = [r for r in group if r['seed'] in wanted]
        else:
            group = sorted(group, key=lambda r: -r['navigation'][key]['final_position_nmi'])
            group = group[:args.worst]
        for run in group:
            study = run['navigation'][key]
            print(f'{mount:14s} {run["seed"]:4d} {"study: calibrated":30s} '
                  f'{study["final_position_nmi"]:10.4f} {study["final_latitude_nmi"]:9.4f} '
                  f'{study["final_longitude_nmi"]:9.4f}', flush=True)
            cases: list[tuple[str, set[str] | None]] = [('estimates (rerun)', set())]
            cases += [(f'{t.key} true', {t.key}) for t in TERMS]
            cases += [('every term true', {t.key for t in TERMS}), ('no IMU error', None)]
            if args.cases:
                cases = [cases[int(c)] for c in args.cases.split(',')]
            for label, true_keys in cases:
                start = time.perf_counter()
                final, lat, lon = _final_position_nmi(run, true_keys, args.hours,
                                                      args.align_minutes)
                print(f'{mount:14s} {run["seed"]:4d} {label:30s} {final:10.4f} {lat:9.4f} '
                      f'{lon:9.4f} {time.perf_counter() - start:7.0f}', flush=True)


if __name__ == '__main__':
    main()
