"""
``rins align-study``: the Monte Carlo studies of the self-alignment and the filter (issue 14).

Parts (``--parts``, all by default), each over ``--seeds`` seeds and both mountings:

alignment
    ``--align-minutes`` of alignment on zha16 and on a static turntable: heading and level
    error RMS over the seeds at a third of the time and at the end, the filter's 1-sigma
    against that RMS, and the NEES averaged over the seeds against its chi-square 95 % band
    at every checked time (every 30 s after the coarse alignment). ``study_nees.png``,
    ``study_heading.png``.
observability
    One long alignment (four times ``--align-minutes``) per mounting, rotating and static:
    the filter's bias sigma against time (``study_bias_observability.png``). The sigma does
    not depend on the seed.
navigation
    ``--hours`` of navigation from the own alignment and from the true state: final and
    largest latitude and longitude errors, mean and RMS over the seeds.
aided
    The same from the own alignment with a position fix every ``--fix-period-s`` (sigma
    ``--fix-sigma-m``): the share of the recorded epochs (every 10 s) with the North and
    East position error within the filter's 3-sigma (``study_aided.png``).
cost
    Wall time of ``rins simulate --no-bag`` for ``--hours`` with the filter (from the own
    alignment, and from the truth with ``filter_enabled``) against the plain run, as pairs
    of processes in turn; the median ratio.

Runs go to ``--jobs`` worker processes. Tables are printed and written to ``study.json``.

``--error-draw signs|gaussian`` draws each seed's errors (issue 15). The filter models the
accelerometer installation by its symmetric part (the accelerometers define ``m``), so a
drawn antisymmetric part, a rotation of the accelerometer triad, is not in its state: the
true error state computed in ``m`` then differs from what the filter can estimate and the NEES
is not a consistency measure for such draws.
"""

import argparse
from collections.abc import Callable, Sequence
import dataclasses
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from rins_bringup.align_cli import alignment_config, run_alignment
from rins_bringup.cli_support import UsageError, output_folder
from rins_bringup.plots import new_figure, save_figure
from rins_bringup.report import write_json
from rins_bringup.run_config import RunOptions, build_run_config
from rins_bringup.workers import worker_pool
from rins_core.batch import RunConfig, run_batch
from rins_core.filter_nav import Aiding
from rins_core.filter_track import (
    FilterTrack,
    chi2_band,
    within_3sigma_intervals,
    worst_share_reference,
)
from rins_core.ins_filter import DLAT, DLON, PHI_E, PHI_N
from rins_core.schedule import Scheme
from rins_core.turntable import GimbalProfile, Turntable
from rins_core.units import ARCSEC, DEG_PER_H, MICRO_G

MOUNTS = ('traditional', 'body_diagonal')
TURNTABLES = ('zha16', 'static')
PARTS = ('alignment', 'observability', 'navigation', 'aided', 'cost')
NEES_CHECK_S = 30.0
"""Spacing of the checked times of the NEES (s)."""


@dataclasses.dataclass(frozen=True)
class StaticTurntable(Turntable):
    """
    A turntable whose gimbals stay at zero: the comparison of a static alignment.

    Schemes are lists of moves (none is not a scheme), so the profile is built here
    directly: one rest segment, repeated.
    """

    def __post_init__(self) -> None:
        zero = np.zeros(1)
        object.__setattr__(self, 'profile', GimbalProfile(
            period=1e7, start=zero, outer0=zero, outer_rate0=zero, outer_acc=zero,
            inner0=zero, inner_rate0=zero, inner_acc=zero, step=np.ones(1, dtype=np.int64),
            net_outer=0.0, net_inner=0.0))


def static_turntable() -> StaticTurntable:
    """The :class:`StaticTurntable` (scheme name ``static``, no moves)."""
    return StaticTurntable(Scheme(name='static', moves=()))


