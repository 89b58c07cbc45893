"""
``rins calibrate``: system-level self-calibration of the IMU on its turntable (issue 15).

One run (the default): a calibration of ``--hours`` (2) from power-on on the calibration
scheme (``calib6`` unless ``--scheme``; the filter at the rate the scheme needs,
:func:`rins_core.calibration.calibration_filter_rate`), on the swaying moored ship of the
params file (or ``--static`` for a still base), with the Kalman filter of
:mod:`rins_core.calibration`. It prints per term the estimate, the filter's 1-sigma and (a
simulation) the true value and the error, and writes into ``--out``:

- ``calibration.yaml``: the nav node's ``calibrated_*`` parameters, a params file for
  ``--config`` of ``rins simulate`` (with the same ``--seed`` and ``--error-draw``, so the
  simulated IMU has the errors that were calibrated);
- ``summary.json`` (also ``--summary-json FILE``): ``{"terms": {key: {"estimate", "sigma",
  "truth", "error"}}}`` in the units of each key;
- ``calibration_sigma.png``: the filter's sigma of every term against time.

``--study``: the Monte Carlo of the calibration over ``--seeds`` and both mountings (per
term: the spread of the truth, the estimation error's 50th and 95th percentiles of its
absolute value, the filter's sigma and its ratio to the error RMS), then, for the first
``--nav-seeds`` of them, ``--nav-hours`` of navigation on zha16 after the navigator's own
alignment (``--nav-align-minutes``) without and with the calibration: with all errors (noise
on) and with the deterministic ones only (``bias,scale_factor,installation``), or one of them
(``--nav-errors``). Each term row says whether the issue's target is met (the p95, and sigma
within 1.5 of the error RMS); ``study_terms.png`` shows them. Not from the
true state: the calibration leaves both triads rotated by the accelerometers' unobservable
rotation (:mod:`rins_core.calibration`), so the true attitude of ``m`` is an initial
attitude error of that size for a calibrated navigator, while its own alignment finds the
frame it navigates in. Tables printed and written to ``study.json`` with every run's values.
"""

import argparse
import dataclasses
import os
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np
import yaml

from rins_bringup.cli_support import UsageError, output_file, output_folder
from rins_bringup.plots import MOUNT_COLORS, new_figure, save_figure
from rins_bringup.progress import Progress
from rins_bringup.report import write_json
from rins_bringup.run_config import RunOptions, build_run_config
from rins_bringup.workers import worker_pool
from rins_core.batch import RunConfig, run_batch
from rins_core.calibration import (
    CALIBRATION_SCHEME,
    DEFAULT_HOURS,
    TERMS,
    CalibrationResult,
    calibration_parameters,
    run_calibration,
)

MOUNTS = ('traditional', 'body_diagonal')
DETERMINISTIC_ERRORS = 'bias,scale_factor,installation'
"""The ``--errors`` of the deterministic part of the navigation error."""
NAV_ERRORS = ('both', 'deterministic', 'all')
"""Choices of ``--nav-errors``."""
NAV_CASES = {'both': ('all', DETERMINISTIC_ERRORS), 'deterministic': (DETERMINISTIC_ERRORS,),
             'all': ('all',)}
"""The ``--errors`` of the navigation runs of each ``--nav-errors``."""

TARGET_P95 = {'gyro_bias_deg_per_h': 0.0003, 'gyro_scale_factor_ppm': 0.5,
              'gyro_installation_arcsec': 0.5, 'accel_bias_ug': 2.0,
              'accel_scale_factor_ppm': 1.0, 'accel_installation_arcsec': 1.0}
"""Issue 15's targets: the 95th percentile of the absolute estimation error, per term (its
key's units), over 20 seeds of gaussian draws and at most 2 h of calibration."""
CONSISTENCY_FACTOR = 1.5
"""Issue 15's consistency target: the filter's sigma within this factor of the Monte Carlo
spread (the error RMS), either way."""
NAV_RATIO_TARGET = 0.2
"""Issue 15's target: the calibrated deterministic 72 h position error at most a fifth of the
uncalibrated one."""


