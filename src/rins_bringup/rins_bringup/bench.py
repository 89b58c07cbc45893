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


def python_per_sample_speed(samples: int) -> tuple[float, float]:
    """
    Microseconds per sample of the same step, compiled and as plain per-sample Python.

    Both use the default configuration (zha16, traditional, Table 4 errors); the Python
    version runs the kernels' source with the interpreter one sample per call, the way a
    straightforward implementation would.
    """
    from rins_bringup.run_config import RunOptions, build_run_config
    from rins_core.batch import BatchRun

    config = build_run_config(None, RunOptions(hours=samples / 100.0 / 3600.0 * 50))
    compiled = BatchRun(config)
    compiled.advance(10)  # compile / load the cache outside the timing
    start = time.perf_counter()
    compiled.advance(samples * 50)
    compiled_us = (time.perf_counter() - start) / (samples * 50) * 1e6
    interpreted = BatchRun(config, interpreted=True)
    start = time.perf_counter()
    for _ in range(samples):
        interpreted.advance(1)
    python_us = (time.perf_counter() - start) / samples * 1e6
    return compiled_us, python_us


def bench_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--hours', type=float, default=72.0,
                        help='simulated hours per run (default 72)')
    parser.add_argument('--python-samples', type=int, default=2000,
                        help='samples for the per-sample Python comparison (default 2000)')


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
        wall, rss, status = timed_child(
            rins + ['compare', '--hours', str(args.hours), '--out', tmp + '/c'])
        size = sum(f.stat().st_size for f in Path(tmp, 'c').rglob('*.mcap'))
        print(f'rins compare (2 mountings, bags, figures):                 {wall:7.2f} s wall, '
              f'{wall / (2 * samples) * 1e6:6.3f} us/sample, peak RSS {rss:6.0f} MiB '
              f'(largest process), bags {size / 2**20:.0f} MiB, exit {status}')
    compiled_us, python_us = python_per_sample_speed(args.python_samples)
    print(f'\nsame step, in-process, {args.python_samples} samples: compiled '
          f'{compiled_us:.3f} us/sample, per-sample Python {python_us:.1f} us/sample, ratio '
          f'{python_us / compiled_us:.0f}x')
    return 0
