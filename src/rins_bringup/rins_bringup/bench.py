"""
``rins bench``: where users wait, timed on this machine and printed with the machine.

Each figure is a whole command as a user runs it (``rins simulate`` with its default bag,
``rins compare``, ``rins sweep``, ``rins launch`` at 100 Hz and 1 kHz), timed from outside:
wall time, and the peak resident memory of its largest process from the kernel's
accounting of the finished child. The machine's load average is printed next to every
figure: on a shared machine the absolute times say more about the neighbours than about
the code.

With ``--reference TREE`` (a checkout of another commit with its own ``.venv``) every
figure is also run by that tree, alternately (this, reference, this, reference, ...), and
the ratio this/reference is taken pair by pair, so that a change of the machine's speed
during the run cancels; the outputs of both are compared as well (the figures and bags of
``simulate`` and ``compare``, every row of the sweep): they must be bit-identical.

The live figures run the system at ``--rate max`` for two durations and take the rate from
their difference, so that start-up and shutdown cancel; every sample must reach the bag.
"""

import argparse
from collections.abc import Iterator
import itertools
import json
import os
from pathlib import Path
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from rins_bringup.align_study import cost_figures
from rins_bringup.workers import process_tree

FIGURES = ('simulate', 'simulate-nobag', 'simulate-align', 'filter-cost', 'compare', 'sweep',
           'live', 'step')
"""Figures ``--figures`` may select; ``sweep`` and ``live`` take minutes."""

TARGETS = {
    'simulate': ('72 h at 100 Hz, one mounting, default bag', 'wall_s', '<=', 8.0),
    'compare': ('rins compare, both mountings, bags and figures', 'wall_s', '<=', 15.0),
    'sweep': ('20 seeds x 2 mountings x 72 h', 'wall_s', '<=', 120.0),
    'live-100': ('live at 100 Hz, lossless', 'factor', '>=', 15.0),
    'live-1000': ('live at 1 kHz, lossless', 'factor', '>=', 1.0),
    'filter-cost': ('a run with the Kalman filter / the pure-inertial run', 'ratio', '<=', 1.3),
}
"""Issue 16's targets, and issue 14's cost of the filter, on this project's 2-core machine, for
the default workload (72 h, 20 seeds); other workloads print their figures without a
verdict."""

PEAK_RSS_TARGET_MIB = 400.0
"""Peak memory of any process of a figure."""


def machine() -> str:
    """CPU model, cores and Python of this machine."""
    model = platform.processor() or 'unknown CPU'
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return (f'{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, '
            f'Python {platform.python_version()}, numpy {np.__version__}')


def load() -> str:
    """The 1-minute load average (runnable processes, all users) as text."""
    try:
        return f'{os.getloadavg()[0]:.1f}'
    except OSError:
        return '?'


PEAK_POLL_S = 0.25
"""Interval of the per-process peak poll: a worker lives for the whole sweep, so its
high-water mark (VmHWM, kept by the kernel) is read long before it exits."""


def _process_peak(pid: int) -> tuple[str, float] | None:
    """A process's role (its command line, shortened) and its VmHWM (MiB), or None if gone."""
    try:
        status = Path(f'/proc/{pid}/status').read_text()
        argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return None
    for line in status.splitlines():
        if line.startswith('VmHWM:'):
            words = [a.decode(errors='replace') for a in argv if a]
            # 'python -m rins_bringup.cli sweep ...' -> 'rins sweep'; a spawned worker
            # shows its multiprocessing entry point.
            if '-m' in words and words.index('-m') + 1 < len(words):
                module = words[words.index('-m') + 1]
                rest = words[words.index('-m') + 2:]
                role = ('rins ' + rest[0] if module == 'rins_bringup.cli' and rest
                        else module)
            elif '-c' in words:
                code = words[words.index('-c') + 1]
                role = ('dask worker (spawned)' if 'multiprocessing' in code
                        else 'python -c')
            else:
                role = Path(words[0]).name if words else '?'
            return role, int(line.split()[1]) / 1024.0
    return None