def calibrate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', metavar='FILE',
                        help='params file (the --params-file format of the nodes): the IMU, '
                        'the scenario, the filter priors')
    parser.add_argument('--scheme', help=f'calibration scheme, built-in name or YAML file '
                        f'(default {CALIBRATION_SCHEME})')
    parser.add_argument('--mount', help='traditional | body_diagonal | custom_matrix | '
                        'custom_euler (default traditional)')
    parser.add_argument('--errors', help='IMU errors: none, all, or a comma list '
                        '(default all)')
    parser.add_argument('--error-draw', help='fixed | signs | gaussian (default fixed)')
    parser.add_argument('--seed', type=int, help='seed of every random process (default 1)')
    parser.add_argument('--hours', type=float, default=DEFAULT_HOURS,
                        help=f'calibration time from power-on (default {DEFAULT_HOURS:g})')
    parser.add_argument('--rate-hz', type=float, help='IMU sample rate (default 100)')
    parser.add_argument('--out', metavar='DIR', help='output folder (default: a new '
                        'out/calibrate-<date>-<time>)')
    parser.add_argument('--summary-json', metavar='FILE',
                        help='also write the summary JSON here')
    parser.add_argument('--study', action='store_true',
                        help='the Monte Carlo study over --seeds and both mountings')
    parser.add_argument('--seeds', default='1-20',
                        help='seeds of the study: N, A-B or a comma list (default 1-20)')
    parser.add_argument('--nav-seeds', type=int, default=5,
                        help='first seeds of the study that also navigate (default 5; 0: '
                        'none)')
    parser.add_argument('--nav-errors', choices=NAV_ERRORS, default='both',
                        help='IMU errors of the navigation of the study: deterministic ('
                        f'{DETERMINISTIC_ERRORS}), all, or both (default both)')
    parser.add_argument('--nav-hours', type=float, default=72.0,
                        help='navigation hours of the study (default 72)')
    parser.add_argument('--nav-align-minutes', type=float, default=30.0,
                        help='alignment before the navigation of the study (default 30)')
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1,
                        help='worker processes of the study (default: the cores)')


def parse_seeds(text: str) -> list[int]:
    """``N`` (1..N), ``A-B`` or ``a,b,c``; UsageError otherwise."""
    try:
        if ',' in text:
            seeds = [int(s) for s in text.split(',')]
        elif '-' in text.strip('-'):
            a, b = text.split('-')
            seeds = list(range(int(a), int(b) + 1))
        else:
            seeds = list(range(1, int(text) + 1))
    except ValueError:
        seeds = []
    if not seeds:
        raise UsageError(f'--seeds = {text!r}: allowed: N, A-B (A <= B) or a comma list')
    return seeds


def calibration_run_config(args: argparse.Namespace, **overrides: Any) -> RunConfig:
    """The run configuration of a calibration from the options (``overrides`` win)."""
    values = {'scheme': args.scheme or CALIBRATION_SCHEME, 'mount': args.mount,
              'errors': args.errors, 'error_draw': args.error_draw, 'seed': args.seed,
              'rate_hz': args.rate_hz, 'start': 'align', 'hours': 1.0 / 3600.0}
    values.update(overrides)
    return build_run_config(args.config, RunOptions(**values))


def term_rows(result: CalibrationResult) -> list[dict[str, Any]]:
    """One row per value of every term (unit-suffixed keys)."""
    rows = []
    for term in TERMS:
        r = result.terms[term.key]
        for index in range(len(r.estimate)):
            rows.append({
                'term': term.key, 'index': index,
                'estimate': float(r.estimate[index]), 'sigma': float(r.sigma[index]),
                'truth': None if r.truth is None else float(r.truth[index]),
                'error': None if r.error is None else float(r.error[index]),
            })
    return rows


