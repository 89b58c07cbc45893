"""The results store of a sweep: one Parquet row per run under ``runs/``, and the whole table."""

from collections.abc import Mapping, Sequence
import os
from pathlib import Path
from typing import Any

from rins_bringup.batch_cli import MOUNTS
from rins_bringup.cli_support import RunFailedError
from rins_bringup.report import TRUE_ERROR_COLUMNS
from rins_bringup.sweep.task import AXES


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
        # Runs with --start align: the alignment's figures at its end (else empty).
        'align_minutes', 'alignment_heading_error_arcsec', 'alignment_level_error_e_arcsec',
        'alignment_level_error_n_arcsec', 'alignment_heading_sigma_arcsec',
        # The run's bias, scale factor and installation errors (drawn or fixed).
        *TRUE_ERROR_COLUMNS,
    ]
    return pa.schema([
        ('run_id', pa.string()), ('scheme', pa.string()), ('scheme_name', pa.string()),
        ('mount', pa.string()), ('errors', pa.string()), ('error_draw', pa.string()),
        ('seed', pa.int64()), ('start', pa.string()),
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
    try:
        pq.write_table(table, partial)
        os.replace(partial, path)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise RunFailedError(f'{path}: the run finished but its row could not be stored: '
                             f'{exc}; the sweep stops (rerun it to resume)') from exc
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
