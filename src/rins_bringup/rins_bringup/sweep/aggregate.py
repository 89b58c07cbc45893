"""Statistics over the seeds of each configuration, the aggregate table and its figures."""

from collections.abc import Iterable, Mapping, Sequence
import math
from pathlib import Path
from typing import Any

import numpy as np

from rins_bringup.plots import plot_envelopes, plot_final_errors
from rins_bringup.sweep.store import read_rows, write_results_table
from rins_core.imu_model import ERROR_DRAWS

# Figures of the aggregate table: signed final errors and the magnitude of the largest.
AGGREGATE_FIGURES: tuple[tuple[str, str], ...] = (
    ('lat_error_final_nmi', 'latitude error at the end (signed)'),
    ('lat_error_max_abs_nmi', 'latitude error, largest magnitude'),
    ('lon_error_final_nmi', 'longitude error at the end (signed)'),
    ('lon_error_max_abs_nmi', 'longitude error, largest magnitude'),
)
GROUP_COLUMNS = ('scheme', 'mount', 'errors', 'error_draw', 'hours', 'rate_hz', 'start',
                 'align_minutes')
# Rows stored before error draws (before --start) existed have none: fixed (from the truth).
_COLUMN_DEFAULTS: dict[str, Any] = {'error_draw': 'fixed', 'start': 'truth',
                                    'align_minutes': 0.0}
STAT_COLUMNS = ('n', 'mean', 'std', 'p5', 'p50', 'p95')


def group_key(row: Mapping[str, Any]) -> tuple[Any, ...]:
    return tuple(row.get(c, _COLUMN_DEFAULTS[c]) if c in _COLUMN_DEFAULTS else row[c]
                 for c in GROUP_COLUMNS)


Rows = list[Mapping[str, Any]]


def group_rows(rows: Iterable[Mapping[str, Any]]) -> dict[tuple[Any, ...], Rows]:
    """The ``ok`` rows by configuration (:data:`GROUP_COLUMNS`), draws in ERROR_DRAWS order."""
    groups: dict[tuple[Any, ...], Rows] = {}
    for row in rows:
        if row['status'] == 'ok':
            groups.setdefault(group_key(row), []).append(row)
    draw = GROUP_COLUMNS.index('error_draw')
    # The rows come by scheme and mount; within those, the draws in their usual order.
    order = {key: i for i, key in enumerate(groups)}
    first = {key[:draw]: order[key] for key in reversed(list(groups))}
    return dict(sorted(groups.items(), key=lambda item: (
        first[item[0][:draw]], ERROR_DRAWS.index(item[0][draw]), order[item[0]])))


def _figure(row: Mapping[str, Any], name: str) -> float:
    if name.endswith('_max_abs_nmi'):
        return abs(float(row[name.replace('_max_abs_', '_max_')]))
    return float(row[name])


def aggregate(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """
    Statistics over seeds per configuration (scheme, mount, errors, error draw, hours, rate).

    One row per configuration and figure of :data:`AGGREGATE_FIGURES`: ``n`` runs, mean,
    sample standard deviation (``ddof=1``; NaN for one run) and the 5th, 50th and 95th
    percentiles (linear interpolation), in nautical miles.
    """
    table = []
    for key, members in group_rows(rows).items():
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
    lines = [f'{"scheme":10s} {"mount":14s} {"draw":8s} {"figure [nmi]":24s} {"n":>4s} '
             + ' '.join(f'{c:>9s}' for c in STAT_COLUMNS[1:])]
    previous = None
    for r in table:
        group = group_key(r)
        if previous is not None and group != previous:
            lines.append('')
        previous = group
        figure = r['figure'].replace('_error_', ' ').replace('_nmi', '')
        lines.append(f'{Path(r["scheme"]).stem:10s} {r["mount"]:14s} {r["error_draw"]:8s} '
                     f'{figure:24s} '
                     f'{r["n"]:4d} ' + ' '.join(f'{r[c]:9.4f}' for c in STAT_COLUMNS[1:]))
    return '\n'.join(lines)


def write_aggregate_csv(path: Path, table: Sequence[Mapping[str, Any]]) -> None:
    """The aggregate table as CSV (full float precision)."""
    import csv

    with path.open('w', newline='') as stream:
        writer = csv.DictWriter(stream, fieldnames=[*GROUP_COLUMNS, 'figure', *STAT_COLUMNS])
        writer.writeheader()
        writer.writerows(table)


def config_label(key: tuple[Any, ...], groups: Iterable[tuple[Any, ...]]) -> str:
    """Scheme and mount, plus whichever of errors, draw, hours, rate differ between groups."""
    scheme, mount, errors, draw, hours, rate, start, align_minutes = key
    label = f'{Path(scheme).stem}\n{mount.replace("_", "-")}'
    others = list(groups)
    if len({(g[6], g[7]) for g in others}) > 1:
        label += f'\n{start}' + (f' {align_minutes:g} min' if start == 'align' else '')
    if len({g[2] for g in others}) > 1:
        label += f'\nerrors {errors}'
    if len({g[3] for g in others}) > 1:
        label += f'\ndraw {draw}'
    if len({(g[4], g[5]) for g in others}) > 1:
        label += f'\n{hours:g} h, {rate:g} Hz'
    return label


def _title(rows: Sequence[Mapping[str, Any]]) -> str:
    ok = [r for r in rows if r['status'] == 'ok']
    seeds = sorted({r['seed'] for r in ok})
    hours = sorted({r['hours'] for r in ok})
    errors = sorted({r['errors'] for r in ok})
    draws = sorted({group_key(r)[GROUP_COLUMNS.index('error_draw')] for r in ok},
                   key=ERROR_DRAWS.index)
    starts = sorted({f'align {k[7]:g} min' if k[6] == 'align' else 'truth'
                     for k in map(group_key, ok)})
    seed_text = f'seeds {seeds[0]}-{seeds[-1]}' if seeds else 'no runs'
    return (f'rins sweep: {len(ok)} runs, {seed_text}, '
            f'{", ".join(f"{h:g}" for h in hours)} h, errors {", ".join(errors)}, '
            f'error draw {", ".join(draws)}, start {", ".join(starts)}')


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
        groups = group_rows(rows)
        plot_final_errors(groups, out / 'final_errors.png', title=_title(rows),
                          label=config_label)
        plot_envelopes(groups, out / 'envelopes.png', title=_title(rows), label=config_label)
        written += ['final_errors.png', 'envelopes.png']
    print(f'\nwritten: {out}/' + ', '.join(written))
    return len(failed)