def format_terms(result: CalibrationResult) -> str:
    """The printed table: estimate, sigma, truth and error per value."""
    names = {'bias': ('x', 'y', 'z'), 'scale_factor': ('x', 'y', 'z'),
             'installation': ('k12', 'k13', 'k21', 'k23', 'k31', 'k32')}
    lines = [f'{"term":28s} {"":4s} {"estimate":>11s} {"sigma":>9s} {"truth":>11s} '
             f'{"error":>10s} {"err/sigma":>9s}']
    for term in TERMS:
        r = result.terms[term.key]
        for index, label in enumerate(names[term.kind]):
            truth = '' if r.truth is None else f'{r.truth[index]:11.5g}'
            error = '' if r.error is None else f'{r.error[index]:10.4g}'
            ratio = '' if r.error is None else f'{r.error[index] / r.sigma[index]:9.2f}'
            lines.append(f'{term.key:28s} {label:4s} {r.estimate[index]:11.5g} '
                         f'{r.sigma[index]:9.3g} {truth:>11s} {error:>10s} {ratio:>9s}')
    return '\n'.join(lines)


def calibration_yaml(result: CalibrationResult, header: str) -> str:
    """The params file of the calibration: the nav node's ``calibrated_*`` parameters."""
    doc = {'nav_node': {'ros__parameters': calibration_parameters(result.calibration)}}
    comment = ''.join(f'# {line}\n' for line in header.splitlines())
    return comment + yaml.safe_dump(doc, sort_keys=False)


def summary(result: CalibrationResult, config: RunConfig, hours: float) -> dict[str, Any]:
    """The summary JSON of one calibration."""
    terms = {}
    for term in TERMS:
        r = result.terms[term.key]
        terms[term.key] = {
            'estimate': r.estimate.tolist(), 'sigma': r.sigma.tolist(),
            'truth': None if r.truth is None else r.truth.tolist(),
            'error': None if r.error is None else r.error.tolist()}
    return {'scheme': config.turntable.scheme.name, 'mount': config.mount,
            'seed': config.seed, 'error_draw': config.error_draw, 'hours': hours,
            'filter_rate_hz': result.filter_rate_hz,
            'filter_states': list(result.track.labels), 'terms': terms}


def plot_sigma(result: CalibrationResult, path: Path, *, title: str) -> None:
    """The filter's 1-sigma of every term against time, one panel per term, log scale."""
    t = result.track.time / 60.0
    fig = new_figure((15, 8.5), layout='tight')
    axes = fig.subplots(2, 3, sharex=True)
    labels = {'bias': ('x', 'y', 'z'), 'scale_factor': ('x', 'y', 'z'),
              'installation': ('k12', 'k13', 'k21', 'k23', 'k31', 'k32')}
    for ax, term in zip(axes.reshape(-1), TERMS, strict=True):
        sigma = result.sigma_history[term.key]
        for c, label in enumerate(labels[term.kind]):
            ax.semilogy(t, sigma[:, c], lw=1.0, label=label)
        ax.set_title(f'{term.key}: filter 1-sigma')
        ax.grid(alpha=0.3, which='both')
        ax.legend(fontsize=8, ncol=2)
    for ax in axes[1]:
        ax.set_xlabel('time from power-on [min]')
    save_figure(fig, path, title=title)


def _single(args: argparse.Namespace) -> int:
    config = calibration_run_config(args)
    out = output_folder(args.out, 'calibrate', reserved=[
        'calibration.yaml', 'summary.json', 'calibration_sigma.png'])
    if args.summary_json:
        output_file(args.summary_json, option='--summary-json', suffixes=('.json',))
    out.mkdir(parents=True, exist_ok=True)
    title = (f'{config.label}, errors {args.errors or "all"} ({config.error_draw}), seed '
             f'{config.seed}, {args.hours:g} h calibration')
    print(f'rins calibrate: {title}', file=sys.stderr)
    bar = Progress(int(round(args.hours * 3600.0 * config.rate_hz)), rate_hz=config.rate_hz,
                   label='calibrate ')
    result = run_calibration(config, args.hours,
                             on_progress=lambda done, total: bar.update(0, done))
    bar.finish()
    print(format_terms(result))
    header = (f'rins calibrate: {title}\nthe nav node calibrated_* parameters; apply with '
              f'rins simulate --config FILE --seed {config.seed} --error-draw '
              f'{config.error_draw} (the same simulated IMU)')
    (out / 'calibration.yaml').write_text(calibration_yaml(result, header))
    data = summary(result, config, args.hours)
    write_json(out / 'summary.json', data)
    if args.summary_json:
        write_json(Path(args.summary_json), data)
    plot_sigma(result, out / 'calibration_sigma.png', title=f'rins calibrate: {title}')
    print(f'\nwritten: {out}/calibration.yaml, summary.json, calibration_sigma.png')
    return 0


