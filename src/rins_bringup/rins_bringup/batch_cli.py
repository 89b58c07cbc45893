"""
``rins simulate`` (one batch run) and ``rins compare`` (the two mountings side by side).

The components run composed in this process: one run with its stages in threads (truth,
IMU errors, navigation, bag), the mountings of a comparison side by side in threads on one
truth; other sets of runs go to worker processes, in parallel on the cores.
"""

import argparse
from collections.abc import Callable, Sequence
import os
from pathlib import Path
import queue
import sys
import threading
from typing import TYPE_CHECKING, Any

from rins_bringup import allocator
from rins_bringup.cli_support import (
    add_run_options,
    check_budget,
    output_file,
    output_folder,
    run_options,
)
from rins_bringup.plots import plot_comparison
from rins_bringup.progress import Progress
from rins_bringup.report import (
    comparison_rows,
    format_comparison,
    rows_to_csv,
    summary_dict,
    write_json,
)
from rins_bringup.run_config import build_run_config
from rins_bringup.workers import worker_manager, worker_pool
from rins_core.batch import RunConfig, RunResult, run_batch, run_batch_mountings, same_truth
from rins_core.config import sample_period_ns
from rins_core.imu_model import imu_message_covariances
from rins_core.strapdown import VERTICAL_CHANNELS

if TYPE_CHECKING:  # imported where a bag is written: rosbags costs start-up time
    from rins_bringup.batch_bag import BatchBagSink

MOUNTS = ('traditional', 'body_diagonal')

MOUNTINGS_CHUNK = 50_000
"""Samples per chunk of runs side by side: half the default, since each of the runs' stages
holds a chunk or two in flight in one process (about 60 MiB instead of 120)."""


def add_start_options(parser: argparse.ArgumentParser) -> None:
    """``--start`` and ``--align-minutes``: of simulate, compare and sweep."""
    parser.add_argument('--start', choices=('truth', 'align'),
                        help='start from the true state (default) or align first at '
                        'mooring; with align, --hours counts from the end of the alignment')
    parser.add_argument('--align-minutes', type=float,
                        help='alignment time from power-on with --start align (default 30)')


def add_batch_output_options(parser: argparse.ArgumentParser) -> None:
    """Output options of simulate and compare (a sweep writes no bags)."""
    parser.add_argument('--output-rate-hz', type=float,
                        help='rate of recorded solutions, errors and bag topics (default 1)')
    add_start_options(parser)
    parser.add_argument('--vertical-channel', choices=tuple(VERTICAL_CHANNELS),
                        help='the vertical channel: held at the start height (default), '
                        'free (integrated, unstable; with --start align the filter damps it '
                        'with the height reference) or damped by a height reference '
                        '(nav_node.aiding_height_period_s, _sigma_m; plain strapdown only)')
    parser.add_argument('--record-imu', action='store_true',
                        help='also record /imu/data_raw at the full rate (large)')
    parser.add_argument('--no-bag', action='store_true', help='do not write bags')


def bag_sink(path: str, config: RunConfig, record_imu: bool) -> 'BatchBagSink':
    """The bag writer of one run: its rate, origin, mounting, IMU noise and filter."""
    from rins_bringup.batch_bag import BatchBagSink

    return BatchBagSink(path, period_ns=sample_period_ns(config.rate_hz),
                        origin=tuple(float(x) for x in config.scenario.position(0.0)),  # type: ignore[arg-type]
                        record_imu=record_imu,
                        imu_variances=_variances(config), C_m_p=config.C_m_p,
                        nav_filter=config.nav_filter, output_every=config.output_every,
                        held_sigma=(config.held_height_sigma,
                                    config.held_vertical_velocity_sigma))