@dataclasses.dataclass(frozen=True)
class StudyJob:
    """One run of the study (picklable: the worker builds its configuration)."""

    part: str
    mount: str
    turntable: str
    seed: int
    start: str
    config: str | None
    errors: str | None
    align_minutes: float
    hours: float
    fix_period_s: float = 0.0
    fix_sigma_m: float = 5.0
    error_draw: str | None = None


def _config(job: StudyJob, *, alignment_only: bool) -> RunConfig:
    options = RunOptions(mount=job.mount, errors=job.errors, seed=job.seed,
                         align_minutes=job.align_minutes, hours=job.hours, start=job.start,
                         error_draw=job.error_draw)
    cfg = (alignment_config(job.config, options) if alignment_only
           else build_run_config(job.config, options))
    if job.turntable == 'static':
        cfg = dataclasses.replace(cfg, turntable=static_turntable(),
                                  label=f'static/{job.mount}')
    if job.fix_period_s > 0.0:
        assert cfg.nav_filter is not None
        cfg = dataclasses.replace(cfg, nav_filter=dataclasses.replace(
            cfg.nav_filter, aiding=(Aiding('position', job.fix_period_s, job.fix_sigma_m),)))
    return cfg


def _alignment_job(job: StudyJob) -> dict[str, Any]:
    track = run_alignment(_config(job, alignment_only=True))
    labels = track.labels
    bias = [labels.index(f'{t}_bias[{i}]') for t in ('gyro', 'accel') for i in range(3)]
    return {'job': job, 'time': track.time, 'heading': track.heading_error,
            'level': track.error[:, [PHI_E, PHI_N]], 'sigma_att': track.sigma[:, :3],
            'sigma_bias': track.sigma[:, bias], 'nees': track.nees,
            'nees_attitude': track.nees_attitude, 'states': len(labels)}


def _navigation_job(job: StudyJob) -> dict[str, Any]:
    from rins_bringup.report import summary_dict

    config = _config(job, alignment_only=False)
    if job.start == 'truth':
        config = dataclasses.replace(config, nav_filter=None)
    result = run_batch(config)
    out: dict[str, Any] = {'job': job, 'summary': summary_dict(result)}
    track = result.filter_track
    if job.fix_period_s > 0.0 and track is not None:
        nav = track.phase == 2
        out['aided'] = _aided_figures(track, nav, job.fix_period_s, config.align_s)
        if job.seed == 1:
            out['series'] = {'time': track.time[nav], 'error': track.error[nav][:, [DLAT, DLON]],
                             'sigma': track.sigma[nav][:, [DLAT, DLON]]}
    return out


def _aided_figures(track: FilterTrack, rows: Any, period_s: float, start_s: float
                   ) -> dict[str, Any]:
    error = track.error[rows][:, [DLAT, DLON]]
    sigma = track.sigma[rows][:, [DLAT, DLON]]
    inside = np.abs(error) <= 3.0 * sigma
    z2 = np.mean((error / sigma)**2, axis=0)
    return {'north_within_3sigma': float(np.mean(inside[:, 0])),
            'east_within_3sigma': float(np.mean(inside[:, 1])),
            'both_within_3sigma': float(np.mean(inside[:, 0] & inside[:, 1])),
            'epochs': int(inside.shape[0]),
            # Mean squared normalised error: 1 for a consistent filter.
            'north_z2': float(z2[0]), 'east_z2': float(z2[1]),
            'intervals': within_3sigma_intervals(track.time[rows], error, sigma, period_s,
                                                 start_s)}


def _run_jobs(jobs: Sequence[StudyJob], work: Callable[[StudyJob], dict[str, Any]],
              workers: int, label: str) -> list[dict[str, Any]]:
    start = time.perf_counter()
    results: list[dict[str, Any]] = []
    with worker_pool(workers) as pool:
        futures = [pool.submit(work, job) for job in jobs]
        for count, future in enumerate(futures, start=1):
            results.append(future.result())
            print(f'\r{label}: {count}/{len(jobs)} runs, {time.perf_counter() - start:.0f} s',
                  end='', file=sys.stderr, flush=True)
    print(file=sys.stderr)
    return results


