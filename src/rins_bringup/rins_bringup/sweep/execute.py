"""Run a sweep's tasks on a Dask cluster, retry a failing run once, store rows as they come."""

import argparse
from collections.abc import Callable, Sequence
import os
from pathlib import Path
import sys
import time
from typing import Any

from rins_bringup.sweep.plan import RunSpec
from rins_bringup.sweep.store import read_rows, write_row
from rins_bringup.sweep.task import run_task
from rins_core.batch import RunConfig

MAX_ATTEMPTS = 2
"""A failing run is tried this many times (once, then one retry) before it is recorded."""


def _base_row(spec: RunSpec) -> dict[str, Any]:
    return {'run_id': spec.run_id, **spec.key(),
            'scheme_name': spec.config.turntable.scheme.name}


def _start_client(args: argparse.Namespace) -> Any:
    from distributed import Client, LocalCluster

    if args.scheduler:
        return Client(args.scheduler)
    workers = args.workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    return Client(cluster)


def _log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def execute_sweep(args: argparse.Namespace, runs: Sequence[RunSpec], out: Path, *,
                  task: Callable[[RunConfig], dict[str, Any]] = run_task
                  ) -> tuple[int, int, float]:
    """
    Submit the runs not yet done to the cluster and store each row as it finishes.

    ``task`` runs one configuration on a worker and returns its row's figures (the
    default is the simulation; a test may give one that fails).

    Returns
    -------
    (runs executed, runs failed, wall time s)
    """
    from distributed import as_completed

    done_ok = {r['run_id'] for r in read_rows(out) if r['status'] == 'ok'}
    todo = [spec for spec in runs if spec.run_id not in done_ok]
    _log(f'rins sweep: {len(runs)} runs, {len(runs) - len(todo)} already done in {out}, '
         f'{len(todo)} to run')
    if not todo:
        return 0, 0, 0.0
    start = time.monotonic()
    failed = 0
    finished = 0
    client = _start_client(args)
    try:
        cores = sum(client.nthreads().values())
        _log(f'rins sweep: cluster {client.scheduler.address} with {cores} worker threads')
        attempts: dict[str, int] = {}
        by_key: dict[str, RunSpec] = {}

        def submit(spec: RunSpec) -> Any:
            attempts[spec.run_id] = attempts.get(spec.run_id, 0) + 1
            key = f'rins-run-{spec.run_id}-{attempts[spec.run_id]}'
            by_key[key] = spec
            return client.submit(task, spec.config, key=key, pure=False)

        pending = as_completed([submit(spec) for spec in todo])
        for future in pending:
            spec = by_key[future.key]
            try:
                figures = future.result()
                row = {**_base_row(spec), **figures, 'status': 'ok', 'error': None}
            except Exception as exc:  # noqa: BLE001 - any task failure is recorded
                message = f'{type(exc).__name__}: {exc}'
                if attempts[spec.run_id] < MAX_ATTEMPTS:
                    _log(f'rins sweep: {spec.label} failed ({message}); retrying')
                    pending.add(submit(spec))
                    continue
                failed += 1
                row = {**_base_row(spec), 'status': 'failed', 'error': message}
            future.release()
            row['attempts'] = attempts[spec.run_id]
            row['finished_at'] = time.strftime('%Y-%m-%dT%H:%M:%S%z')
            write_row(out, row)
            finished += 1
            elapsed = time.monotonic() - start
            eta = elapsed / finished * (len(todo) - finished)
            state = 'ok' if row['status'] == 'ok' else 'FAILED'
            wall = f', {row["wall_s"]:.1f} s' if row['status'] == 'ok' else ''
            _log(f'rins sweep: {finished}/{len(todo)} done ({failed} failed)  elapsed '
                 f'{elapsed:.0f} s  ETA {eta:.0f} s  | {spec.label} {state}{wall}')
    finally:
        client.close()
        if not args.scheduler and client.cluster is not None:
            client.cluster.close()
    return finished, failed, time.monotonic() - start
