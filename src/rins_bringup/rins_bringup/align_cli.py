"""
``rins align``: the self-alignment alone, its attitude error and the filter's sigma against time.

Runs the batch pipeline (truth, IMU errors, coarse then fine alignment with the Kalman
filter) up to the end of the alignment, then prints a table of the vehicle's heading error
and the attitude error about East and North with the filter's 1-sigma at a few times,
and writes ``align.csv`` (every filter epoch), ``align.png`` and ``summary.json``.
"""

import argparse
import dataclasses
from pathlib import Path
import sys
from typing import Any

import numpy as np

from rins_bringup.cli_support import output_file, output_folder
from rins_bringup.plots import new_figure, save_figure
from rins_bringup.progress import Progress
from rins_bringup.report import rows_to_csv, write_json
from rins_bringup.run_config import RunOptions, build_run_config
from rins_core.batch import BatchRun, RunConfig
from rins_core.filter_track import FilterTrack, concatenate_tracks
from rins_core.ins_filter import PHI_E, PHI_N, PHI_U
from rins_core.units import ARCSEC, DEG_PER_H, MICRO_G

TABLE_TIMES_S = (120.0, 180.0, 300.0, 600.0, 900.0, 1200.0, 1800.0, 2400.0, 3600.0)
"""Times of the printed table (those within the alignment, and its end)."""


def align_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', metavar='FILE',
                        help='params file (the --params-file format of the nodes)')
    parser.add_argument('--scheme', help='built-in scheme name or a scheme YAML file '
                        '(default zha16)')
    parser.add_argument('--mount', help='traditional | body_diagonal | custom_matrix | '
                        'custom_euler (default traditional)')
    parser.add_argument('--errors', help='IMU errors: none, all, or a comma list '
                        '(default all)')
    parser.add_argument('--seed', type=int, help='seed of every random process (default 1)')
    parser.add_argument('--rate-hz', type=float, help='IMU sample rate (default 100)')
    parser.add_argument('--align-minutes', type=float,
                        help='alignment time from power-on (default 30)')
    parser.add_argument('--out', metavar='DIR', help='output folder (default: a new '
                        'out/align-<date>-<time>)')
    parser.add_argument('--summary-json', metavar='FILE',
                        help='also write the summary JSON here')


def alignment_config(config: str | None, options: RunOptions) -> RunConfig:
    """The run configuration of an alignment alone (``start: align``, no navigation)."""
    cfg = build_run_config(config, dataclasses.replace(options, start='align',
                                                       hours=1.0 / 3600.0))
    return dataclasses.replace(cfg, duration_s=0.0)


def run_alignment(config: RunConfig, progress: Progress | None = None) -> FilterTrack:
    """Run the alignment of ``config`` and return its filter track."""
    run = BatchRun(config)
    tracks = []
    for out in run.chunks():
        if out.filter_track is not None:
            tracks.append(out.filter_track)
        if progress is not None:
            progress.update(0, run.samples_done)
    return concatenate_tracks(tracks)


def track_rows(track: FilterTrack) -> list[dict[str, Any]]:
    """One row per epoch of the alignment: errors and sigmas in arcsec (and biases)."""
    rows = []
    labels = track.labels
    gyro = [labels.index(f'gyro_bias[{i}]') for i in range(3)]
    accel = [labels.index(f'accel_bias[{i}]') for i in range(3)]
    for e in range(len(track)):
        row: dict[str, Any] = {
            'time_s': float(track.time[e]),
            'heading_error_arcsec': float(track.heading_error[e] / ARCSEC),
            'heading_sigma_arcsec': float(track.sigma[e, PHI_U] / ARCSEC),
            'level_east_error_arcsec': float(track.error[e, PHI_E] / ARCSEC),
            'level_east_sigma_arcsec': float(track.sigma[e, PHI_E] / ARCSEC),
            'level_north_error_arcsec': float(track.error[e, PHI_N] / ARCSEC),
            'level_north_sigma_arcsec': float(track.sigma[e, PHI_N] / ARCSEC),
        }
        for i, k in enumerate(gyro):
            row[f'gyro_bias_sigma_{"xyz"[i]}_deg_per_h'] = float(track.sigma[e, k] / DEG_PER_H)
        for i, k in enumerate(accel):
            row[f'accel_bias_sigma_{"xyz"[i]}_ug'] = float(track.sigma[e, k] / MICRO_G)
        row['nees'] = float(track.nees[e])
        rows.append(row)
    return rows


def format_table(track: FilterTrack, end_s: float) -> str:
    """The printed table: error and 1-sigma (arcsec) at a few times and at the end."""
    times = sorted({t for t in TABLE_TIMES_S if t < end_s} | {end_s})
    lines = [f'{"time":>7s} {"heading err":>12s} {"sigma":>8s} {"East err":>9s} {"sigma":>7s} '
             f'{"North err":>9s} {"sigma":>7s}   [s, arcsec]']
    for t in times:
        hit = np.nonzero(track.time == t)[0]
        if len(hit) == 0:
            continue
        e = int(hit[-1])
        err = track.error[e] / ARCSEC
        sig = track.sigma[e] / ARCSEC
        lines.append(f'{t:7.0f} {track.heading_error[e] / ARCSEC:12.2f} {sig[PHI_U]:8.2f} '
                     f'{err[PHI_E]:9.2f} {sig[PHI_E]:7.2f} {err[PHI_N]:9.2f} {sig[PHI_N]:7.2f}')
    return '\n'.join(lines)