def execute_run(config: RunConfig, bag_path: str | None, record_imu: bool,
                progress_queue: Any = None, key: object = None, *,
                threads: bool = False) -> RunResult:
    """
    One run, optionally writing its bag; the bag is closed whatever happens.

    Runs here or in a worker process (progress goes through ``progress_queue``). With
    ``threads`` the truth and errors of the next chunk are made beside the navigation of
    this one (:func:`rins_core.batch.run_batch`; the same result).
    """
    sink = None if bag_path is None else bag_sink(bag_path, config, record_imu)

    def progress(done: int, total: int) -> None:
        if progress_queue is not None:
            progress_queue.put((key, done))

    try:
        return run_batch(config, on_chunk=sink, on_progress=progress, keep_imu=record_imu,
                         threads=threads)
    finally:
        if sink is not None:
            sink.close()


def execute_mountings(configs: dict[str, RunConfig], out: Path | None, record_imu: bool,
                      bar: Progress) -> dict[str, RunResult]:
    """
    Runs of one motion on several mountings in this process, from one truth.

    :func:`rins_core.batch.run_batch_mountings`, each run writing its bag ``out/bag_<name>``
    (unless ``out`` is None); the bags are closed whatever happens. The results are those
    of :func:`execute_run` of each, bit for bit.
    """
    names = list(configs)
    sinks: list[BatchBagSink | None] = []
    try:
        for name in names:
            config = configs[name]
            sinks.append(None if out is None
                         else bag_sink(str(out / f'bag_{name}'), config, record_imu))

        def progress(j: int, done: int, total: int) -> None:
            bar.update(names[j], done)

        results = run_batch_mountings([configs[n] for n in names], on_chunk=sinks,
                                      on_progress=progress, keep_imu=record_imu,
                                      chunk=MOUNTINGS_CHUNK)
    finally:
        failure: BaseException | None = None
        for sink in sinks:
            if sink is not None:
                try:
                    sink.close()
                except BaseException as exc:  # noqa: BLE001 - every bag is closed first
                    failure = failure or exc
        if failure is not None:
            raise failure
    _release_freed_memory()
    return dict(zip(names, results, strict=True))


def _release_freed_memory() -> None:
    """
    Hand the memory the finished runs' threads freed back to the system (glibc only).

    Each thread allocates from a malloc arena of its own, and what it frees stays there:
    the figures drawn next (in the main thread's arena) would add to it, not reuse it
    (measured: compare's peak 530 MiB at 72 h, 400 of them before the figures).
    """
    import ctypes

    try:
        libc = ctypes.CDLL(None)
        trim = libc.malloc_trim
    except (OSError, AttributeError):
        return  # not glibc: nothing to do
    trim.argtypes = [ctypes.c_size_t]
    trim(0)


def draw_side_by_side(figures: Sequence[tuple[Path, Callable[[], None]]]) -> None:
    """
    Draw independent figures at once: the first here, each other one in a forked process.

    matplotlib holds the GIL while it draws, so threads would take turns; a forked child
    has the results already (its pages are the parent's until written) and writes its file
    itself. On one core, or without ``fork``, the figures are drawn in turn.

    Raises
    ------
    RuntimeError
        If a child failed (its traceback is on stderr), naming its figure.
    """
    import multiprocessing

    if (os.cpu_count() or 1) < 2 or 'fork' not in multiprocessing.get_all_start_methods():
        for _, draw in figures:
            draw()
        return
    context = multiprocessing.get_context('fork')
    children = [(path, context.Process(target=draw, name=f'figure {path.name}'))
                for path, draw in figures[1:]]
    for _, child in children:
        child.start()
    try:
        figures[0][1]()
    finally:
        for _, child in children:
            child.join()
    failed = [f'{path} (exit {child.exitcode})' for path, child in children if child.exitcode]
    if failed:
        raise RuntimeError(f'drawing failed: {", ".join(failed)}; its error is above')


def _budget(configs: dict[str, RunConfig], out: Path, args: argparse.Namespace) -> str:
    """The disk and time check of simulate and compare (their figures and JSON are small)."""
    from rins_bringup.batch_bag import estimated_bag_bytes

    bags = 0 if args.no_bag else sum(
        estimated_bag_bytes(c.n_samples, c.output_every, record_imu=args.record_imu)
        for c in configs.values())
    return check_budget(samples=sum(c.n_samples for c in configs.values()),
                        output_bytes=bags + 2**20, folder=out,
                        workers=min(len(configs), os.cpu_count() or 1), confirmed=args.yes)


