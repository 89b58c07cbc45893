"""
``rins sweep``: Monte Carlo and scheme sweeps as tasks on ``dask.distributed``.

Every run of the sweep (one scheme, mounting and seed) is one batch simulation through the
code of ``rins simulate`` (:func:`simulate_summary`: ``build_run_config``, then
``batch_cli.execute_run``, then ``report.summary_dict``), submitted as a task to a Dask
cluster: a :class:`~distributed.LocalCluster` on this machine by default (one process per
core, one thread each), or an existing cluster with ``--scheduler ADDRESS``. The configurations
are built and validated on the client, before anything is submitted, and go to the workers as
pickled :class:`~rins_core.batch.RunConfig` objects, so workers need the code, not the files.

Results store, under ``--out DIR``:

- ``runs/<run_id>.parquet``: one row per run, written as the run finishes. ``run_id`` hashes
  the run's key (scheme, mount, errors, seed, hours, rate_hz and the SHA-256 of the params
  file and of a scheme file), so re-running the same sweep skips the runs that finished
  ``ok`` and an interrupted sweep resumes. Failed runs are run again on the next sweep.
- ``results.parquet``: all rows together (rewritten at the end and by ``--aggregate-only``).
- ``aggregate.csv``, ``final_errors.png``, ``envelopes.png``: statistics and plots.

A run that fails is resubmitted once; if it fails again it is recorded with ``status`` =
``failed``, its error text and ``attempts`` = 2, and the sweep carries on.

Fault injection (for tests): the environment variable ``RINS_SWEEP_FAULT``, read on the client,
is a comma list of ``scheme/mount/seed`` runs whose task raises :class:`InjectedFaultError` on the
worker at every attempt.
"""

import argparse
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
import hashlib
import json
import math
import os
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np

from rins_bringup.batch_cli import EXIT_USAGE, MOUNTS, execute_run
from rins_bringup.report import summary_dict
from rins_bringup.run_config import RunOptions, build_run_config, effective_parameters
from rins_core.batch import RunConfig, RunResult
from rins_core.params import ConfigError
from rins_core.units import HOUR

FAULT_ENV = 'RINS_SWEEP_FAULT'
EXIT_INTERRUPTED = 130
MAX_ATTEMPTS = 2
"""A failing run is tried this many times (once, then one retry) before it is recorded."""

SERIES_STEP_S = 600.0
"""Spacing of the decimated |lat| and |lon| error series kept per run (10 min)."""
MIN_SERIES_POINTS = 20
"""Short runs keep at least this many series points (spacing shrinks accordingly)."""

AXES = ('e', 'n', 'u')
# Figures of the aggregate table: signed final errors and the magnitude of the largest.
AGGREGATE_FIGURES: tuple[tuple[str, str], ...] = (
    ('lat_error_final_nmi', 'latitude error at the end (signed)'),
    ('lat_error_max_abs_nmi', 'latitude error, largest magnitude'),
    ('lon_error_final_nmi', 'longitude error at the end (signed)'),
    ('lon_error_max_abs_nmi', 'longitude error, largest magnitude'),
)
GROUP_COLUMNS = ('scheme', 'mount', 'errors', 'hours', 'rate_hz')
STAT_COLUMNS = ('n', 'mean', 'std', 'p5', 'p50', 'p95')


class SweepError(Exception):
    """A bad sweep option or results folder; reported with exit status 2."""


class InjectedFaultError(RuntimeError):
    """The failure ``RINS_SWEEP_FAULT`` asks for (tests of the failure path)."""


def simulate_summary(config_path: str | Path | None, options: RunOptions) -> dict[str, Any]:
    """
    One batch run as ``rins simulate --no-bag`` does it, returning its summary.

    Parameters
    ----------
    config_path : params file or None (built-in defaults)
    options : the command-line overrides

    Returns
    -------
    dict, :func:`rins_bringup.report.summary_dict` of the run
    """
    return summary_dict(execute_run(build_run_config(config_path, options), None, False))


# ---------------------------------------------------------------------------- the runs


