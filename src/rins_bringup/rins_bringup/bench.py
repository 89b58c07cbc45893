"""
``rins bench``: the speed of the batch pipeline on this machine, printed with the machine.

Measures whole processes (``rins simulate`` and ``rins compare`` as subprocesses, wall time
and peak resident memory from the kernel's accounting of the finished child), and, in the
same run, the speed of the identical truth-plus-navigation step interpreted by Python
sample by sample (the compiled kernels' own Python source), as a ratio.
"""

import argparse
import os
from pathlib import Path
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np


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


def timed_child(argv: list[str]) -> tuple[float, float, int]:
    """Run a command; return wall seconds, peak RSS (MiB) of the child, exit status."""
    start = time.perf_counter()
    process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    # ru_maxrss is in KiB on Linux: the largest resident set of the waited-for process tree
    # member (the child itself, or its largest descendant for process pools).
    return wall, usage.ru_maxrss / 1024.0, os.waitstatus_to_exitcode(status)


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


def live_speed(rate_hz: float, duration_s: float) -> tuple[float, bool, str]:
    """
    Run the live system at ``--rate max`` for ``duration_s`` simulated seconds.

    Returns the achieved factor (simulated seconds per wall second of the whole launch,
    process start-up and shutdown included, so a conservative figure), whether every sample
    reached the bag, and a one-line count summary.
    """
    from rins_bringup.bag import bag_topics

    with tempfile.TemporaryDirectory() as tmp:
        config = Path(tmp) / 'rate.yaml'
        config.write_text(f'turntable_node:\n  ros__parameters:\n    rate_hz: {rate_hz!r}\n')
        bag = Path(tmp) / 'bag'
        wall, _, status = timed_child([sys.executable, '-m', 'rins_bringup.cli', 'launch',
                                       '--config', str(config), '--rate', 'max',
                                       '--duration', str(duration_s), '--bag', str(bag)])
        n = int(round(duration_s * rate_hz))
        topics = bag_topics(bag) if (bag / 'metadata.yaml').exists() else {}
        imu = topics.get('/imu/data_raw', ('', 0))[1]
        joints = topics.get('/turntable/joint_states', ('', 0))[1]
        complete = status == 0 and imu == n and joints == n + 1
        return duration_s / wall, complete, (f'exit {status}, /imu/data_raw {imu}/{n}, '
                                              f'/turntable/joint_states {joints}/{n + 1}')


def bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--hours', type=float, default=72.0,
                        help='simulated hours per run (default 72)')
    parser.add_argument('--python-samples', type=int, default=2000,
                        help='samples for the per-sample Python comparison (default 2000)')
    parser.add_argument('--live', action='store_true',
                        help='also measure the live system (separate processes, DDS) at max '
                        'rate for 100 Hz and 400 Hz IMUs, with zero-loss checks')
    parser.add_argument('--live-seconds', type=float, default=120.0,
                        help='simulated seconds of each live run (default 120)')


def bench_run(args: argparse.Namespace) -> int:
    rins = [sys.executable, '-m', 'rins_bringup.cli']
    samples = int(round(args.hours * 3600 * 100))
    print(f'machine: {machine()}')
    print(f'workload: zha16, Table 4 errors, seed 1, {args.hours:g} h at 100 Hz '
          f'= {samples} IMU samples per mounting\n')
    with tempfile.TemporaryDirectory() as tmp:
        wall, rss, status = timed_child(
            rins + ['simulate', '--hours', str(args.hours), '--no-bag', '--out', tmp + '/s'])
        print(f'one mounting (truth + errors + navigation + error figures): {wall:7.2f} s wall, '
              f'{wall / samples * 1e6:6.3f} us/sample, {args.hours * 3600 / wall:9.0f}x real '
              f'time, peak RSS {rss:6.0f} MiB, exit {status}')
        plain = wall
        wall, rss, status = timed_child(
            rins + ['simulate', '--hours', str(args.hours), '--no-bag', '--start', 'align',
                    '--out', tmp + '/a'])
        print(f'the same from its own alignment (30 min more, Kalman filter throughout): '
              f'{wall:7.2f} s wall, {wall / plain:.2f} times the plain run (one pair; '
              f'rins align-study --parts cost runs pairs), peak RSS {rss:6.0f} MiB, '
              f'exit {status}')
        wall, rss, status = timed_child(
            rins + ['compare', '--hours', str(args.hours), '--out', tmp + '/c'])
        size = sum(f.stat().st_size for f in Path(tmp, 'c').rglob('*.mcap'))
        print(f'rins compare (2 mountings, bags, figures):                 {wall:7.2f} s wall, '
              f'{wall / (2 * samples) * 1e6:6.3f} us/sample, peak RSS {rss:6.0f} MiB '
              f'(largest process), bags {size / 2**20:.0f} MiB, exit {status}')
    compiled_us = step_speed(200_000, per_sample=False)
    python_us = python_speed(args.python_samples)
    print(f'\nthe same step in-process: compiled, chunked {compiled_us:.3f} us/sample '
          f'(200000 samples); plain Python, one sample at a time {python_us:.1f} us/sample '
          f'({args.python_samples} samples); ratio {python_us / compiled_us:.0f}x')
    if args.live:
        print('\nlive system, rins launch --rate max (start-up included), zero-loss check:')
        for rate_hz in (100.0, 400.0):
            factor, complete, counts = live_speed(rate_hz, args.live_seconds)
            print(f'  {rate_hz:5.0f} Hz IMU: {factor:6.2f}x real time, '
                  f'{"no sample lost" if complete else "INCOMPLETE"} ({counts})')
    return 0