def _rms(x: Any) -> float:
    a = np.asarray(x, dtype=np.float64)
    return float(np.sqrt(np.mean(a * a)))


def alignment_tables(results: list[dict[str, Any]], minutes: float
                     ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Per mounting and turntable: error RMS, sigma and NEES consistency."""
    rows, nees_rows = [], []
    end = minutes * 60.0
    for mount in MOUNTS:
        for table in TURNTABLES:
            group = [r for r in results if r['job'].mount == mount and r['job'].turntable == table]
            if not group:
                continue
            for t in (round(end / 3.0), end):
                if not np.any(group[0]['time'] == t):
                    continue  # a third of the alignment still inside the coarse one
                idx = [int(np.nonzero(r['time'] == t)[0][-1]) for r in group]
                heading = np.array([r['heading'][i] for r, i in zip(group, idx, strict=True)])
                level = np.array([r['level'][i] for r, i in zip(group, idx, strict=True)])
                sigma = np.array([r['sigma_att'][i] for r, i in zip(group, idx, strict=True)])
                rms_h = _rms(heading) / ARCSEC
                sig_h = _rms(sigma[:, 2]) / ARCSEC
                rows.append({
                    'mount': mount, 'turntable': table, 'minutes': t / 60.0,
                    'seeds': len(group),
                    'heading_rms_arcsec': rms_h,
                    'heading_mean_arcsec': float(np.mean(heading) / ARCSEC),
                    'heading_sigma_arcsec': sig_h,
                    'sigma_over_rms': sig_h / rms_h if rms_h > 0 else float('nan'),
                    'level_east_rms_arcsec': _rms(level[:, 0]) / ARCSEC,
                    'level_north_rms_arcsec': _rms(level[:, 1]) / ARCSEC,
                    'level_east_sigma_arcsec': _rms(sigma[:, 0]) / ARCSEC,
                    'level_north_sigma_arcsec': _rms(sigma[:, 1]) / ARCSEC,
                })
            # NEES at the checked times: every NEES_CHECK_S after the coarse alignment.
            time_s = group[0]['time']
            checked = np.nonzero((np.mod(time_s, NEES_CHECK_S) == 0)
                                 & (time_s > time_s[0]) & np.isfinite(group[0]['nees']))[0]
            for key, dof in (('nees', group[0]['states']), ('nees_attitude', 3)):
                mean = np.mean([r[key][checked] for r in group], axis=0)
                low, high = chi2_band(dof, len(group))
                inside = (mean >= low) & (mean <= high)
                nees_rows.append({
                    'mount': mount, 'turntable': table, 'quantity': key, 'dof': dof,
                    'seeds': len(group), 'band_low': low, 'band_high': high,
                    'checked_times': int(len(checked)),
                    'share_inside_band': float(np.mean(inside)),
                    'share_below_band': float(np.mean(mean < low)),
                    'share_above_band': float(np.mean(mean > high)),
                    'median_mean_nees': float(np.median(mean)),
                })
    return rows, nees_rows


def _format(rows: Sequence[dict[str, Any]], columns: Sequence[tuple[str, str, str]]) -> str:
    """A text table: one column per (key, title, format); text left, numbers right."""
    cells = [[f'{r[key]:{fmt}}' if fmt else str(r[key]) for key, _, fmt in columns]
             for r in rows]
    widths = [max([len(title)] + [len(c[i]) for c in cells])
              for i, (_, title, _) in enumerate(columns)]
    def line(items: Sequence[str]) -> str:
        return '  '.join(item.rjust(w) if fmt else item.ljust(w)
                         for item, w, (_, _, fmt) in zip(items, widths, columns, strict=True))
    return '\n'.join([line([title for _, title, _ in columns])] + [line(c) for c in cells])


ALIGNMENT_COLUMNS = (
    ('mount', 'mount', ''), ('turntable', 'turntable', ''), ('minutes', 'min', '.0f'),
    ('seeds', 'seeds', 'd'), ('heading_rms_arcsec', 'heading RMS', '.2f'),
    ('heading_mean_arcsec', 'heading mean', '.2f'), ('heading_sigma_arcsec', 'sigma', '.2f'),
    ('sigma_over_rms', 'sigma/RMS', '.2f'), ('level_east_rms_arcsec', 'East RMS', '.2f'),
    ('level_east_sigma_arcsec', 'sigma', '.2f'), ('level_north_rms_arcsec', 'North RMS', '.2f'),
    ('level_north_sigma_arcsec', 'sigma', '.2f'))

NEES_COLUMNS = (
    ('mount', 'mount', ''), ('turntable', 'turntable', ''), ('quantity', 'NEES of', ''),
    ('dof', 'dof', 'd'), ('band_low', 'band low', '.2f'), ('band_high', 'band high', '.2f'),
    ('median_mean_nees', 'median', '.2f'), ('share_inside_band', 'inside', '.3f'),
    ('share_below_band', 'below', '.3f'), ('share_above_band', 'above', '.3f'),
    ('checked_times', 'checked', 'd'))


def plot_nees(results: list[dict[str, Any]], path: Path) -> None:
    """Seed-averaged NEES against time with the chi-square 95 % band."""
    fig = new_figure((13, 8), layout='tight')
    axes = fig.subplots(2, 2, sharex=True)
    for row, mount in enumerate(MOUNTS):
        for col, key in enumerate(('nees', 'nees_attitude')):
            ax = axes[row, col]
            for table, color in (('zha16', 'tab:blue'), ('static', 'tab:orange')):
                group = [r for r in results
                         if r['job'].mount == mount and r['job'].turntable == table]
                if not group:
                    continue
                t = group[0]['time']
                ok = np.isfinite(group[0][key]) & (t > t[0])
                mean = np.mean([r[key][ok] for r in group], axis=0)
                ax.plot(t[ok] / 60.0, mean, color=color, lw=0.9, label=f'{table} turntable')
                dof = group[0]['states'] if key == 'nees' else 3
                low, high = chi2_band(dof, len(group))
                ax.axhspan(low, high, color=color, alpha=0.12)
            ax.set_yscale('log')
            ax.set_title(f'{mount}: {"full-state" if key == "nees" else "attitude"} NEES, '
                         f'mean of {len(group)} seeds (band: chi-square 95 %)')
            ax.grid(alpha=0.3, which='both')
            ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel('time from power-on [min]')
    save_figure(fig, path)


def plot_heading(results: list[dict[str, Any]], path: Path) -> None:
    """Heading error of every seed with the filter's mean 1-sigma, rotating and static."""
    fig = new_figure((13, 8), layout='tight')
    axes = fig.subplots(2, 2, sharex=True, sharey=True)
    for row, mount in enumerate(MOUNTS):
        for col, table in enumerate(TURNTABLES):
            ax = axes[row, col]
            group = [r for r in results
                     if r['job'].mount == mount and r['job'].turntable == table]
            if not group:
                continue
            t = group[0]['time'] / 60.0
            sigma = np.sqrt(np.mean([r['sigma_att'][:, 2] ** 2 for r in group], axis=0))
            ax.fill_between(t, -sigma / ARCSEC, sigma / ARCSEC, color='tab:blue', alpha=0.2,
                            label='filter 1-sigma')
            for r in group:
                ax.plot(t, r['heading'] / ARCSEC, lw=0.5, color='black', alpha=0.5)
            ax.set_title(f'{mount}, {table} turntable: heading error, {len(group)} seeds')
            ax.set_ylim(-60, 60)
            ax.grid(alpha=0.3)
            ax.set_ylabel('arcsec')
    axes[0, 0].legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel('time from power-on [min]')
    save_figure(fig, path)


def plot_observability(results: list[dict[str, Any]], path: Path) -> None:
    """Bias sigma against time, rotating against static, per mounting."""
    fig = new_figure((13, 8), layout='tight')
    axes = fig.subplots(2, 2, sharex=True)
    for row, mount in enumerate(MOUNTS):
        for col, (name, scale, unit, offset) in enumerate(
                (('gyro', DEG_PER_H, 'deg/h', 0), ('accelerometer', MICRO_G, 'micro-g', 3))):
            ax = axes[row, col]
            for table, style in (('zha16', '-'), ('static', '--')):
                group = [r for r in results
                         if r['job'].mount == mount and r['job'].turntable == table]
                if not group:
                    continue
                r = group[0]
                for i, color in enumerate(('tab:red', 'tab:green', 'tab:blue')):
                    ax.plot(r['time'] / 60.0, r['sigma_bias'][:, offset + i] / scale, ls=style,
                            color=color, lw=1.0, label=f'{"xyz"[i]}, {table}')
            ax.set_title(f'{mount}: {name} bias 1-sigma (m axes)')
            ax.set_ylabel(unit)
            ax.set_ylim(bottom=0.0)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, ncol=2)
    for ax in axes[1]:
        ax.set_xlabel('time from power-on [min]')
    fig.suptitle('The rotation makes the biases observable: filter sigma, rotating (solid) '
                 'and static (dashed) turntable')
    save_figure(fig, path)