# --- the study ---------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Job:
    """One calibration of the study (picklable)."""

    args: dict[str, Any]
    mount: str
    seed: int
    navigate: bool


def _job(job: _Job) -> dict[str, Any]:
    args = argparse.Namespace(**job.args)
    config = calibration_run_config(args, mount=job.mount, seed=job.seed)
    result = run_calibration(config, args.hours)
    out: dict[str, Any] = {
        'mount': job.mount, 'seed': job.seed,
        'terms': {k: {'estimate': r.estimate, 'sigma': r.sigma, 'truth': r.truth}
                  for k, r in result.terms.items()}}
    if job.navigate:
        out['navigation'] = _navigation(args, job, result)
    return out


def _navigation(args: argparse.Namespace, job: _Job, result: CalibrationResult
                ) -> dict[str, dict[str, float]]:
    """Final and largest position error (nmi) without and with the calibration."""
    figures: dict[str, dict[str, float]] = {}
    for errors in NAV_CASES[args.nav_errors]:
        # From the own alignment: a calibrated IMU navigates in its accelerometers' frame
        # (rins_core.calibration), which the true m attitude of a start from the truth is not.
        options = RunOptions(mount=job.mount, errors=errors, error_draw=args.error_draw,
                             seed=job.seed, rate_hz=args.rate_hz, hours=args.nav_hours,
                             start='align', align_minutes=args.nav_align_minutes)
        base = build_run_config(args.config, options)
        for label, calibration in (('uncalibrated', base.calibration),
                                   ('calibrated', result.calibration)):
            run = run_batch(dataclasses.replace(base, calibration=calibration))
            e = run.errors
            position = np.hypot(e.lat_nmi, e.lon_nmi)
            figures[f'{errors}/{label}'] = {
                'final_position_nmi': float(position[-1]),
                'largest_position_nmi': float(np.max(position)),
                'final_latitude_nmi': float(e.lat_nmi[-1]),
                'final_longitude_nmi': float(e.lon_nmi[-1])}
    return figures