def _variances(config: RunConfig) -> tuple[list[float], list[float]]:
    gyro, accel = imu_message_covariances(config.errors, config.rate_hz)
    return [float(v) for v in gyro.diagonal()], [float(v) for v in accel.diagonal()]


def _pump(progress_queue: Any, bar: Progress, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            key, done = progress_queue.get(timeout=0.1)
        except queue.Empty:
            continue
        bar.update(key, done)


class _BarQueue:
    """The ``progress_queue`` of :func:`execute_run` for a run in this process: the bar."""

    def __init__(self, bar: Progress) -> None:
        self._bar = bar

    def put(self, item: tuple[object, int]) -> None:
        self._bar.update(*item)


def run_parallel(configs: dict[str, RunConfig], out: Path | None, record_imu: bool,
                 *, label: str) -> dict[str, RunResult]:
    """
    Run several configurations with one progress bar.

    In this process when they are one run or the mountings of one motion
    (:func:`execute_mountings`), else in parallel processes.
    """
    total = sum(c.n_samples for c in configs.values())
    rate = next(iter(configs.values())).rate_hz
    bar = Progress(total, rate_hz=rate, label=label, runs=len(configs))
    cores = os.cpu_count() or 1
    if len(configs) == 1:
        # One run: in this process (a worker process would import everything and load the
        # compiled kernels again, about a second), its stages in threads on a second core.
        ((name, cfg),) = configs.items()
        result = execute_run(cfg, None if out is None else str(out / f'bag_{name}'),
                             record_imu, _BarQueue(bar), name, threads=cores >= 2)
        bar.update(name, cfg.n_samples)
        bar.finish()
        return {name: result}
    first = next(iter(configs.values()))
    if cores >= 2 and all(same_truth(first, c, mounting=False)
                          and c.n_samples == first.n_samples for c in configs.values()):
        # The mountings of one motion (rins compare): one truth for all, each run's errors
        # and navigation in threads of this process.
        results = execute_mountings(configs, out, record_imu, bar)
        bar.finish()
        return results
    jobs = min(len(configs), cores)
    # A core free per run: each run's truth beside its navigation (the same bits).
    threads = cores >= 2 * jobs
    with worker_manager() as manager:
        progress_queue = manager.Queue()
        stop = threading.Event()
        pump = threading.Thread(target=_pump, args=(progress_queue, bar, stop), daemon=True)
        pump.start()
        try:
            with worker_pool(jobs) as pool:
                futures = {
                    name: pool.submit(
                        execute_run, cfg,
                        None if out is None else str(out / f'bag_{name}'),
                        record_imu, progress_queue, name, threads=threads)
                    for name, cfg in configs.items()
                }
                results = {name: f.result() for name, f in futures.items()}
        finally:
            stop.set()
            pump.join()
    for name, cfg in configs.items():
        bar.update(name, cfg.n_samples)
    bar.finish()
    return results


def simulate_arguments(parser: argparse.ArgumentParser) -> None:
    add_run_options(parser)
    add_batch_output_options(parser)
    parser.add_argument('--out', metavar='DIR',
                        help='output folder for the bag and summary (default: a new '
                        'out/simulate-<date>-<time>)')
    parser.add_argument('--summary-json', metavar='FILE',
                        help='also write the summary JSON here')


def simulate_run(args: argparse.Namespace) -> int:
    config = build_run_config(args.config, run_options(args))
    out = output_folder(args.out, 'simulate', reserved=[] if args.no_bag else ['bag'])
    if args.summary_json:
        output_file(args.summary_json, option='--summary-json', suffixes=('.json',))
    budget = _budget({'run': config}, out, args)
    out.mkdir(parents=True, exist_ok=True)
    # One run in one process: its chunks' temporaries reused from the heap. Not for compare,
    # whose two mountings' heaps then kept its peak above 400 MiB for no time saved.
    allocator.reuse_freed_chunks()
    print(f'rins simulate: {config.label}, errors {args.errors or "all"}, seed {config.seed}, '
          f'error draw {config.error_draw}, {config.duration_s / 3600:g} h at '
          f'{config.rate_hz:g} Hz ({config.n_samples} samples; {budget})', file=sys.stderr)
    results = run_parallel({config.mount: config}, None if args.no_bag else out,
                           args.record_imu, label='simulate ')
    result = results[config.mount]
    if not args.no_bag:
        (out / f'bag_{config.mount}').rename(out / 'bag')
    summary = summary_dict(result)
    write_json(out / 'summary.json', summary)
    if args.summary_json:
        write_json(Path(args.summary_json), summary)
    shown = [*_KEYS_SHOWN, *(k for k in _ALIGNMENT_KEYS if k in summary), 'samples', 'wall_s']
    for key in shown:
        print(f'{key:32s} {summary[key]}')
    return 0


_ALIGNMENT_KEYS = ('alignment_heading_error_arcsec', 'alignment_level_error_arcsec',
                   'alignment_heading_sigma_arcsec')

_KEYS_SHOWN = ('lat_error_final_nmi', 'lat_error_max_nmi', 'lon_error_final_nmi',
               'lon_error_max_nmi', 'attitude_error_rms_arcsec', 'velocity_error_rms_mps')


def compare_arguments(parser: argparse.ArgumentParser) -> None:
    add_run_options(parser, mount=False)
    add_batch_output_options(parser)
    parser.add_argument('--out', metavar='DIR',
                        help='output folder: table, figures, bags (default: a new '
                        'out/compare-<date>-<time>)')


def compare_run(args: argparse.Namespace) -> int:
    configs = {m: build_run_config(args.config, run_options(args, mount=m)) for m in MOUNTS}
    out = output_folder(args.out, 'compare',
                        reserved=[] if args.no_bag else [f'bag_{m}' for m in MOUNTS])
    budget = _budget(configs, out, args)
    out.mkdir(parents=True, exist_ok=True)
    first = configs['traditional']
    hours = first.duration_s / 3600
    print(f'rins compare: {first.turntable.scheme.name}, traditional vs body-diagonal, '
          f'errors {args.errors or "all"}, seed {first.seed}, error draw {first.error_draw}, '
          f'{hours:g} h at {first.rate_hz:g} Hz, {len(MOUNTS)} runs in parallel; {budget}',
          file=sys.stderr)
    results = run_parallel(configs, None if args.no_bag else out, args.record_imu,
                           label='compare ')
    summaries = {m: summary_dict(r) for m, r in results.items()}
    rows = comparison_rows(summaries['traditional'], summaries['body_diagonal'])
    title = (f'{first.turntable.scheme.name}, {hours:g} h at {first.rate_hz:g} Hz, errors '
             f'{args.errors or "all"}, seed {first.seed}, error draw {first.error_draw}')
    print(format_comparison(rows, title='rins compare: ' + title))
    (out / 'compare.csv').write_text(rows_to_csv(rows))
    write_json(out / 'compare.json', {'runs': summaries, 'comparison': rows})
    cycle = first.turntable.profile.period
    draw_side_by_side([
        (out / 'errors.png', lambda: plot_comparison(
            results, out / 'errors.png', title=f'Navigation errors: {title}')),
        (out / 'errors_first_cycle.png', lambda: plot_comparison(
            results, out / 'errors_first_cycle.png', window_s=(0.0, cycle),
            title=f'First rotation cycle ({cycle:g} s): {title}')),
    ])
    print(f'\nwritten: {out}/compare.csv, compare.json, errors.png, errors_first_cycle.png'
          + ('' if args.no_bag else ', ' + ', '.join(f'bag_{m}/' for m in MOUNTS)))
    return 0
