"""
Reports of batch runs: summary figures, comparison table, CSV and JSON.

The figures are drawn by :mod:`rins_bringup.plots`.
"""

from collections.abc import Mapping, Sequence
import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from rins_core.batch import ReducedResult, RunResult
from rins_core.imu_model import INSTALLATION_ORDER, ImuErrorModel, deterministic_error_values
from rins_core.ins_filter import PHI_E, PHI_N, PHI_U
from rins_core.units import ARCSEC, HOUR

AXES = ('x', 'y', 'z')


def true_error_columns(errors: ImuErrorModel) -> dict[str, float]:
    """
    The run's bias, scale factor and installation errors as scalar columns.

    ``true_gyro_bias_x_deg_per_h``, ..., ``true_accel_installation_k32_arcsec``: the values
    the IMU had (drawn when ``error_draw`` is not fixed; 0 for a term switched off).
    """
    columns = {}
    for name, unit, values in deterministic_error_values(errors):
        labels = INSTALLATION_ORDER if len(values) == len(INSTALLATION_ORDER) else AXES
        for label, value in zip(labels, values, strict=True):
            columns[f'true_{name}_{label}_{unit}'] = float(value)
    return columns


TRUE_ERROR_COLUMNS: tuple[str, ...] = tuple(true_error_columns(ImuErrorModel()))
"""Names of :func:`true_error_columns`, in order (24: bias and scale factor per axis,
installation per angle, both triads)."""


def summary_dict(result: RunResult | ReducedResult) -> dict[str, Any]:
    """
    Flat summary of one run: configuration, error figures (with units), size, timing.

    A :class:`~rins_core.batch.ReducedResult` (a sweep's run without its series) gives the
    same figures as the :class:`~rins_core.batch.RunResult` of the same run.
    """
    cfg = result.config
    figures = result.summary.as_dict()
    return {
        'scheme': cfg.turntable.scheme.name,
        'mount': cfg.mount,
        'seed': cfg.seed,
        'hours': cfg.duration_s / HOUR,
        'rate_hz': cfg.rate_hz,
        **alignment_figures(result),
        'error_draw': cfg.error_draw,
        **true_error_columns(cfg.errors),
        **figures,
        'velocity_error_rms_horizontal_mps': result.horizontal_velocity_rms,
        'samples': result.samples,
        'wall_s': result.wall_s,
        'microseconds_per_sample': 1e6 * result.wall_s / max(result.samples, 1),
    }


def alignment_figures(result: RunResult | ReducedResult) -> dict[str, Any]:
    """
    The alignment's figures at its end (runs with ``start: align``; else empty).

    ``alignment_heading_error_arcsec``: vehicle heading, navigation minus truth;
    ``alignment_level_error_arcsec``: ``phi`` about East and North; ``alignment_heading_sigma_
    arcsec``: the filter's 1-sigma of ``phi_U`` (for a level vehicle the heading error is
    ``-phi_U``). Error figures of the summary cover the navigation after it.
    """
    track = result.filter_track
    f = result.config.nav_filter
    if track is None or f is None or f.start != 'align':
        return {}
    at = int(np.nonzero(track.time == f.align_duration_s)[0][-1])
    return {
        'start': 'align',
        'align_minutes': f.align_duration_s / 60.0,
        'alignment_heading_error_arcsec': float(track.heading_error[at] / ARCSEC),
        'alignment_level_error_arcsec': [float(track.error[at, PHI_E] / ARCSEC),
                                         float(track.error[at, PHI_N] / ARCSEC)],
        'alignment_heading_sigma_arcsec': float(track.sigma[at, PHI_U] / ARCSEC),
    }


COMPARE_ROWS: tuple[tuple[str, str, str], ...] = (
    ('lat_error_final_nmi', 'latitude error at the end', 'nmi'),
    ('lat_error_max_nmi', 'latitude error, largest', 'nmi'),
    ('lon_error_final_nmi', 'longitude error at the end', 'nmi'),
    ('lon_error_max_nmi', 'longitude error, largest', 'nmi'),
    ('velocity_error_rms_horizontal_mps', 'horizontal velocity error, RMS', 'm/s'),
    ('attitude_error_rms_arcsec[0]', 'attitude error RMS, x (East)', 'arcsec'),
    ('attitude_error_rms_arcsec[1]', 'attitude error RMS, y (North)', 'arcsec'),
    ('attitude_error_rms_arcsec[2]', 'attitude error RMS, z (Up)', 'arcsec'),
)


def _value(summary: Mapping[str, Any], key: str) -> float:
    if key.endswith(']'):
        name, index = key[:-1].split('[')
        return float(summary[name][int(index)])
    return float(summary[key])


def comparison_rows(traditional: Mapping[str, Any], body_diagonal: Mapping[str, Any]
                    ) -> list[dict[str, Any]]:
    """One row per figure: both mountings and the ratio body-diagonal / traditional."""
    rows = []
    for key, label, unit in COMPARE_ROWS:
        a, b = _value(traditional, key), _value(body_diagonal, key)
        rows.append({'figure': key, 'description': label, 'unit': unit, 'traditional': a,
                     'body_diagonal': b, 'ratio_body_diagonal_to_traditional':
                     (b / a) if a != 0 else float('nan')})
    return rows


def format_comparison(rows: Sequence[Mapping[str, Any]], *, title: str) -> str:
    """The human table: signed values (largest = signed value of largest magnitude)."""
    lines = [title, '',
             f'{"figure":42s} {"traditional":>14s} {"body-diagonal":>14s} {"ratio b/t":>10s}']
    for r in rows:
        label = f'{r["description"]} [{r["unit"]}]'
        lines.append(f'{label:42s} {r["traditional"]:14.6f} {r["body_diagonal"]:14.6f} '
                     f'{r["ratio_body_diagonal_to_traditional"]:10.3f}')
    return '\n'.join(lines)


def rows_to_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    """CSV text of dictionaries sharing keys."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def write_json(path: Path, data: Any) -> None:
    """Pretty JSON with a trailing newline, written whole or not at all."""
    from rins_bringup.cli_support import write_text_atomic

    write_text_atomic(path, json.dumps(data, indent=2) + '\n')