@dataclass(frozen=True)
class RunSpec:
    """
    One run of the sweep: its key, the validated configuration and its store file name.

    Attributes
    ----------
    scheme : str, the --schemes entry (built-in name or scheme file)
    mount : str
    errors : str, the effective ``imu_sim_node.errors``
    seed : int
    hours, rate_hz : float, effective duration and IMU rate
    config_sha256 : str, hash of the params file and scheme file ('' when neither)
    config : RunConfig
    """

    scheme: str
    mount: str
    errors: str
    seed: int
    hours: float
    rate_hz: float
    config_sha256: str
    config: RunConfig

    def key(self) -> dict[str, Any]:
        """The fields that identify the run in the store."""
        return {'scheme': self.scheme, 'mount': self.mount, 'errors': self.errors,
                'seed': self.seed, 'hours': self.hours, 'rate_hz': self.rate_hz,
                'config_sha256': self.config_sha256}

    @property
    def run_id(self) -> str:
        """A stable name of the key: 20 hex digits of its SHA-256."""
        text = json.dumps(self.key(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    @property
    def label(self) -> str:
        """``scheme/mount/seed``, as used by ``RINS_SWEEP_FAULT``."""
        return f'{self.scheme}/{self.mount}/{self.seed}'


def parse_list(text: str, *, option: str) -> list[str]:
    """A comma list without empty or repeated items."""
    items = [item.strip() for item in text.split(',')]
    if not all(items):
        raise SweepError(f'{option} {text!r}: empty item in the comma list')
    if len(set(items)) != len(items):
        raise SweepError(f'{option} {text!r}: an item is repeated')
    return items


def parse_seeds(text: str) -> list[int]:
    """Seeds from ``'1-100'``, ``'7'`` or ``'1,3,10-12'`` (ranges inclusive), in order."""
    seeds: list[int] = []
    for item in parse_list(text, option='--seeds'):
        first, dash, last = item.partition('-')
        try:
            lo = int(first)
            hi = int(last) if dash else lo
        except ValueError:
            raise SweepError(f'--seeds {text!r}: {item!r} is not a seed or a range '
                             'FIRST-LAST of non-negative integers') from None
        if lo < 0 or hi < lo:
            raise SweepError(f'--seeds {text!r}: {item!r}: allowed: 0 <= FIRST <= LAST')
        seeds.extend(range(lo, hi + 1))
    if len(set(seeds)) != len(seeds):
        raise SweepError(f'--seeds {text!r}: a seed is given twice')
    return seeds


def _file_sha256(paths: Iterable[str | Path]) -> str:
    digest = hashlib.sha256()
    for path in paths:
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


def _run_options(args: argparse.Namespace, scheme: str, mount: str, seed: int) -> RunOptions:
    return RunOptions(scheme=scheme, mount=mount, errors=args.errors, seed=seed,
                      hours=args.hours, rate_hz=args.rate_hz)


def plan_runs(args: argparse.Namespace) -> list[RunSpec]:
    """
    Validate every option and build every run's configuration, before any work starts.

    Raises
    ------
    SweepError
        Naming the option (or the scheme and mounting whose configuration is bad).
    """
    schemes = parse_list(args.schemes, option='--schemes')
    mounts = parse_list(args.mounts, option='--mounts')
    seeds = parse_seeds(args.seeds)
    if args.workers is not None and args.workers < 1:
        raise SweepError(f'--workers = {args.workers}: allowed: >= 1')
    if args.workers is not None and args.scheduler:
        raise SweepError('--workers: only for the local cluster; an existing cluster '
                         '(--scheduler) has its own workers')
    if args.config is not None and not Path(args.config).is_file():
        raise SweepError(f'--config {args.config!r}: no such file')
    runs = []
    for scheme in schemes:
        files = [f for f in (args.config, scheme) if f is not None and Path(f).is_file()]
        sha = _file_sha256(files) if files else ''
        for mount in mounts:
            where = f'--schemes {scheme} with --mounts {mount}'
            try:
                errors = str(effective_parameters(
                    args.config, _run_options(args, scheme, mount, seeds[0]))
                    ['imu_sim_node']['errors'])
                configs = [build_run_config(args.config, _run_options(args, scheme, mount, s))
                           for s in seeds]
            except ConfigError as exc:
                raise SweepError(f'{where}: {exc}') from None
            runs.extend(RunSpec(scheme=scheme, mount=mount, errors=errors, seed=c.seed,
                                hours=c.duration_s / HOUR, rate_hz=c.rate_hz,
                                config_sha256=sha, config=c) for c in configs)
    return runs


# ---------------------------------------------------------------------------- the task


def _flatten(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Summary figures as scalar columns: ``x_error_rms_arcsec[0]`` is ``x_error_rms_e_arcsec``."""
    out: dict[str, Any] = {}
    for key, value in summary.items():
        if isinstance(value, list):
            name, _, unit = key.rpartition('_')
            for axis, v in zip(AXES, value, strict=True):
                out[f'{name}_{axis}_{unit}'] = float(v)
        else:
            out[key] = value
    return out


def decimated_series(result: RunResult) -> dict[str, list[float]]:
    """
    The |lat| and |lon| error series every :data:`SERIES_STEP_S` (nmi), with times in hours.

    The last output sample is always kept; runs too short for :data:`MIN_SERIES_POINTS` at
    that spacing keep that many points.
    """
    t = result.time
    n = t.shape[0]
    dt = float(t[1] - t[0]) if n > 1 else 1.0
    every = max(1, round(SERIES_STEP_S / dt))
    if n // every < MIN_SERIES_POINTS:
        every = max(1, n // MIN_SERIES_POINTS)
    index = np.arange(every - 1, n, every)
    if index.size == 0 or index[-1] != n - 1:
        index = np.append(index, n - 1)
    return {'series_t_h': (t[index] / HOUR).tolist(),
            'series_lat_abs_nmi': np.abs(result.errors.lat_nmi[index]).tolist(),
            'series_lon_abs_nmi': np.abs(result.errors.lon_nmi[index]).tolist()}


def run_task(config: RunConfig, *, fault: bool = False) -> dict[str, Any]:
    """
    The worker's side of one run: the ``rins simulate`` pipeline, then the figures.

    Returns
    -------
    dict, the flattened summary figures and the decimated error series
    """
    if fault:
        raise InjectedFaultError(f'fault injected by {FAULT_ENV}')
    result = execute_run(config, None, False)
    return {**_flatten(summary_dict(result)), **decimated_series(result)}


# ---------------------------------------------------------------------------- the store


def _schema() -> Any:
    import pyarrow as pa

    floats = [
        *(f'{q}_error_{s}_{u}' for q, u in (('lat', 'nmi'), ('lon', 'nmi'))
          for s in ('final', 'max', 'rms')),
        *(f'{q}_error_{s}_{a}_{u}' for q, u in (('attitude', 'arcsec'), ('velocity', 'mps'))
          for s in ('final', 'max', 'rms') for a in AXES),
        *(f'{q}_error_{s}_arcsec' for q in ('heading', 'pitch', 'roll')
          for s in ('final', 'max', 'rms')),
        'velocity_error_rms_horizontal_mps', 'microseconds_per_sample',
    ]
    return pa.schema([
        ('run_id', pa.string()), ('scheme', pa.string()), ('scheme_name', pa.string()),
        ('mount', pa.string()), ('errors', pa.string()), ('seed', pa.int64()),
        ('hours', pa.float64()), ('rate_hz', pa.float64()), ('config_sha256', pa.string()),
        ('status', pa.string()), ('error', pa.string()), ('attempts', pa.int64()),
        ('samples', pa.int64()), ('wall_s', pa.float64()), ('finished_at', pa.string()),
        *((name, pa.float64()) for name in floats),
        ('series_t_h', pa.list_(pa.float64())),
        ('series_lat_abs_nmi', pa.list_(pa.float64())),
        ('series_lon_abs_nmi', pa.list_(pa.float64())),
    ])


def write_row(folder: Path, row: Mapping[str, Any]) -> Path:
    """Write one run's row as ``runs/<run_id>.parquet`` (atomically: temp file, rename)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema()
    table = pa.Table.from_pylist([{name: row.get(name) for name in schema.names}],
                                 schema=schema)
    path = folder / 'runs' / f'{row["run_id"]}.parquet'
    partial = path.with_suffix('.parquet.partial')
    pq.write_table(table, partial)
    os.replace(partial, path)
    return path


def read_rows(folder: Path) -> list[dict[str, Any]]:
    """Every stored run row under ``folder/runs/``, by scheme, mount (traditional first), seed."""
    import pyarrow.parquet as pq

    rows = []
    for path in sorted((folder / 'runs').glob('*.parquet')):
        rows.extend(pq.read_table(path).to_pylist())
    order = {m: i for i, m in enumerate(MOUNTS)}
    rows.sort(key=lambda r: (r['scheme'], order.get(r['mount'], len(order)), r['mount'],
                             r['errors'], r['hours'], r['rate_hz'], r['seed']))
    return rows


def write_results_table(folder: Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """The consolidated ``results.parquet`` (all runs, one row each)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = _schema()
    path = folder / 'results.parquet'
    pq.write_table(pa.Table.from_pylist([dict(r) for r in rows], schema=schema), path)
    return path


# ---------------------------------------------------------------------------- the sweep


def _fault_labels() -> set[str]:
    text = os.environ.get(FAULT_ENV, '')
    return {item.strip() for item in text.split(',') if item.strip()}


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


def execute_sweep(args: argparse.Namespace, runs: Sequence[RunSpec], out: Path
                  ) -> tuple[int, int, float]:
    """
    Submit the runs not yet done to the cluster and store each row as it finishes.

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
    faults = _fault_labels()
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
            return client.submit(run_task, spec.config, fault=spec.label in faults,
                                 key=key, pure=False)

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


# ---------------------------------------------------------------------------- aggregates


def _group_key(row: Mapping[str, Any]) -> tuple[Any, ...]:
    return tuple(row[c] for c in GROUP_COLUMNS)


def _groups(rows: Iterable[Mapping[str, Any]]) -> dict[tuple[Any, ...], list[Mapping[str, Any]]]:
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for row in rows:
        if row['status'] == 'ok':
            groups.setdefault(_group_key(row), []).append(row)
    return groups


def _figure(row: Mapping[str, Any], name: str) -> float:
    if name.endswith('_max_abs_nmi'):
        return abs(float(row[name.replace('_max_abs_', '_max_')]))
    return float(row[name])


def aggregate(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """
    Statistics over seeds per configuration (scheme, mount, errors, hours, rate).

    One row per configuration and figure of :data:`AGGREGATE_FIGURES`: ``n`` runs, mean,
    sample standard deviation (``ddof=1``; NaN for one run) and the 5th, 50th and 95th
    percentiles (linear interpolation), in nautical miles.
    """
    table = []
    for key, members in _groups(rows).items():
        for name, _ in AGGREGATE_FIGURES:
            v = np.array([_figure(r, name) for r in members])
            p5, p50, p95 = np.percentile(v, [5.0, 50.0, 95.0])
            table.append({**dict(zip(GROUP_COLUMNS, key, strict=True)), 'figure': name,
                          'n': int(v.size), 'mean': float(v.mean()),
                          'std': float(v.std(ddof=1)) if v.size > 1 else math.nan,
                          'p5': float(p5), 'p50': float(p50), 'p95': float(p95)})
    return table


def format_aggregate(table: Sequence[Mapping[str, Any]]) -> str:
    """The human aggregate table."""
    lines = [f'{"scheme":10s} {"mount":14s} {"figure [nmi]":24s} {"n":>4s} '
             + ' '.join(f'{c:>9s}' for c in STAT_COLUMNS[1:])]
    previous = None
    for r in table:
        group = _group_key(r)
        if previous is not None and group != previous:
            lines.append('')
        previous = group
        figure = r['figure'].replace('_error_', ' ').replace('_nmi', '')
        lines.append(f'{Path(r["scheme"]).stem:10s} {r["mount"]:14s} {figure:24s} '
                     f'{r["n"]:4d} ' + ' '.join(f'{r[c]:9.4f}' for c in STAT_COLUMNS[1:]))
    return '\n'.join(lines)


def write_aggregate_csv(path: Path, table: Sequence[Mapping[str, Any]]) -> None:
    """The aggregate table as CSV (full float precision)."""
    import csv

    with path.open('w', newline='') as stream:
        writer = csv.DictWriter(stream, fieldnames=[*GROUP_COLUMNS, 'figure', *STAT_COLUMNS])
        writer.writeheader()
        writer.writerows(table)


def _config_label(key: tuple[Any, ...], groups: Iterable[tuple[Any, ...]]) -> str:
    """Scheme and mount, plus whichever of errors, hours, rate differ between groups."""
    scheme, mount, errors, hours, rate = key
    label = f'{Path(scheme).stem}\n{mount.replace("_", "-")}'
    others = list(groups)
    if len({g[2] for g in others}) > 1:
        label += f'\nerrors {errors}'
    if len({(g[3], g[4]) for g in others}) > 1:
        label += f'\n{hours:g} h, {rate:g} Hz'
    return label


_MOUNT_COLORS = {'traditional': 'tab:red', 'body_diagonal': 'tab:blue'}
_EXTRA_COLORS = ('tab:green', 'tab:purple', 'tab:orange', 'tab:brown', 'tab:olive', 'tab:cyan')


def _colors(keys: Sequence[tuple[Any, ...]]) -> list[str]:
    if len({k[0] for k in keys}) == 1 and len(set(keys)) == len(keys) \
            and all(k[1] in _MOUNT_COLORS for k in keys):
        return [_MOUNT_COLORS[k[1]] for k in keys]
    palette = [*_MOUNT_COLORS.values(), *_EXTRA_COLORS]
    return [palette[i % len(palette)] for i in range(len(keys))]


def plot_final_errors(rows: Iterable[Mapping[str, Any]], path: Path, *, title: str) -> None:
    """Box plots of the final latitude and longitude error per configuration, every run a dot."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    groups = _groups(rows)
    keys = list(groups)
    labels = [_config_label(k, keys) for k in keys]
    colors = _colors(keys)
    rng = np.random.default_rng(0)  # horizontal jitter of the dots only
    fig, axes = plt.subplots(1, 2, figsize=(max(8.0, 2.2 * len(keys) + 4), 5.5))
    for ax, name, what in ((axes[0], 'lat_error_final_nmi', 'latitude'),
                           (axes[1], 'lon_error_final_nmi', 'longitude')):
        data = [np.array([float(r[name]) for r in groups[k]]) for k in keys]
        boxes = ax.boxplot(data, widths=0.5, whis=(5, 95), showfliers=False,
                           patch_artist=True, medianprops={'color': 'black'})
        for patch, color in zip(boxes['boxes'], colors, strict=True):
            patch.set_facecolor(color)
            patch.set_alpha(0.25)
        for i, (values, color) in enumerate(zip(data, colors, strict=True), start=1):
            x = i + rng.uniform(-0.12, 0.12, values.size)
            ax.scatter(x, values, s=18, color=color, alpha=0.85, zorder=3,
                       edgecolors='white', linewidths=0.4)
        ax.set_xticks(range(1, len(keys) + 1), labels)
        ax.axhline(0.0, color='black', lw=0.6)
        ax.set_title(f'final {what} error ({len(data[0]) if data else 0} seeds per box)')
        ax.set_ylabel('nmi')
        ax.grid(axis='y', alpha=0.3)
    fig.suptitle(title + '\nbox: 25-75 %, median line, whiskers 5-95 %; dots: runs')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_envelopes(rows: Iterable[Mapping[str, Any]], path: Path, *, title: str) -> None:
    """Mean and 5-95 % band of |lat| and |lon| error against time, per configuration."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    groups = _groups(rows)
    keys = list(groups)
    colors = _colors(keys)
    fig, axes = plt.subplots(2, 1, figsize=(12, 8.5), sharex=True)
    for ax, name, what in ((axes[0], 'series_lat_abs_nmi', '|latitude error|'),
                           (axes[1], 'series_lon_abs_nmi', '|longitude error|')):
        for key, color in zip(keys, colors, strict=True):
            members = groups[key]
            t = np.asarray(members[0]['series_t_h'])
            # Runs of one group share their output times; interpolate in case they do not.
            stack = np.array([np.interp(t, r['series_t_h'], r[name]) for r in members])
            p5, p95 = np.percentile(stack, [5.0, 95.0], axis=0)
            label = _config_label(key, keys).replace('\n', ', ')
            ax.fill_between(t, p5, p95, color=color, alpha=0.12, lw=0)
            ax.plot(t, p95, color=color, lw=0.7, ls='--')
            ax.plot(t, stack.mean(axis=0), color=color, lw=1.8,
                    label=f'{label}: mean; band 5-95 %, dashed 95 % ({len(members)} runs)')
        ax.set_title(what)
        ax.set_ylabel('nmi')
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
        ax.legend(loc='upper left', fontsize=9)
    axes[1].set_xlabel('time [h]')
    axes[1].set_xlim(left=0.0)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _title(rows: Sequence[Mapping[str, Any]]) -> str:
    ok = [r for r in rows if r['status'] == 'ok']
    seeds = sorted({r['seed'] for r in ok})
    hours = sorted({r['hours'] for r in ok})
    errors = sorted({r['errors'] for r in ok})
    seed_text = f'seeds {seeds[0]}-{seeds[-1]}' if seeds else 'no runs'
    return (f'rins sweep: {len(ok)} runs, {seed_text}, '
            f'{", ".join(f"{h:g}" for h in hours)} h, errors {", ".join(errors)}')


def write_aggregates(out: Path) -> int:
    """Consolidate the store, print the aggregate table and write CSV and plots."""
    rows = read_rows(out)
    write_results_table(out, rows)
    table = aggregate(rows)
    failed = [r for r in rows if r['status'] != 'ok']
    print(_title(rows))
    print(format_aggregate(table))
    if failed:
        print(f'\n{len(failed)} failed runs:')
        for r in failed:
            print(f'  {r["scheme"]}/{r["mount"]}/{r["seed"]}: {r["error"]}')
    write_aggregate_csv(out / 'aggregate.csv', table)
    written = ['results.parquet', 'aggregate.csv']
    if table:
        plot_final_errors(rows, out / 'final_errors.png', title=_title(rows))
        plot_envelopes(rows, out / 'envelopes.png', title=_title(rows))
        written += ['final_errors.png', 'envelopes.png']
    print(f'\nwritten: {out}/' + ', '.join(written))
    return len(failed)


# ---------------------------------------------------------------------------- the command


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--schemes', help='comma list of built-in scheme names or scheme '
                        'YAML files (required unless --aggregate-only)')
    parser.add_argument('--mounts', default=','.join(MOUNTS),
                        help='comma list of mountings (default traditional,body_diagonal)')
    parser.add_argument('--seeds', help="seeds: '1-100', '7' or '1,3,10-12' (required "
                        'unless --aggregate-only)')
    parser.add_argument('--hours', type=float, help='simulated hours per run (default 72)')
    parser.add_argument('--errors', help='IMU errors, as for rins simulate (default all)')
    parser.add_argument('--rate-hz', type=float, help='IMU sample rate (default 100)')
    parser.add_argument('--config', metavar='FILE',
                        help='params file (the --params-file format of the nodes)')
    parser.add_argument('--scheduler', metavar='ADDRESS',
                        help='submit to this existing Dask scheduler (e.g. tcp://host:8786) '
                        'instead of starting a local cluster')
    parser.add_argument('--workers', type=int,
                        help='worker processes of the local cluster (default: the cores)')
    parser.add_argument('--out', metavar='DIR', required=True,
                        help='results folder; re-running into it skips finished runs')
    parser.add_argument('--aggregate-only', action='store_true',
                        help='recompute the aggregate table and plots of DIR; run nothing')


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    try:
        if args.aggregate_only:
            if not (out / 'runs').is_dir():
                raise SweepError(f'--out {args.out!r}: no runs/ folder to aggregate')
            runs: list[RunSpec] = []
        else:
            for option in ('schemes', 'seeds'):
                if not getattr(args, option):
                    raise SweepError(f'--{option} is required (unless --aggregate-only)')
            if not out.parent.is_dir():
                raise SweepError(f'--out {args.out!r}: the parent folder does not exist')
            if out.exists() and not out.is_dir():
                raise SweepError(f'--out {args.out!r}: exists and is not a folder')
            runs = plan_runs(args)
    except SweepError as exc:
        print(f'rins sweep: error: {exc}', file=sys.stderr)
        return EXIT_USAGE
    if not args.aggregate_only:
        (out / 'runs').mkdir(parents=True, exist_ok=True)
        try:
            executed, failed, wall = execute_sweep(args, runs, out)
        except KeyboardInterrupt:
            stored = len(read_rows(out))
            _log(f'rins sweep: interrupted; {stored} of {len(runs)} runs are stored in {out}; '
                 'run the same command again to resume')
            return EXIT_INTERRUPTED
        if executed:
            _log(f'rins sweep: {executed} runs in {wall:.1f} s wall '
                 f'({wall / executed:.2f} s per run), {failed} failed')
    return 1 if write_aggregates(out) else 0