class ProcessPeaks:
    """
    The peak resident set of every process of a command's tree, polled while it runs.

    ``ru_maxrss`` of the waited child says how large the largest process grew, not which
    it was; this names it (the sweep's client, a Dask worker, ...).
    """

    def __init__(self, pid: int) -> None:
        import threading

        self.peaks: dict[int, tuple[str, float]] = {}
        self._pid = pid
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._poll, name='peaks', daemon=True)
        self._thread.start()

    def _poll(self) -> None:
        while not self._stop.wait(PEAK_POLL_S):
            for pid in process_tree(self._pid):
                found = _process_peak(pid)
                if found is not None and found[1] >= self.peaks.get(pid, ('', 0.0))[1]:
                    self.peaks[pid] = found

    def stop(self) -> list[tuple[str, float]]:
        """Stop polling; (role, peak MiB) of every process seen, largest first."""
        self._stop.set()
        self._thread.join()
        return sorted(self.peaks.values(), key=lambda p: -p[1])


def timed_child(argv: list[str], *, env: dict[str, str] | None = None,
                log: Path | None = None,
                processes: list[tuple[str, float]] | None = None,
                cpu: list[float] | None = None) -> tuple[float, float, int]:
    """
    Run a command; return wall seconds, peak RSS (MiB) and exit status.

    The peak is the largest resident set of the child or of any descendant it waited for
    (the kernel's ``ru_maxrss`` of the waited child). ``processes``, if given, receives
    (role, peak MiB) of every process of the tree (:class:`ProcessPeaks`), largest first;
    ``cpu``, if given, the CPU seconds (user and system) of the child and the descendants
    it waited for: on a shared machine a steadier figure of the work than the wall time.
    """
    out = log.open('ab') if log is not None else subprocess.DEVNULL
    start = time.perf_counter()
    try:
        process = subprocess.Popen(argv, stdout=out, stderr=out, env=env)
        poll = ProcessPeaks(process.pid) if processes is not None else None
        # The peaks are read before the wait reaps the child (its /proc entry goes).
        os.waitid(os.P_PID, process.pid, os.WEXITED | os.WNOWAIT)
        if poll is not None and processes is not None:
            processes.extend(poll.stop())
        _, status, usage = os.wait4(process.pid, 0)
    finally:
        if log is not None:
            out.close()  # type: ignore[union-attr]
    wall = time.perf_counter() - start
    if cpu is not None:
        cpu.append(usage.ru_utime + usage.ru_stime)
    # ru_maxrss is in KiB on Linux.
    return wall, usage.ru_maxrss / 1024.0, os.waitstatus_to_exitcode(status)


class Tree:
    """A checkout whose ``rins`` to time: its Python and the environment its children get."""

    def __init__(self, label: str, python: Path) -> None:
        self.label = label
        self.python = python
        prefix = python.parent.parent
        # Its own ament prefix (the launcher's nodes) and nothing inherited from another tree.
        self.env = {**os.environ, 'AMENT_PREFIX_PATH': str(prefix)}
        self.env.pop('PYTHONPATH', None)

    def rins(self, *args: str) -> list[str]:
        return [str(self.python), '-m', 'rins_bringup.cli', *args]

    @classmethod
    def of(cls, path: str) -> 'Tree':
        python = Path(path) / '.venv' / 'bin' / 'python'
        if not python.is_file():
            from rins_bringup.cli_support import UsageError

            raise UsageError(f'--reference {path!r}: no {python} (run scripts/bootstrap.sh in '
                             'that checkout first)')
        return cls(f'reference {path}', python)


def step_speed(samples: int, *, per_sample: bool) -> float:
    """
    Microseconds per sample of the truth + errors + navigation step, in this process.

    ``per_sample`` advances one sample per call (a straightforward loop); otherwise in
    chunks as the batch runner does.
    """
    from rins_bringup.run_config import RunOptions, build_run_config
    from rins_core.batch import BatchRun

    config = build_run_config(None, RunOptions(hours=(samples + 100) / 100.0 / 3600.0))
    run = BatchRun(config)
    run.advance(100)  # compile / load the cache, and pass the first-sample special case
    start = time.perf_counter()
    if per_sample:
        for _ in range(samples):
            run.advance(1)
    else:
        run.advance(samples)
    return (time.perf_counter() - start) / samples * 1e6