def plot_aided(results: list[dict[str, Any]], path: Path, period_s: float,
               sigma_m: float) -> None:
    """Position error of seed 1 with the filter's 3-sigma, both mountings."""
    from rins_core.earth import radii_kernel

    fig = new_figure((13, 8), layout='tight')
    axes = fig.subplots(2, 2, sharex=True)
    for row, mount in enumerate(MOUNTS):
        series = [r['series'] for r in results if r['job'].mount == mount and 'series' in r]
        if not series:
            continue
        s = series[0]
        lat = 30.58 * np.pi / 180.0
        R_M, R_N = radii_kernel(lat)
        scale = (R_M, R_N * np.cos(lat))
        for col, name in enumerate(('North', 'East')):
            ax = axes[row, col]
            t = s['time'] / 3600.0
            sig = 3.0 * s['sigma'][:, col] * scale[col]
            ax.fill_between(t, -sig, sig, color='tab:blue', alpha=0.2, label='filter 3-sigma')
            ax.plot(t, s['error'][:, col] * scale[col], color='black', lw=0.6,
                    label='error against truth')
            ax.set_title(f'{mount}: {name} position error, fix every {period_s:g} s '
                         f'(sigma {sigma_m:g} m)')
            ax.set_ylabel('m')
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel('time from power-on [h]')
    save_figure(fig, path)


