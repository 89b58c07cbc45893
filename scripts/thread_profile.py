"""
Where the time of a ``rins simulate`` or ``rins compare`` goes, per thread and per stage.

Runs the command in this process with timers around its stages (the truth, the IMU errors,
the navigation, the bag writer's parts) and prints, in ns per IMU sample:

- per stage and thread: CPU time (``time.thread_time``) and wall time inside it;
- per thread (the main thread from the command's start, after the imports): its lifetime
  split into time on a CPU, time runnable but waiting for a CPU
  (the kernel's ``/proc/thread-self/schedstat``: other processes, or the run's own threads
  beyond the cores), time waiting on the pipeline's queues, and the rest, which is time
  asleep for the GIL (the queues' waits include some run-queue time, so it can be a little
  negative).

A thread with little queue wait is on the critical path; a large rest says the GIL holds it
back. On a shared machine the run-queue column says how much the neighbours took.

Usage::

    .venv/bin/python scripts/thread_profile.py simulate --hours 8 --out /tmp/prof
    .venv/bin/python scripts/thread_profile.py compare --hours 8 --out /tmp/prof
"""

import collections
from collections.abc import Callable
import functools
import queue
import sys
import threading
import time
from typing import Any

import rins_bringup.bag as bag
import rins_bringup.batch_bag as batch_bag
import rins_bringup.mcap as mcap
import rins_core.batch as batch
import rins_core.imu_model as imu_model
import rins_core.imu_truth as imu_truth

cpu: dict[tuple[str, str], float] = collections.defaultdict(float)
wall: dict[tuple[str, str], float] = collections.defaultdict(float)
calls: collections.Counter[tuple[str, str]] = collections.Counter()
lock = threading.Lock()
WAIT = 'wait: '


def timed(owner: Any, name: str, label: str) -> None:
    """Replace ``owner.name`` by a wrapper adding its CPU and wall time to ``label``."""
    function: Callable[..., Any] = getattr(owner, name)

    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        c0, t0 = time.thread_time(), time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            key = (threading.current_thread().name, label)
            dc, dt = time.thread_time() - c0, time.perf_counter() - t0
            with lock:
                cpu[key] += dc
                wall[key] += dt
                calls[key] += 1

    setattr(owner, name, wrapper)


class _Namespace:
    """A module's attribute replaced by a namespace of timed functions."""


def timed_module_functions(module: Any, attribute: str, names: dict[str, str]) -> None:
    """``module.attribute.f`` timed for each ``f`` in ``names`` (the rest kept)."""
    original = getattr(module, attribute)
    namespace = _Namespace()
    for key in dir(original):
        if not key.startswith('__'):
            setattr(namespace, key, getattr(original, key))
    for function, label in names.items():
        timed(namespace, function, label)
    setattr(module, attribute, namespace)


def schedstat() -> tuple[float, float]:
    """The calling thread's time on a CPU and runnable waiting for one so far, s."""
    with open('/proc/thread-self/schedstat') as stat:
        on_cpu, runnable, _ = stat.read().split()
    return int(on_cpu) / 1e9, int(runnable) / 1e9


def instrument() -> dict[str, tuple[float, float, float]]:
    """Time the stages; return the dict the threads' (lifetime, on CPU, runnable) fill."""
    timed(imu_truth.TruthGenerator, 'increments', 'truth')
    timed(imu_truth.TruthGenerator, 'increments_mounted', 'truth (mountings)')
    timed(imu_model.ImuErrorInjector, 'apply', 'errors')
    timed(imu_model, '_apply_triad', 'errors: kernel (the rest: normal draws)')
    timed(batch.BatchRun, 'integrate', 'navigate: integrate')
    timed(batch.BatchRun, 'outputs', 'navigate: outputs')
    timed(batch_bag.BatchBagSink, 'write', 'bag: all')
    timed(bag.CdrBatch, 'fields', 'bag: CdrTemplate.fields')
    timed(batch_bag, 'odometry_arrays', 'bag: odometry_arrays')
    timed(batch_bag, 'gimbal_transforms', 'bag: gimbal_transforms')
    timed(mcap.McapFileWriter, 'write_template_rows', 'bag: records (with flushes)')
    timed(mcap.McapFileWriter, 'flush', 'bag: chunk flush')
    timed_module_functions(mcap, 'zstd', {'compress': 'bag: zstd'})
    timed_module_functions(mcap, 'zlib', {'crc32': 'bag: crc32'})
    timed(queue.Queue, 'get', WAIT + 'queue get')
    timed(queue.Queue, 'put', WAIT + 'queue put')
    sched: dict[str, tuple[float, float, float]] = {}
    seen: collections.Counter[str] = collections.Counter()
    run = threading.Thread.run

    def profiled_run(self: threading.Thread) -> None:
        seen[self.name] += 1
        if seen[self.name] > 1:  # the second mounting's stages have the same names
            self.name = f'{self.name} #{seen[self.name]}'
        t0 = time.perf_counter()
        r0, d0 = schedstat()
        try:
            run(self)
        finally:
            r1, d1 = schedstat()
            sched[self.name] = (time.perf_counter() - t0, r1 - r0, d1 - d0)

    threading.Thread.run = profiled_run  # type: ignore[method-assign]
    return sched


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in ('simulate', 'compare') or '--hours' not in argv:
        print(__doc__, file=sys.stderr)
        return 2
    hours = float(argv[argv.index('--hours') + 1])
    rate = float(argv[argv.index('--rate-hz') + 1]) if '--rate-hz' in argv else 100.0
    samples = hours * 3600.0 * rate
    sched = instrument()
    from rins_bringup.cli import main as rins

    t0, c0 = time.perf_counter(), time.process_time()
    r0, d0 = schedstat()
    status = rins(argv)
    total, process_cpu = time.perf_counter() - t0, time.process_time() - c0
    r1, d1 = schedstat()
    sched['MainThread'] = (total, r1 - r0, d1 - d0)

    def ns(seconds: float) -> str:
        return f'{seconds / samples * 1e9:8.1f}'

    out = sys.stderr
    print(f'\n{argv[0]}: {samples:.0f} samples per mounting; process {total:.2f} s wall, '
          f'{process_cpu:.2f} s CPU (start-up after the imports included); ns per sample:',
          file=out)
    print(f'{"thread":16s} {"stage":42s} {"CPU":>8s} {"wall":>8s} calls', file=out)
    for key in sorted(cpu, key=lambda k: (k[0], -cpu[k])):
        print(f'{key[0]:16s} {key[1]:42s} {ns(cpu[key])} {ns(wall[key])} {calls[key]}',
              file=out)
    print(f'\n{"thread":16s} {"lifetime":>8s} {"on CPU":>8s} {"runnable":>8s} {"queues":>8s} '
          f'{"GIL":>8s}', file=out)
    for name, (life, on_cpu, runnable) in sched.items():
        queues = sum(v for (thread, stage), v in wall.items()
                     if thread == name and stage.startswith(WAIT))
        print(f'{name:16s} {ns(life)} {ns(on_cpu)} {ns(runnable)} {ns(queues)} '
              f'{ns(life - on_cpu - runnable - queues)}', file=out)
    return status


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