def python_speed(samples: int) -> float:
    """
    Microseconds per sample of the same step interpreted by Python, one sample at a time.

    The identical source runs with numba's compilation switched off (NUMBA_DISABLE_JIT=1)
    in a child process.
    """
    code = ('from rins_bringup.bench import step_speed; '
            f'print(step_speed({samples}, per_sample=True))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            env={**os.environ, 'NUMBA_DISABLE_JIT': '1'}, check=True)
    return float(result.stdout.strip().splitlines()[-1])


def bag_messages(bag: Path) -> list[tuple[str, int, bytes]]:
    """Every message of a bag: (topic, bag time, serialised bytes), in the bag's order."""
    from rins_bringup.bag import read_raw

    return [(topic, stamp, data) for topic, _, stamp, data in read_raw(bag)]


def _messages(bag: Path) -> Iterator[tuple[str, int, bytes]]:
    from rins_bringup.bag import read_raw

    for topic, _, stamp, data in read_raw(bag):
        yield topic, stamp, data


def same_outputs(a: Path, b: Path, kind: str) -> str:
    """Whether two runs' outputs are bit-identical; a short verdict naming what differs."""
    if kind == 'sweep':
        from rins_bringup.sweep import read_rows

        timing = {'wall_s', 'microseconds_per_sample', 'finished_at'}
        rows_a = {r['run_id']: {k: v for k, v in r.items() if k not in timing}
                  for r in read_rows(a)}
        rows_b = {r['run_id']: {k: v for k, v in r.items() if k not in timing}
                  for r in read_rows(b)}
        if rows_a.keys() != rows_b.keys():
            return f'DIFFERENT runs ({len(rows_a)} vs {len(rows_b)})'
        bad = [i for i in rows_a if rows_a[i] != rows_b[i]]
        return (f'bit-identical ({len(rows_a)} rows, every figure and series)' if not bad
                else f'DIFFERENT in {len(bad)} of {len(rows_a)} rows')
    differ = []
    files = sorted(p.relative_to(a) for p in a.rglob('*.json'))
    for name in files:
        left, right = json.loads((a / name).read_text()), json.loads((b / name).read_text())
        for data in (left, right):
            for run in data.get('runs', {'run': data}).values():
                for timing in ('wall_s', 'microseconds_per_sample'):  # the machine's
                    run.pop(timing, None)
        if left != right:
            differ.append(str(name))
    bags = sorted({p.parent.relative_to(a) for p in a.rglob('*.mcap')})
    messages = 0
    for name in bags:
        # Message by message, never a whole bag in memory: this process's size at a fork is
        # what the kernel reports as the peak of the next figure's child (a 72 h compare's
        # bags held in lists made every later figure's peak 1.6 GiB).
        for left, right in itertools.zip_longest(_messages(a / name), _messages(b / name)):
            if left != right:
                differ.append(f'{name}/')
                break
            messages += 1
    if differ:
        return 'DIFFERENT: ' + ', '.join(differ)
    return (f'bit-identical ({len(files)} summaries, {len(bags)} bags, {messages} messages)')


def _live_config(folder: Path, rate_hz: float) -> Path:
    config = folder / f'rate_{rate_hz:g}.yaml'
    config.write_text(f'turntable_node:\n  ros__parameters:\n    rate_hz: {rate_hz!r}\n')
    return config


def live_run(tree: Tree, folder: Path, rate_hz: float, duration_s: float
             ) -> tuple[float, float, bool, str]:
    """
    One ``rins launch --rate max`` of ``duration_s``: wall, peak RSS, lossless, counts.

    Lossless: every IMU sample and joint state in the bag, and the launcher's exit 0.
    """
    from rins_bringup.bag import bag_topics

    bag = folder / f'bag_{rate_hz:g}_{duration_s:g}_{time.monotonic_ns()}'
    wall, rss, status = timed_child(
        tree.rins('launch', '--config', str(_live_config(folder, rate_hz)), '--rate', 'max',
                  '--duration', str(duration_s), '--bag', str(bag)), env=tree.env)
    n = int(round(duration_s * rate_hz))
    topics = bag_topics(bag) if (bag / 'metadata.yaml').exists() else {}
    imu = topics.get('/imu/data_raw', ('', 0))[1]
    joints = topics.get('/turntable/joint_states', ('', 0))[1]
    complete = status == 0 and imu == n and joints == n + 1
    return wall, rss, complete, (f'exit {status}, /imu/data_raw {imu}/{n}, '
                                 f'/turntable/joint_states {joints}/{n + 1}')


def _median_range(values: list[float], fmt: str = '.2f') -> str:
    if len(values) == 1:
        return f'{values[0]:{fmt}}'
    return (f'{statistics.median(values):{fmt}} (min {min(values):{fmt}}, '
            f'max {max(values):{fmt}}, {len(values)} runs)')


def _roles(peaks: dict[str, float]) -> str:
    """'rins sweep 250 MiB, dask worker (spawned) 380 MiB, ...', largest first."""
    if not peaks:
        return 'none seen'
    return ', '.join(f'{role} {mib:.0f} MiB' for role, mib in
                     sorted(peaks.items(), key=lambda item: -item[1]))


def _verdict(key: str, value: float, default_workload: bool) -> str:
    if key not in TARGETS or not default_workload:
        return ''
    what, _, op, limit = TARGETS[key]
    met = value <= limit if op == '<=' else value >= limit
    return f'  [target {op} {limit:g}: {"met" if met else "NOT MET"}]'


class Bench:
    """Runs the figures for this tree (and the reference) and prints them."""

    def __init__(self, args: argparse.Namespace, folder: Path) -> None:
        self.args = args
        self.folder = folder
        self.trees = [Tree('this tree', Path(sys.executable))]
        if args.reference:
            self.trees.append(Tree.of(args.reference))
        self.results: dict[str, Any] = {'machine': machine(), 'figures': {}}
        self.default_workload = args.hours == 72.0 and args.sweep_seeds == 20

    def report(self, key: str, text: str, data: dict[str, Any]) -> None:
        print(text, flush=True)
        self.results['figures'][key] = data

    def command_figure(self, key: str, title: str, argv: list[str], *, outputs: str
                       ) -> None:
        """A batch command, timed in pairs; its outputs compared between the trees."""
        pairs = self.args.pairs
        walls: dict[str, list[float]] = {t.label: [] for t in self.trees}
        peaks: dict[str, list[float]] = {t.label: [] for t in self.trees}
        loads: list[str] = []
        kept: dict[str, Path] = {}
        # Per tree, the largest peak of each kind of process (over its runs).
        roles: dict[str, dict[str, float]] = {t.label: {} for t in self.trees}
        cpus: dict[str, list[float]] = {t.label: [] for t in self.trees}
        for i in range(pairs):
            for tree in self.trees:
                out = self.folder / f'{key}_{len(kept)}_{i}_{time.monotonic_ns()}'
                loads.append(load())
                found: list[tuple[str, float]] = []
                wall, rss, status = timed_child(tree.rins(*argv, '--out', str(out)),
                                                env=tree.env, log=self.folder / 'log.txt',
                                                processes=found, cpu=cpus[tree.label])
                for role, mib in found:
                    roles[tree.label][role] = max(roles[tree.label].get(role, 0.0), mib)
                if status != 0:
                    raise SystemExit(f'rins bench: {tree.label}: rins {" ".join(argv)} '
                                     f'exited {status} (see {self.folder}/log.txt)')
                walls[tree.label].append(wall)
                peaks[tree.label].append(rss)
                kept.setdefault(tree.label, out)
        this = self.trees[0].label
        line = (f'{title}: {_median_range(walls[this])} s wall, peak RSS '
                f'{max(peaks[this]):.0f} MiB, load {"/".join(loads)}')
        value = statistics.median(walls[this])
        line += _verdict(key, value, self.default_workload)
        if max(peaks[this]) > PEAK_RSS_TARGET_MIB:
            line += f'  [peak RSS above {PEAK_RSS_TARGET_MIB:g} MiB]'
        line += (f'\n    CPU {_median_range(cpus[this], ".1f")} s (user + system, all its '
                 'processes); peak per process: ' + _roles(roles[this]))
        data: dict[str, Any] = {'wall_s': walls, 'peak_rss_mib': peaks, 'load': loads,
                                'peak_per_process_mib': roles, 'cpu_s': cpus}
        if len(self.trees) > 1:
            ref = self.trees[1].label
            ratios = [a / b for a, b in zip(walls[this], walls[ref], strict=True)]
            cpu_ratios = [a / b for a, b in zip(cpus[this], cpus[ref], strict=True)]
            identical = same_outputs(kept[this], kept[ref], outputs)
            line += (f'\n    reference: {_median_range(walls[ref])} s wall, peak RSS '
                     f'{max(peaks[ref]):.0f} MiB; this/reference {_median_range(ratios, ".3f")}'
                     f' (pair by pair); outputs {identical}'
                     f'\n    reference CPU {_median_range(cpus[ref], ".1f")} s; this/reference '
                     f'{_median_range(cpu_ratios, ".3f")}; peak per process: '
                     f'{_roles(roles[ref])}')
            data.update(ratio=ratios, outputs=identical, cpu_ratio=cpu_ratios)
        self.report(key, line, data)

    def filter_cost_figure(self) -> None:
        """The filter runs against the pure-inertial run, process pairs in turn (this tree)."""
        rows = cost_figures(self.args.hours, None, self.args.pairs, 30.0)
        lines = [f'{r["variant"]}: {r["ratio_median"]:.3f} (min {r["ratio_min"]:.3f}, max '
                 f'{r["ratio_max"]:.3f}, {r["pairs"]} pairs), {r["filter_median_s"]:.2f} s '
                 f'against {r["plain_median_s"]:.2f} s'
                 + _verdict('filter-cost', r['ratio_median'], self.default_workload)
                 for r in rows]
        self.report('filter-cost', f'cost of the Kalman filter, rins simulate, '
                    f'{self.args.hours:g} h, --no-bag, with it / without it (process pairs '
                    f'in turn), load {load()}:\n    ' + '\n    '.join(lines), {'rows': rows})

    def live_figure(self, rate_hz: float) -> None:
        """Rate of the live system from two durations (start-up and shutdown cancel)."""
        short, long = self.args.live_seconds
        if rate_hz >= 1000.0:
            short, long = short / 10.0, long / 10.0
        key = f'live-{rate_hz:g}'
        data: dict[str, Any] = {}
        lines = []
        for tree in self.trees:
            factors, notes, peaks, loads = [], [], [], []
            for _ in range(self.args.pairs):
                loads.append(load())
                w1, r1, ok1, c1 = live_run(tree, self.folder, rate_hz, short)
                w2, r2, ok2, c2 = live_run(tree, self.folder, rate_hz, long)
                factors.append((long - short) / max(w2 - w1, 1e-9))
                notes.append('no sample lost' if ok1 and ok2 else f'INCOMPLETE ({c1}; {c2})')
                peaks.append(max(r1, r2))
            value = statistics.median(factors)
            lines.append(
                f'{tree.label}: {_median_range(factors)}x real time (from {short:g} s and '
                f'{long:g} s simulated), {", ".join(sorted(set(notes)))}, peak RSS '
                f'{max(peaks):.0f} MiB (largest process), load {"/".join(loads)}'
                + (_verdict(key, value, True) if tree is self.trees[0]
                   and all(n == 'no sample lost' for n in notes) else ''))
            data[tree.label] = {'factor': factors, 'notes': notes, 'load': loads}
        self.report(key, f'live system at {rate_hz:g} Hz, rins launch --rate max:\n    '
                    + '\n    '.join(lines), data)

    def run(self) -> None:
        args = self.args
        figures = args.figures
        hours = str(args.hours)
        if 'simulate' in figures:
            self.command_figure('simulate', f'rins simulate, {args.hours:g} h, default bag',
                                ['simulate', '--hours', hours], outputs='runs')
        if 'simulate-nobag' in figures:
            self.command_figure('simulate-nobag', f'rins simulate, {args.hours:g} h, --no-bag',
                                ['simulate', '--hours', hours, '--no-bag'], outputs='runs')
        if 'simulate-align' in figures:
            # From its own alignment: 30 min more, the Kalman filter throughout (rins
            # align-study --parts cost times its parts in pairs).
            self.command_figure('simulate-align', f'rins simulate, {args.hours:g} h, --no-bag '
                                '--start align', ['simulate', '--hours', hours, '--no-bag',
                                                  '--start', 'align'], outputs='runs')
        if 'filter-cost' in figures:
            self.filter_cost_figure()
        if 'compare' in figures:
            self.command_figure('compare', f'rins compare, {args.hours:g} h (2 mountings, '
                                'bags, figures)', ['compare', '--hours', hours],
                                outputs='runs')
        if 'sweep' in figures:
            self.command_figure(
                'sweep', f'rins sweep, {args.sweep_seeds} seeds x 2 mountings x '
                f'{args.hours:g} h', ['sweep', '--schemes', 'zha16', '--seeds',
                                      f'1-{args.sweep_seeds}', '--hours', hours],
                outputs='sweep')
        if 'live' in figures:
            for rate in args.live_rates:
                self.live_figure(rate)
        if 'step' in figures:
            compiled_us = step_speed(200_000, per_sample=False)
            python_us = python_speed(args.python_samples)
            self.report('step', f'the same step in-process: compiled, chunked '
                        f'{compiled_us:.3f} us/sample (200000 samples); plain Python, one '
                        f'sample at a time {python_us:.1f} us/sample ({args.python_samples} '
                        f'samples); ratio {python_us / compiled_us:.0f}x, load {load()}',
                        {'compiled_us': compiled_us, 'python_us': python_us})


def bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--hours', type=float, default=72.0,
                        help='simulated hours per batch run (default 72)')
    parser.add_argument('--figures', default='simulate,compare,step',
                        help='comma list of ' + ', '.join(FIGURES) + ' (default '
                        'simulate,compare,step; sweep and live take minutes)')
    parser.add_argument('--reference', metavar='TREE',
                        help='also run every figure with the checkout TREE (its .venv), '
                        'alternately, and print this/reference pair by pair and whether the '
                        'outputs are bit-identical')
    parser.add_argument('--pairs', type=int, default=1,
                        help='runs of each figure (per tree; default 1)')
    parser.add_argument('--sweep-seeds', type=int, default=20,
                        help='seeds of the sweep figure (default 20)')
    parser.add_argument('--live-rates', default='100,1000',
                        help='IMU rates of the live figure, Hz (default 100,1000)')
    parser.add_argument('--live-seconds', default='60,180',
                        help='the two simulated durations of a live figure at 100 Hz, s '
                        '(a tenth of them at 1 kHz and faster; default 60,180)')
    parser.add_argument('--python-samples', type=int, default=2000,
                        help='samples for the per-sample Python comparison (default 2000)')
    parser.add_argument('--json', metavar='FILE', help='also write every figure as JSON')
    # Kept for scripts written against the first bench: --live adds the live figure.
    parser.add_argument('--live', action='store_true', help='add the live figure')


