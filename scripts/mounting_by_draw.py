#!/usr/bin/env python3
"""
The mounting comparison of a ``rins sweep`` store, per error draw, seed by seed.

For each error draw and mounting: mean, standard deviation and 95th percentile over the
seeds of the magnitude of the final and of the largest latitude and longitude error (nmi).
Then, paired by seed (a seed draws the same errors for both mountings): the median ratio
body-diagonal / traditional and in how many seeds body-diagonal is the smaller.

Usage::

    .venv/bin/python scripts/mounting_by_draw.py DIR    # DIR: the sweep's --out
"""

from pathlib import Path
import sys

import numpy as np

from rins_bringup.sweep import read_rows

FIGURES = (('lat_error_final_nmi', '|lat| final'), ('lat_error_max_nmi', '|lat| largest'),
           ('lon_error_final_nmi', '|lon| final'), ('lon_error_max_nmi', '|lon| largest'))
MOUNTS = ('traditional', 'body_diagonal')


def main() -> None:
    rows = [r for r in read_rows(Path(sys.argv[1])) if r['status'] == 'ok']
    draws = sorted({r['error_draw'] for r in rows}, key=('fixed', 'signs', 'gaussian').index)
    print(f'{"draw":9s} {"mount":14s} {"figure [nmi]":14s} {"n":>3s} {"mean":>8s} '
          f'{"std":>8s} {"p95":>8s}')
    for draw in draws:
        for mount in MOUNTS:
            members = [r for r in rows if r['error_draw'] == draw and r['mount'] == mount]
            if not members:
                continue
            for key, label in FIGURES:
                v = np.abs([r[key] for r in members])
                std = v.std(ddof=1) if v.size > 1 else float('nan')
                print(f'{draw:9s} {mount:14s} {label:14s} {v.size:3d} {v.mean():8.4f} '
                      f'{std:8.4f} {np.percentile(v, 95.0):8.4f}')
        print()
    print(f'{"draw":9s} {"figure":14s} {"seeds":>5s} {"median b/t":>10s} {"b < t":>6s}')
    for draw in draws:
        by_seed = {(r['mount'], r['seed']): r for r in rows if r['error_draw'] == draw}
        seeds = sorted({s for m, s in by_seed if m == 'traditional'}
                       & {s for m, s in by_seed if m == 'body_diagonal'})
        if not seeds:
            continue
        for key, label in FIGURES:
            t = np.abs([by_seed[('traditional', s)][key] for s in seeds])
            b = np.abs([by_seed[('body_diagonal', s)][key] for s in seeds])
            print(f'{draw:9s} {label:14s} {len(seeds):5d} {np.median(b / t):10.3f} '
                  f'{int(np.sum(b < t)):3d}/{len(seeds)}')


if __name__ == '__main__':
    main()