NAVIGATION_KEYS = ('lat_error_final_nmi', 'lat_error_max_nmi', 'lon_error_final_nmi',
                   'lon_error_max_nmi')


def navigation_table(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per mounting and start: mean and RMS over the seeds of the position error figures."""
    rows = []
    for mount in MOUNTS:
        for start in ('truth', 'align'):
            group = [r['summary'] for r in results
                     if r['job'].mount == mount and r['job'].start == start
                     and r['job'].fix_period_s == 0.0]
            if not group:
                continue
            row: dict[str, Any] = {'mount': mount, 'start': start, 'seeds': len(group)}
            for key in NAVIGATION_KEYS:
                values = np.array([g[key] for g in group])
                row[f'{key}_mean'] = float(np.mean(values))
                row[f'{key}_rms'] = _rms(values)
            if start == 'align':
                row['alignment_heading_rms_arcsec'] = _rms(
                    [g['alignment_heading_error_arcsec'] for g in group])
            rows.append(row)
    return rows


NAVIGATION_COLUMNS = (
    ('mount', 'mount', ''), ('start', 'start', ''), ('seeds', 'seeds', 'd'),
    ('lat_error_final_nmi_mean', 'lat final mean', '.4f'),
    ('lat_error_final_nmi_rms', 'lat final RMS', '.4f'),
    ('lat_error_max_nmi_rms', 'lat max RMS', '.4f'),
    ('lon_error_final_nmi_mean', 'lon final mean', '.4f'),
    ('lon_error_final_nmi_rms', 'lon final RMS', '.4f'),
    ('lon_error_max_nmi_rms', 'lon max RMS', '.4f'))


def _timed(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def cost_figures(hours: float, config: str | None, pairs: int, align_minutes: float
                 ) -> list[dict[str, Any]]:
    """Paired wall times of the filter runs against the plain run (processes in turn)."""
    rins = [sys.executable, '-m', 'rins_bringup.cli', 'simulate', '--hours', str(hours),
            '--no-bag'] + (['--config', config] if config else [])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        truth_filter = Path(tmp) / 'filter.yaml'
        truth_filter.write_text('nav_node:\n  ros__parameters:\n    filter_enabled: true\n')
        variants = {
            f'own alignment ({align_minutes:g} min) + filter':
                ['--start', 'align', '--align-minutes', str(align_minutes)],
            'truth start + filter': ['--config', str(truth_filter)],
        }
        for name, extra in variants.items():
            ratios, plain, filt = [], [], []
            for pair in range(pairs):
                a = _timed(rins + ['--out', f'{tmp}/p{pair}'])
                b = _timed(rins + extra + ['--out', f'{tmp}/f{pair}'])
                plain.append(a)
                filt.append(b)
                ratios.append(b / a)
                for d in (f'{tmp}/p{pair}', f'{tmp}/f{pair}'):
                    subprocess.run(['rm', '-rf', d], check=False)
            rows.append({'variant': name, 'hours': hours, 'pairs': pairs,
                         'plain_median_s': statistics.median(plain),
                         'filter_median_s': statistics.median(filt),
                         'ratio_median': statistics.median(ratios),
                         'ratio_min': min(ratios), 'ratio_max': max(ratios)})
    return rows


def study_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', metavar='FILE', help='params file (as rins simulate)')
    parser.add_argument('--errors', help='IMU errors (default all: Table 4)')
    parser.add_argument('--error-draw', help='fixed (default: the Table 4 values on every '
                        'seed), signs or gaussian (drawn per seed), as rins simulate')
    parser.add_argument('--parts', default=','.join(PARTS),
                        help='comma list of ' + ', '.join(PARTS) + ' (default all)')
    parser.add_argument('--seeds', type=int, default=20, help='seeds 1..N (default 20)')
    parser.add_argument('--aided-seeds', type=int,
                        help='seeds of the aided part (default: --seeds)')
    parser.add_argument('--align-minutes', type=float, default=30.0,
                        help='alignment time (default 30)')
    parser.add_argument('--hours', type=float, default=72.0,
                        help='navigation hours of the navigation, aided and cost parts '
                        '(default 72)')
    parser.add_argument('--fix-period-s', type=float, default=600.0,
                        help='position fix period of the aided part (default 600)')
    parser.add_argument('--fix-sigma-m', type=float, default=5.0,
                        help='position fix sigma of the aided part (default 5)')
    parser.add_argument('--cost-pairs', type=int, default=3,
                        help='process pairs of the cost part (default 3)')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                        help='worker processes (default: the cores)')
    parser.add_argument('--out', metavar='DIR',
                        help='output folder (default: a new out/align-study-<date>-<time>)')


def study_run(args: argparse.Namespace) -> int:
    parts = [p for p in args.parts.split(',') if p]
    bad = sorted(set(parts) - set(PARTS))
    if bad:
        raise UsageError(f'--parts: {bad[0]!r}: allowed: ' + ', '.join(PARTS))
    for name in ('seeds', 'jobs', 'cost_pairs'):
        if getattr(args, name) < 1:
            raise UsageError(f'--{name.replace("_", "-")} = {getattr(args, name)}: '
                             'allowed: >= 1')
    for name in ('align_minutes', 'hours', 'fix_period_s', 'fix_sigma_m'):
        if not getattr(args, name) > 0:
            raise UsageError(f'--{name.replace("_", "-")} = {getattr(args, name)}: '
                             'allowed: > 0')
    # Validate the configuration once before any work.
    probe = StudyJob('alignment', 'traditional', 'zha16', 1, 'align', args.config,
                     args.errors, args.align_minutes, args.hours,
                     fix_period_s=args.fix_period_s, fix_sigma_m=args.fix_sigma_m,
                     error_draw=args.error_draw)
    _config(probe, alignment_only=False)
    out = output_folder(args.out, 'align-study', reserved=['study.json'])
    out.mkdir(parents=True, exist_ok=True)
    seeds = range(1, args.seeds + 1)
    report: dict[str, Any] = {'errors': args.errors or 'all',
                              'error_draw': args.error_draw or 'fixed', 'seeds': args.seeds,
                              'align_minutes': args.align_minutes, 'hours': args.hours}

    def job(part: str, mount: str, table: str, seed: int, start: str = 'align',
            **kw: Any) -> StudyJob:
        return StudyJob(part, mount, table, seed, start, args.config, args.errors,
                        args.align_minutes, args.hours, error_draw=args.error_draw, **kw)

    if 'alignment' in parts:
        jobs = [job('alignment', m, t, s) for m in MOUNTS for t in TURNTABLES for s in seeds]
        results = _run_jobs(jobs, _alignment_job, args.jobs, 'alignment')
        rows, nees_rows = alignment_tables(results, args.align_minutes)
        print(f'\nAlignment, {args.seeds} seeds, errors {args.errors or "all"} [arcsec]')
        print(_format(rows, ALIGNMENT_COLUMNS))
        print(f'\nNEES averaged over the seeds at the checked times (every {NEES_CHECK_S:g} s '
              'after the coarse alignment) against the chi-square 95 % band')
        print(_format(nees_rows, NEES_COLUMNS))
        plot_nees(results, out / 'study_nees.png')
        plot_heading(results, out / 'study_heading.png')
        report['alignment'] = rows
        report['nees'] = nees_rows
    if 'observability' in parts:
        long = dataclasses.replace
        jobs = [long(job('observability', m, t, 1), align_minutes=4 * args.align_minutes)
                for m in MOUNTS for t in TURNTABLES]
        results = _run_jobs(jobs, _alignment_job, args.jobs, 'observability')
        plot_observability(results, out / 'study_bias_observability.png')
        obs = []
        for r in results:
            obs.append({'mount': r['job'].mount, 'turntable': r['job'].turntable,
                        'minutes': float(r['time'][-1] / 60.0),
                        'gyro_bias_sigma_deg_per_h': (r['sigma_bias'][-1, :3]
                                                      / DEG_PER_H).tolist(),
                        'accel_bias_sigma_ug': (r['sigma_bias'][-1, 3:] / MICRO_G).tolist()})
        print('\nBias sigma at the end of a long alignment (prior: the IMU spec)')
        for row in obs:
            print(f'{row["mount"]:14s} {row["turntable"]:7s} {row["minutes"]:5.0f} min  gyro '
                  + ' '.join(f'{v:.5f}' for v in row['gyro_bias_sigma_deg_per_h'])
                  + ' deg/h  accel ' + ' '.join(f'{v:.2f}' for v in row['accel_bias_sigma_ug'])
                  + ' ug')
        report['observability'] = obs
    if 'navigation' in parts:
        jobs = [job('navigation', m, 'zha16', s, start) for m in MOUNTS
                for start in ('truth', 'align') for s in seeds]
        results = _run_jobs(jobs, _navigation_job, args.jobs, 'navigation')
        rows = navigation_table(results)
        print(f'\n{args.hours:g} h navigation from the own alignment ({args.align_minutes:g} '
              f'min) and from the truth, {args.seeds} seeds [nmi]')
        print(_format(rows, NAVIGATION_COLUMNS))
        report['navigation'] = rows
        report['navigation_runs'] = [r['summary'] for r in results]
    if 'aided' in parts:
        aided_seeds = range(1, (args.aided_seeds or args.seeds) + 1)
        jobs = [job('aided', m, 'zha16', s, fix_period_s=args.fix_period_s,
                    fix_sigma_m=args.fix_sigma_m) for m in MOUNTS for s in aided_seeds]
        results = _run_jobs(jobs, _navigation_job, args.jobs, 'aided')
        rows = []
        for mount in MOUNTS:
            figures = [r['aided'] for r in results if r['job'].mount == mount]
            rows.append({'mount': mount, 'seeds': len(figures),
                         'north_within_3sigma_min': min(f['north_within_3sigma'] for f in figures),
                         'east_within_3sigma_min': min(f['east_within_3sigma'] for f in figures),
                         'both_within_3sigma_mean': float(np.mean(
                             [f['both_within_3sigma'] for f in figures])),
                         'both_within_3sigma_min': min(f['both_within_3sigma'] for f in figures),
                         'north_z2_mean': float(np.mean([f['north_z2'] for f in figures])),
                         'east_z2_mean': float(np.mean([f['east_z2'] for f in figures]))})
            # The worst seed that seeds behaving like this mounting's pool give (the share
            # is a mean over correlated fix intervals, not over independent records).
            rows[-1]['worst_expected_median'], rows[-1]['worst_expected_p5'] = \
                worst_share_reference([f['intervals'] for f in figures], len(figures))
        print(f'\nAided {args.hours:g} h (fix every {args.fix_period_s:g} s, sigma '
              f'{args.fix_sigma_m:g} m): share of the epochs within 3-sigma')
        print(_format(rows, (('mount', 'mount', ''), ('seeds', 'seeds', 'd'),
                             ('north_within_3sigma_min', 'North, worst seed', '.4f'),
                             ('east_within_3sigma_min', 'East, worst seed', '.4f'),
                             ('both_within_3sigma_mean', 'both, mean', '.4f'),
                             ('both_within_3sigma_min', 'both, worst seed', '.4f'),
                             ('worst_expected_median', 'worst expected', '.4f'),
                             ('worst_expected_p5', '5 %', '.4f'),
                             ('north_z2_mean', 'z^2 N', '.3f'),
                             ('east_z2_mean', 'z^2 E', '.3f'))))
        print('(worst expected: median and 5th percentile of the worst of as many seeds '
              'drawn, fix interval by fix interval, from all seeds of the mounting; z^2: mean '
              'squared error over sigma, 1 when consistent)')
        plot_aided(results, out / 'study_aided.png', args.fix_period_s, args.fix_sigma_m)
        report['aided'] = rows
    if 'cost' in parts:
        rows = cost_figures(args.hours, args.config, args.cost_pairs, args.align_minutes)
        print(f'\nCost: wall time of rins simulate --hours {args.hours:g} --no-bag, '
              f'{args.cost_pairs} process pairs in turn (filter / plain)')
        print(_format(rows, (('variant', 'variant', ''), ('plain_median_s', 'plain [s]', '.2f'),
                             ('filter_median_s', 'filter [s]', '.2f'),
                             ('ratio_median', 'ratio median', '.3f'),
                             ('ratio_min', 'min', '.3f'), ('ratio_max', 'max', '.3f'))))
        report['cost'] = rows
    write_json(out / 'study.json', report)
    print(f'\nwritten: {out}/study.json and the PNGs')
    return 0