def _parse(args: argparse.Namespace) -> None:
    from rins_bringup.cli_support import UsageError

    figures = [f.strip() for f in args.figures.split(',') if f.strip()]
    unknown = sorted(set(figures) - set(FIGURES))
    if unknown:
        raise UsageError(f'--figures {args.figures!r}: {unknown[0]!r}; allowed: a comma list '
                         'of ' + ', '.join(FIGURES))
    if args.live and 'live' not in figures:
        figures.append('live')
    args.figures = figures
    if not (args.hours > 0):
        raise UsageError(f'--hours {args.hours!r}: allowed: > 0')
    if args.pairs < 1:
        raise UsageError(f'--pairs {args.pairs!r}: allowed: >= 1')
    if args.sweep_seeds < 1:
        raise UsageError(f'--sweep-seeds {args.sweep_seeds!r}: allowed: >= 1')
    try:
        args.live_rates = [float(r) for r in args.live_rates.split(',')]
        short, long = (float(s) for s in args.live_seconds.split(','))
    except ValueError:
        raise UsageError(f'--live-rates {args.live_rates!r} / --live-seconds '
                         f'{args.live_seconds!r}: allowed: comma lists of numbers (two '
                         'durations)') from None
    if not 0 < short < long:
        raise UsageError(f'--live-seconds {args.live_seconds!r}: allowed: 0 < first < second')
    args.live_seconds = (short, long)
    if args.reference:
        Tree.of(args.reference)


def bench_run(args: argparse.Namespace) -> int:
    _parse(args)
    print(f'machine: {machine()}; load average {load()} at the start')
    print(f'workload: zha16, Table 4 errors, seed 1, {args.hours:g} h at 100 Hz = '
          f'{int(round(args.hours * 360_000))} IMU samples per mounting; '
          f'{args.pairs} run(s) per figure and tree\n', flush=True)
    with tempfile.TemporaryDirectory(prefix='rins-bench-') as tmp:
        bench = Bench(args, Path(tmp))
        bench.run()
        if args.json:
            Path(args.json).write_text(json.dumps(bench.results, indent=1))
    return 0
