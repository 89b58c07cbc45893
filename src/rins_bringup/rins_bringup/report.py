"""
Reports of batch runs: summary figures, comparison table, CSV / JSON and plots.

The plots are like the paper's (Wei, Zha & Chang 2022: attitude, velocity and position
error against time).
"""

from collections.abc import Mapping, Sequence
import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from rins_core.batch import RunResult
from rins_core.ins_filter import PHI_E, PHI_N, PHI_U
from rins_core.units import ARCSEC, HOUR


def summary_dict(result: RunResult) -> dict[str, Any]:
    """Flat summary of one run: configuration, error figures (with units), size, timing."""
    cfg = result.config
    figures = result.summary.as_dict()
    v = result.errors.velocity[:, :2]
    return {
        'scheme': cfg.turntable.scheme.name,
        'mount': cfg.mount,
        'seed': cfg.seed,
        'hours': cfg.duration_s / HOUR,
        'rate_hz': cfg.rate_hz,
        **alignment_figures(result),
        **figures,
        'velocity_error_rms_horizontal_mps': float(np.sqrt(np.mean(np.sum(v * v, axis=1)))),
        'samples': result.samples,
        'wall_s': result.wall_s,
        'microseconds_per_sample': 1e6 * result.wall_s / max(result.samples, 1),
    }


def alignment_figures(result: RunResult) -> dict[str, Any]:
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
    """Pretty JSON with a trailing newline."""
    path.write_text(json.dumps(data, indent=2) + '\n')


def plot_comparison(results: Mapping[str, RunResult], path: Path, *,
                    window_s: tuple[float, float] | None = None, title: str = '') -> None:
    """
    The paper's six error panels against time, one line per mounting.

    x- and y-axis attitude error (``phi`` East and North, arcsec), East and North velocity
    error (m/s), latitude and longitude error (nmi). ``window_s`` zooms on a time span.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 2, figsize=(13, 10), sharex=True)
    styles = {'traditional': ('tab:red', 'traditional mounting'),
              'body_diagonal': ('tab:blue', 'body-diagonal mounting')}
    panels = [
        (axes[0, 0], 'x-axis attitude error (East)', 'arcsec',
         lambda r: r.errors.attitude[:, 0] / ARCSEC),
        (axes[0, 1], 'y-axis attitude error (North)', 'arcsec',
         lambda r: r.errors.attitude[:, 1] / ARCSEC),
        (axes[1, 0], 'East velocity error', 'm/s', lambda r: r.errors.velocity[:, 0]),
        (axes[1, 1], 'North velocity error', 'm/s', lambda r: r.errors.velocity[:, 1]),
        (axes[2, 0], 'latitude error', 'nmi', lambda r: r.errors.lat_nmi),
        (axes[2, 1], 'longitude error', 'nmi', lambda r: r.errors.lon_nmi),
    ]
    zoom = window_s is not None
    for ax, name, unit, get in panels:
        for mount, result in results.items():
            t = result.time
            mask = slice(None) if window_s is None else (t >= window_s[0]) & (t <= window_s[1])
            x = t[mask] if zoom else t[mask] / HOUR
            color, label = styles.get(mount, ('tab:gray', mount))
            ax.plot(x, get(result)[mask], color=color, lw=0.9, label=label)
        ax.set_title(name)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color='black', lw=0.5)
    for ax in axes[2]:
        ax.set_xlabel('time [s]' if zoom else 'time [h]')
    axes[0, 0].legend(loc='best', fontsize=9)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