def plot_alignment(track: FilterTrack, path: Path, *, title: str) -> None:
    """Heading and level errors with the filter's 1- and 3-sigma bands, bias sigmas."""
    t = track.time / 60.0
    fig = new_figure((13, 8.5), layout='tight')
    axes = fig.subplots(2, 2, sharex=True)
    panels = [
        (axes[0, 0], 'heading error (vehicle)', track.heading_error / ARCSEC,
         track.sigma[:, PHI_U] / ARCSEC),
        (axes[0, 1], 'attitude error about East', track.error[:, PHI_E] / ARCSEC,
         track.sigma[:, PHI_E] / ARCSEC),
        (axes[1, 0], 'attitude error about North', track.error[:, PHI_N] / ARCSEC,
         track.sigma[:, PHI_N] / ARCSEC),
    ]
    for ax, name, error, sigma in panels:
        ax.fill_between(t, -3 * sigma, 3 * sigma, color='tab:blue', alpha=0.12,
                        label='filter 3-sigma')
        ax.fill_between(t, -sigma, sigma, color='tab:blue', alpha=0.25, label='filter 1-sigma')
        ax.plot(t, error, color='black', lw=0.9, label='error against truth')
        ax.set_title(name)
        ax.set_ylabel('arcsec')
        ax.grid(alpha=0.3)
        limit = 4.0 * float(np.max(sigma[len(sigma) // 10:])) if len(sigma) else 1.0
        ax.set_ylim(-limit, limit)
    axes[0, 0].legend(loc='upper right', fontsize=8)
    ax = axes[1, 1]
    labels = track.labels
    for i, axis in enumerate('xyz'):
        k = labels.index(f'gyro_bias[{i}]')
        ax.plot(t, track.sigma[:, k] / DEG_PER_H * 1e3, lw=1.0, label=f'gyro {axis} [1e-3 deg/h]')
        k = labels.index(f'accel_bias[{i}]')
        ax.plot(t, track.sigma[:, k] / MICRO_G / 10.0, lw=1.0, ls='--',
                label=f'accel {axis} [10 ug]')
    ax.set_title('bias 1-sigma of the filter')
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    for ax in axes[1]:
        ax.set_xlabel('time from power-on [min]')
    save_figure(fig, path, title=title)


def align_run(args: argparse.Namespace) -> int:
    options = RunOptions(scheme=args.scheme, mount=args.mount, errors=args.errors,
                         seed=args.seed, rate_hz=args.rate_hz, align_minutes=args.align_minutes)
    config = alignment_config(args.config, options)
    out = output_folder(args.out, 'align', reserved=['align.csv', 'align.png', 'summary.json'])
    if args.summary_json:
        output_file(args.summary_json, option='--summary-json', suffixes=('.json',))
    out.mkdir(parents=True, exist_ok=True)
    f = config.nav_filter
    assert f is not None
    title = (f'{config.label}, errors {args.errors or "all"}, seed {config.seed}, '
             f'{f.align_duration_s / 60:g} min alignment ({f.coarse_align_duration_s:g} s '
             f'coarse), filter states {config.nav_filter.layout().size}')
    print(f'rins align: {title}', file=sys.stderr)
    bar = Progress(config.n_samples, rate_hz=config.rate_hz, label='align ')
    track = run_alignment(config, bar)
    bar.finish()
    end = f.align_duration_s
    print(format_table(track, end))
    (out / 'align.csv').write_text(rows_to_csv(track_rows(track)))
    plot_alignment(track, out / 'align.png', title=f'rins align: {title}')
    at = int(np.nonzero(track.time == end)[0][-1])
    summary = {
        'scheme': config.turntable.scheme.name, 'mount': config.mount, 'seed': config.seed,
        'rate_hz': config.rate_hz, 'errors': args.errors or 'all',
        'align_minutes': end / 60.0,
        'filter_states': list(track.labels),
        'alignment_heading_error_arcsec': float(track.heading_error[at] / ARCSEC),
        'alignment_level_error_arcsec': [float(track.error[at, PHI_E] / ARCSEC),
                                         float(track.error[at, PHI_N] / ARCSEC)],
        'alignment_heading_sigma_arcsec': float(track.sigma[at, PHI_U] / ARCSEC),
        'alignment_level_sigma_arcsec': [float(track.sigma[at, PHI_E] / ARCSEC),
                                         float(track.sigma[at, PHI_N] / ARCSEC)],
        'nees_at_end': float(track.nees[at]),
    }
    write_json(out / 'summary.json', summary)
    if args.summary_json:
        write_json(Path(args.summary_json), summary)
    print(f'\nwritten: {out}/align.csv, align.png, summary.json')
    return 0
