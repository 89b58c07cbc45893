"""The ``rins sweep`` command: its options and the plan -> execute -> aggregate sequence."""

import argparse
from collections.abc import Callable
import os
from pathlib import Path
import sys
from typing import Any

from rins_bringup.batch_cli import MOUNTS, add_start_options
from rins_bringup.cli_support import (
    EXIT_INTERRUPTED,
    add_run_options,
    check_budget,
    new_output_path,
)
from rins_bringup.sweep.aggregate import write_aggregates
from rins_bringup.sweep.execute import execute_sweep
from rins_bringup.sweep.plan import RunSpec, SweepError, plan_runs
from rins_bringup.sweep.store import read_rows
from rins_bringup.sweep.task import run_task
from rins_core.batch import RunConfig


def _log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``rins sweep``."""
    parser.add_argument('--schemes', help='comma list of built-in scheme names or scheme '
                        'YAML files (required unless --aggregate-only)')
    parser.add_argument('--mounts', default=','.join(MOUNTS),
                        help='comma list of mountings (default traditional,body_diagonal)')
    parser.add_argument('--seeds', help="seeds: '1-100', '7' or '1,3,10-12' (required "
                        'unless --aggregate-only)')
    add_run_options(parser, scheme=False, mount=False, seed=False)
    add_start_options(parser)
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='submit to this existing Dask scheduler (e.g. tcp://host:8786) '
                        'instead of starting a local cluster')
    parser.add_argument('--workers', type=int,
                        help='worker processes of the local cluster (default: the cores)')
    parser.add_argument('--out', metavar='DIR', required=True,
                        help='results folder; re-running into it skips finished runs')
    parser.add_argument('--no-shared-truth', action='store_true',
                        help='run every seed on its own (each computes its truth); the '
                        'results are the same bits, only slower (default: the seeds of a '
                        'scheme and mounting share one truth per task)')
    parser.add_argument('--aggregate-only', action='store_true',
                        help='recompute the aggregate table and plots of DIR; run nothing')


def run(args: argparse.Namespace, *,
        task: Callable[[RunConfig], dict[str, Any]] = run_task) -> int:
    """
    Plan, execute and aggregate; exit status 0, or 1 if a run failed.

    ``task`` is what a worker does with one run's configuration (the simulation by default).
    """
    out = Path(args.out)
    runs: list[RunSpec] = []
    if args.aggregate_only:
        if not (out / 'runs').is_dir():
            raise SweepError(f'--out {args.out!r}: no runs/ folder to aggregate')
        return 1 if write_aggregates(out) else 0
    for option in ('schemes', 'seeds'):
        if not getattr(args, option):
            raise SweepError(f'--{option} is required (unless --aggregate-only)')
    if out.exists() and not out.is_dir():
        raise SweepError(f'--out {args.out!r}: exists and is not a folder')
    if not out.exists():
        new_output_path(out, option='--out')
    workers = args.workers or (1 if args.scheduler else os.cpu_count() or 1)

    def budget(samples: int, count: int) -> None:
        # A run's row (figures and 10-min error series) is a few kB of Parquet.
        _log('rins sweep: ' + check_budget(samples=samples, output_bytes=count * 2**15,
                                           folder=out, workers=workers, confirmed=args.yes))

    runs = plan_runs(args, budget=budget)
    (out / 'runs').mkdir(parents=True, exist_ok=True)
    try:
        executed, failed, wall = execute_sweep(args, runs, out, task=task,
                                               share_truth=not args.no_shared_truth)
    except KeyboardInterrupt:
        stored = len(read_rows(out))
        _log(f'rins sweep: interrupted; {stored} of {len(runs)} runs are stored in {out}; '
             'run the same command again to resume')
        return EXIT_INTERRUPTED
    if executed:
        _log(f'rins sweep: {executed} runs in {wall:.1f} s wall '
             f'({wall / executed:.2f} s per run), {failed} failed')
    return 1 if write_aggregates(out) else 0
