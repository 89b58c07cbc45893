"""Run a sweep's tasks on a Dask cluster, retry a failing run once, store rows as they come."""

import argparse
from collections.abc import Callable, Sequence
import os
from pathlib import Path
import sys
import time
from typing import Any

from rins_bringup import allocator
from rins_bringup.sweep.plan import RunSpec
from rins_bringup.sweep.store import read_rows, write_row
from rins_bringup.sweep.task import run_group_task, run_task
from rins_core.batch import RunConfig, same_truth

MAX_ATTEMPTS = 2
"""A failing run is tried this many times (once, then one retry) before it is recorded."""

MAX_GROUP = 10
"""Most runs with a filter one task steps together on one truth: they keep their error
series (27 MB per 72 h run at 1 Hz), so a group of 10 stays within the 400 MiB a process may
take."""

MAX_REDUCED_GROUP = 20
"""Most runs without a filter one task steps together: they reduce their series as they go
(kilobytes per run, :func:`rins_core.batch.run_batch_group_reduced`), so the group's size
only bounds one task's length; 20 lets the 20 seeds of a mounting share one truth."""


def truth_groups(specs: Sequence[RunSpec], workers: int) -> list[list[RunSpec]]:
    """
    The runs in groups that share their truth, split so that every worker has work.

    Runs that differ only in seed (and drawn errors) have the same truth
    (:func:`rins_core.batch.same_truth`): one task computes it once for its group. A group
    holds at most ``ceil(runs / workers)`` runs (no worker idles while another has two
    groups' share) and at most :data:`MAX_REDUCED_GROUP` (runs without a filter) or
    :data:`MAX_GROUP` (runs with one: each keeps its error series in memory until the
    group ends).
    """
    groups: list[list[RunSpec]] = []
    for spec in specs:
        for group in groups:
            if same_truth(group[0].config, spec.config):
                group.append(spec)
                break
        else:
            groups.append([spec])
    share = -(-len(specs) // max(workers, 1))
    split = []
    for group in groups:
        reduced = all(s.config.nav_filter is None for s in group)
        most = MAX_REDUCED_GROUP if reduced else MAX_GROUP
        size = max(1, min(most, share))
        split.extend(group[i:i + size] for i in range(0, len(group), size))
    return split


def _base_row(spec: RunSpec) -> dict[str, Any]:
    return {'run_id': spec.run_id, **spec.key(),
            'scheme_name': spec.config.turntable.scheme.name}


WORKER_MALLOC = allocator.ENVIRONMENT
"""glibc's allocator settings of the local cluster's workers (:mod:`rins_bringup.allocator`).
Dask gives its workers ``MALLOC_TRIM_THRESHOLD_=65536`` (to hand freed memory back), which
also pins the mmap threshold at 128 KiB: every chunk's temporaries of a few MB were mapped and
unmapped again, about 33 page faults per 1000 samples of a run (measured: 141 000 minor faults
and 0.2 s of system time for 4 runs of 3 h, against 6 400 and 0.01 s with thresholds of 32
MiB and 64 MiB)."""


def _start_client(args: argparse.Namespace) -> Any:
    import dask
    from distributed import Client, LocalCluster

    if args.scheduler:
        return Client(args.scheduler)
    workers = args.workers or os.cpu_count() or 1
    # The nannies read it as they start and set it before they spawn their worker.
    environ = {**dask.config.get('distributed.nanny.pre-spawn-environ', {}), **WORKER_MALLOC}
    with dask.config.set({'distributed.nanny.pre-spawn-environ': environ}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
    return Client(cluster)


def _log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def execute_sweep(args: argparse.Namespace, runs: Sequence[RunSpec], out: Path, *,
                  task: Callable[[RunConfig], dict[str, Any]] = run_task,
                  share_truth: bool = True) -> tuple[int, int, float]:
    """
    Submit the runs not yet done to the cluster and store each row as it finishes.

    ``task`` runs one configuration on a worker and returns its row's figures (the
    default is the simulation; a test may give one that fails). With the default and
    ``share_truth``, the runs that share their truth go to the workers in groups
    (:func:`truth_groups`, :func:`~rins_bringup.sweep.task.run_group_task`); a run that
    fails in its group is retried alone.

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
        groups: dict[str, list[RunSpec]] = {}

        def submit(spec: RunSpec) -> Any:
            attempts[spec.run_id] = attempts.get(spec.run_id, 0) + 1
            key = f'rins-run-{spec.run_id}-{attempts[spec.run_id]}'
            by_key[key] = spec
            return client.submit(task, spec.config, key=key, pure=False)

        def submit_group(specs: list[RunSpec]) -> Any:
            if len(specs) == 1:
                return submit(specs[0])
            for spec in specs:
                attempts[spec.run_id] = attempts.get(spec.run_id, 0) + 1
            key = f'rins-group-{specs[0].run_id}-{len(specs)}'
            groups[key] = specs
            return client.submit(run_group_task, [s.config for s in specs], key=key,
                                 pure=False)

        batches = truth_groups(todo, cores) if share_truth and task is run_task \
            else [[s] for s in todo]
        pending = as_completed([submit_group(specs) for specs in batches])
        for future in pending:
            if future.key in groups:
                specs = groups.pop(future.key)
                try:
                    outcomes: list[Any] = future.result()
                except Exception as exc:  # noqa: BLE001 - the whole task failed: run alone
                    outcomes = [f'{type(exc).__name__}: {exc}'] * len(specs)
                future.release()
            else:
                specs = [by_key[future.key]]
                try:
                    outcomes = [future.result()]
                except Exception as exc:  # noqa: BLE001 - any task failure is recorded
                    outcomes = [f'{type(exc).__name__}: {exc}']
                future.release()
            for spec, outcome in zip(specs, outcomes, strict=True):
                if isinstance(outcome, dict):
                    row = {**_base_row(spec), **outcome, 'status': 'ok', 'error': None}
                else:
                    message = str(outcome)
                    if attempts[spec.run_id] < MAX_ATTEMPTS:
                        _log(f'rins sweep: {spec.label} failed ({message}); retrying')
                        pending.add(submit(spec))
                        continue
                    failed += 1
                    row = {**_base_row(spec), 'status': 'failed', 'error': message}
                finished += 1
                _store(out, row, attempts[spec.run_id], spec, start, finished, len(todo),
                       failed)
    finally:
        client.close()
        if not args.scheduler and client.cluster is not None:
            client.cluster.close()
    return finished, failed, time.monotonic() - start


def _store(out: Path, row: dict[str, Any], attempts: int, spec: RunSpec, start: float,
           finished: int, total: int, failed: int) -> None:
    """Write a finished run's row and log the progress (``finished`` includes it)."""
    row['attempts'] = attempts
    row['finished_at'] = time.strftime('%Y-%m-%dT%H:%M:%S%z')
    write_row(out, row)
    elapsed = time.monotonic() - start
    eta = elapsed / finished * (total - finished)
    state = 'ok' if row['status'] == 'ok' else 'FAILED'
    wall = f', {row["wall_s"]:.1f} s' if row['status'] == 'ok' else ''
    _log(f'rins sweep: {finished}/{total} done ({failed} failed)  elapsed '
         f'{elapsed:.0f} s  ETA {eta:.0f} s  | {spec.label} {state}{wall}')