def study_term_table(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per mounting and term (all values pooled): truth spread, |error| p50 / p95, sigma."""
    rows = []
    for mount in MOUNTS:
        group = [r for r in results if r['mount'] == mount]
        if not group:
            continue
        for term in TERMS:
            truth = np.array([r['terms'][term.key]['truth'] for r in group])
            estimate = np.array([r['terms'][term.key]['estimate'] for r in group])
            sigma = np.array([r['terms'][term.key]['sigma'] for r in group])
            error = estimate - truth
            for index in range(truth.shape[1]):
                err = error[:, index]
                rms = float(np.sqrt(np.mean(err**2)))
                sig = float(np.sqrt(np.mean(sigma[:, index]**2)))
                p95 = float(np.percentile(np.abs(err), 95))
                ratio = sig / rms if rms > 0 else float('nan')
                rows.append({
                    'mount': mount, 'term': term.key, 'index': index, 'seeds': len(group),
                    'truth_spread': float(np.std(truth[:, index])),
                    'error_p50': float(np.percentile(np.abs(err), 50)),
                    'error_p95': p95, 'error_rms': rms, 'sigma_rms': sig,
                    'sigma_over_rms': ratio, 'target_p95': TARGET_P95[term.key],
                    'p95_met': p95 <= TARGET_P95[term.key],
                    'consistent': bool(1.0 / CONSISTENCY_FACTOR <= ratio
                                       <= CONSISTENCY_FACTOR)})
    return rows


def format_term_table(rows: list[dict[str, Any]]) -> str:
    """The study's term table; ``p95 met`` against the target, ``1.5`` the consistency."""
    lines = [f'{"mount":14s} {"term":28s} {"i":>2s} {"truth sd":>9s} {"|err| p50":>10s} '
             f'{"|err| p95":>10s} {"target":>7s} {"err RMS":>9s} {"sigma":>9s} '
             f'{"sig/RMS":>8s} {"p95 met":>7s} {"1.5":>4s}']
    for r in rows:
        lines.append(f'{r["mount"]:14s} {r["term"]:28s} {r["index"]:2d} '
                     f'{r["truth_spread"]:9.4g} {r["error_p50"]:10.4g} {r["error_p95"]:10.4g} '
                     f'{r["target_p95"]:7.4g} {r["error_rms"]:9.4g} {r["sigma_rms"]:9.4g} '
                     f'{r["sigma_over_rms"]:8.2f} {"yes" if r["p95_met"] else "no":>7s} '
                     f'{"yes" if r["consistent"] else "no":>4s}')
    return '\n'.join(lines)


def plot_study_terms(rows: list[dict[str, Any]], path: Path, *, title: str) -> None:
    """
    Per term, value and mounting: the error's p95 and RMS against the filter's sigma.

    One panel per term, log scale, the target p95 as a line: a value is consistent when its
    sigma marker sits on its RMS bar (within 1.5), and met when its p95 is under the line.
    """
    labels = {'bias': ('x', 'y', 'z'), 'scale_factor': ('x', 'y', 'z'),
              'installation': ('k12', 'k13', 'k21', 'k23', 'k31', 'k32')}
    fig = new_figure((15, 8.5), layout='tight')
    axes = fig.subplots(2, 3)
    for ax, term in zip(axes.reshape(-1), TERMS, strict=True):
        names = labels[term.kind]
        x = np.arange(len(names))
        for m, mount in enumerate(MOUNTS):
            group = sorted((r for r in rows if r['mount'] == mount and r['term'] == term.key),
                           key=lambda r: int(r['index']))
            if not group:
                continue
            offset = (m - 0.5) * 0.38
            c = MOUNT_COLORS[mount]
            ax.bar(x + offset, [r['error_rms'] for r in group], width=0.36, color=c,
                   alpha=0.35, label=f'{mount}: error RMS')
            ax.plot(x + offset, [r['error_p95'] for r in group], 'v', color=c,
                    label=f'{mount}: |error| p95')
            ax.plot(x + offset, [r['sigma_rms'] for r in group], '_', color='k', ms=14,
                    mew=2, label='filter sigma' if m == 0 else None)
        ax.axhline(TARGET_P95[term.key], color='tab:gray', lw=1, ls='--', label='target p95')
        ax.set_yscale('log')
        ax.set_xticks(x, names)
        ax.set_title(term.key)
        ax.grid(alpha=0.3, which='both', axis='y')
    axes[0, 0].legend(fontsize=7)
    save_figure(fig, path, title=title)


def study_navigation_table(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per mounting and case: mean over the seeds of the position error figures."""
    rows = []
    for mount in MOUNTS:
        group = [r for r in results if r['mount'] == mount and 'navigation' in r]
        if not group:
            continue
        for case in group[0]['navigation']:
            figures = [r['navigation'][case] for r in group]
            row: dict[str, Any] = {'mount': mount, 'case': case, 'seeds': len(group)}
            for key in figures[0]:
                row[key] = float(np.mean([abs(f[key]) for f in figures]))
            rows.append(row)
        for errors in [e for e in ('all', DETERMINISTIC_ERRORS)
                       if f'{e}/calibrated' in group[0]['navigation']]:
            ratios = [r['navigation'][f'{errors}/calibrated']['final_position_nmi']
                      / r['navigation'][f'{errors}/uncalibrated']['final_position_nmi']
                      for r in group]
            rows.append({'mount': mount, 'case': f'{errors}: calibrated / uncalibrated, '
                         'final position, per seed', 'seeds': len(group),
                         'ratio_mean': float(np.mean(ratios)),
                         'ratio_largest': float(np.max(ratios)),
                         'seeds_within_target': int(np.sum(np.array(ratios)
                                                           <= NAV_RATIO_TARGET))})
    return rows


def format_navigation_table(rows: list[dict[str, Any]]) -> str:
    lines = []
    for r in rows:
        if 'ratio_mean' in r:
            lines.append(f'{r["mount"]:14s} {r["case"]}: mean {r["ratio_mean"]:.3f}, largest '
                         f'{r["ratio_largest"]:.3f}, at most {NAV_RATIO_TARGET:g} on '
                         f'{r["seeds_within_target"]} of {r["seeds"]} seeds')
        else:
            lines.append(f'{r["mount"]:14s} {r["case"]:48s} final {r["final_position_nmi"]:.4f}'
                         f' nmi, largest {r["largest_position_nmi"]:.4f} nmi (mean |.| over '
                         f'{r["seeds"]} seeds)')
    return '\n'.join(lines)


def _study(args: argparse.Namespace) -> int:
    seeds = parse_seeds(args.seeds)
    if args.jobs < 1:
        raise UsageError(f'--jobs = {args.jobs!r}: allowed: >= 1')
    if args.nav_seeds < 0:
        raise UsageError(f'--nav-seeds = {args.nav_seeds!r}: allowed: >= 0')
    for mount in MOUNTS:  # every option checked before the work starts
        calibration_run_config(args, mount=mount, seed=seeds[0])
    out = output_folder(args.out, 'calibrate-study', reserved=['study.json',
                                                               'study_terms.png'])
    out.mkdir(parents=True, exist_ok=True)
    plain = {k: v for k, v in vars(args).items() if k != 'func'}
    jobs = [_Job(plain, mount, seed, navigate=seed in seeds[:args.nav_seeds])
            for mount in MOUNTS for seed in seeds]
    start = time.perf_counter()
    results = []
    with worker_pool(args.jobs) as pool:
        futures = [pool.submit(_job, job) for job in jobs]
        for count, future in enumerate(futures, start=1):
            results.append(future.result())
            print(f'\rcalibrate study: {count}/{len(jobs)} runs, '
                  f'{time.perf_counter() - start:.0f} s', end='', file=sys.stderr, flush=True)
    print(file=sys.stderr)
    terms = study_term_table(results)
    navigation = study_navigation_table(results)
    print(f'calibration, {len(seeds)} seeds, {args.hours:g} h, scheme '
          f'{args.scheme or CALIBRATION_SCHEME}, error draw {args.error_draw or "fixed"} '
          '(units of each key; error = estimate - truth):')
    print(format_term_table(terms))
    if navigation:
        print(f'\nnavigation, {args.nav_hours:g} h after a {args.nav_align_minutes:g} min '
              'alignment, without and with the calibration:')
        print(format_navigation_table(navigation))
    wall = time.perf_counter() - start
    print(f'\nwall {wall:.0f} s, load average {os.getloadavg()[0]:.1f}', file=sys.stderr)
    plot_study_terms(terms, out / 'study_terms.png', title=(
        f'rins calibrate --study: {len(seeds)} seeds, {args.hours:g} h, error draw '
        f'{args.error_draw or "fixed"}: |error| p95 and RMS against the filter sigma'))
    runs = [{'mount': r['mount'], 'seed': r['seed'],
             'terms': {k: {name: np.asarray(v).tolist() for name, v in entry.items()}
                       for k, entry in r['terms'].items()},
             **({'navigation': r['navigation']} if 'navigation' in r else {})}
            for r in results]
    write_json(out / 'study.json', {'seeds': seeds, 'hours': args.hours,
                                    'error_draw': args.error_draw,
                                    'nav_errors': args.nav_errors, 'terms': terms,
                                    'navigation': navigation, 'runs': runs, 'wall_s': wall})
    print(f'\nwritten: {out}/study.json, study_terms.png')
    return 0


def calibrate_run(args: argparse.Namespace) -> int:
    if not args.hours > 0:
        raise UsageError(f'--hours = {args.hours!r}: allowed: > 0')
    return _study(args) if args.study else _single(args)
