"""
What the ``rins`` commands share: usage errors, exit statuses, output paths, run options.

The run options are those of ``simulate``, ``compare`` and ``sweep``; ``--rate`` parsing is
shared by ``launch`` and ``replay``.

A command raises :class:`UsageError` (or a :class:`~rins_core.params.ConfigError` from the
core) for bad input, before any work starts; :func:`rins_bringup.cli.main` catches both once
and prints ``rins <command>: error: <message>`` with exit status :data:`EXIT_USAGE`.
"""

import argparse
import math
import os
from pathlib import Path
import time

from rins_bringup.run_config import RunOptions
from rins_core.imu_model import ERROR_DRAWS

EXIT_USAGE = 2
"""Exit status of every command for bad input (argparse's own)."""

EXIT_FAILED = 1
"""Exit status of a command whose work ran but failed (a crash, a halted navigation)."""

EXIT_INTERRUPTED = 130
"""Exit status after Ctrl-C (128 + SIGINT), as a shell reports it."""


class UsageError(Exception):
    """A bad option or input; the message names the option, its value and what to do."""


class RunFailedError(Exception):
    """Work that started and failed (a node died, the disk filled, the result was NaN)."""


def write_text_atomic(path: Path, text: str) -> None:
    """
    Write a whole file or nothing: a temporary file, then a rename.

    A full disk or a crash leaves the previous file (or none), never a truncated one.

    Raises
    ------
    RunFailedError
        When the file cannot be written (the message names it).
    """
    tmp = path.with_name(f'.{path.name}.partial')
    try:
        tmp.write_text(text, encoding='utf-8')
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise RunFailedError(f'{path}: not written: {exc.strerror or exc}') from exc


SECONDS_PER_SAMPLE = 0.5e-6
"""CPU time of one sample of a batch run (truth, errors, navigation): about what ``rins
bench`` measures on a 2-core machine of this project's CI; for estimates only."""

LONGEST_UNCONFIRMED_S = 24 * 3600.0
"""Work estimated to take longer than this (wall) needs ``--yes``."""


def check_budget(*, samples: int, output_bytes: int, folder: Path, workers: int,
                 confirmed: bool, min_free_bytes: int = 64 * 2**20) -> str:
    """
    Refuse work the disk cannot hold, or that would run for days unless confirmed.

    Returns the estimate as text (for the start-up line).

    Raises
    ------
    UsageError
        With the estimated wall time and disk, and what to do.
    """
    import shutil

    wall = samples * SECONDS_PER_SAMPLE / max(1, workers)
    existing = _nearest_existing(folder)
    free = shutil.disk_usage(existing).free
    text = (f'estimated {wall / 3600:.3g} h of wall time on {workers} worker(s) and '
            f'{output_bytes / 2**20:.4g} MiB of output ({free / 2**20:.0f} MiB free)')
    if output_bytes + min_free_bytes > free:
        raise UsageError(f'{text}: not enough disk space in {str(existing)!r}; write '
                         'elsewhere (--out), record less (--no-bag, a lower '
                         '--output-rate-hz) or shorten the run')
    if wall > LONGEST_UNCONFIRMED_S and not confirmed:
        raise UsageError(f'{text}: add --yes to run it anyway')
    return text


def _writable_folder(folder: Path, what: str) -> None:
    if not folder.is_dir():
        raise UsageError(f'{what}: the folder {str(folder)!r} does not exist')
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f'{what}: the folder {str(folder)!r} is not writable')


def _nearest_existing(path: Path) -> Path:
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    return existing if str(existing) else Path('.')


def new_output_path(path: str | Path, *, option: str) -> Path:
    """
    A path to create (a bag or an output folder): it must not exist.

    It may be nested in folders that do not exist yet (``runs/today/bag``, as ``ros2 bag
    record -o`` allows): the nearest one that exists must be a writable folder, and the
    writer creates the rest. Nothing is created here, so input refused later leaves nothing.

    Raises
    ------
    UsageError
        Naming ``option`` and the path.
    """
    out = Path(path)
    what = f'{option} {str(out)!r}'
    if out.exists():
        raise UsageError(f'{what} exists already; allowed: a new path (choose another or '
                         'remove it)')
    _writable_folder(_nearest_existing(out.parent if str(out.parent) else Path('.')), what)
    return out


def output_file(path: str | Path, *, option: str, suffixes: tuple[str, ...] = ()) -> Path:
    """
    A file to (over)write at the end of a run, checked before the run starts.

    Raises
    ------
    UsageError
        If it is a folder, its folder is missing or not writable, the file is not writable,
        or its suffix is not one of ``suffixes`` (when given).
    """
    out = Path(path)
    what = f'{option} {str(out)!r}'
    if suffixes and out.suffix.lower() not in suffixes:
        raise UsageError(f'{what}: allowed: a file ending in ' + ', '.join(suffixes))
    if out.is_dir():
        raise UsageError(f'{what} is a folder; allowed: a file name')
    _writable_folder(out.parent if str(out.parent) else Path('.'), what)
    if out.exists() and not os.access(out, os.W_OK):
        raise UsageError(f'{what}: the file is not writable')
    return out


def output_folder(given: str | None, command: str, *, reserved: list[str] = ()) -> Path:
    """
    The ``--out`` folder of a run, or a new timestamped ``out/<command>-<date>-<time>``.

    An existing ``--out`` folder is allowed (several runs may share one) as long as none of
    the ``reserved`` names in it exists.

    Raises
    ------
    UsageError
        For a ``--out`` that is a file, whose parent folder is missing or unwritable, or that
        already holds one of ``reserved``.
    """
    if given:
        out = Path(given)
        if out.exists() and not out.is_dir():
            raise UsageError(f'--out {given!r} exists and is not a folder')
        # A new --out may be nested (out/run1): the nearest folder that exists must be
        # writable; the run creates the rest.
        _writable_folder(_nearest_existing(out), f'--out {given!r}')
        for name in reserved:
            if (out / name).exists():
                raise UsageError(f'--out {given!r}: {name} exists already; choose another '
                                 'folder or remove it')
        return out
    stamp = time.strftime('%Y%m%d-%H%M%S')
    out = Path('out') / f'{command}-{stamp}'
    suffix = 1
    while out.exists():
        suffix += 1
        out = Path('out') / f'{command}-{stamp}-{suffix}'
    _writable_folder(Path('.'), f'--out (default {str(out)!r})')
    return out


def parse_rate(text: str, *, option: str = '--rate') -> float:
    """
    A pacing option: ``max`` (0: as fast as the consumers allow) or a factor > 0.

    Raises
    ------
    UsageError
        For anything else (``inf`` and ``nan`` included).
    """
    if text == 'max':
        return 0.0
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise UsageError(f'{option} {text!r}: allowed: max, or a finite real-time factor > 0 '
                         '(1 is wall-paced)')
    return value


def add_run_options(parser: argparse.ArgumentParser, *, scheme: bool = True,
                    mount: bool = True, seed: bool = True) -> None:
    """
    The options of a batch run, shared by ``simulate``, ``compare`` and ``sweep``.

    ``compare`` runs both mountings and a sweep takes lists of schemes, mountings and seeds:
    they leave out the single-value options they replace.
    """
    parser.add_argument('--config', metavar='FILE',
                        help='params file (the --params-file format of the nodes)')
    if scheme:
        parser.add_argument('--scheme', help='built-in scheme name or a scheme YAML file '
                            '(default zha16)')
    if mount:
        parser.add_argument('--mount', help='traditional | body_diagonal | custom_matrix | '
                            'custom_euler (default traditional)')
    parser.add_argument('--errors', help='IMU errors: none, all, or a comma list of bias, '
                        'random, scale_factor, installation, gyro_bias, accel_random, ... '
                        '(default all)')
    # Checked with the parameters (imu_sim_node.error_draw), as --errors is.
    parser.add_argument('--error-draw', metavar='|'.join(ERROR_DRAWS),
                        help='bias, scale factor and installation errors of each run: fixed '
                        '(the configured values), signs (random sign per axis and angle) or '
                        'gaussian (configured value as standard deviation), drawn from the '
                        'seed (default fixed)')
    if seed:
        parser.add_argument('--seed', type=int, help='seed of every random process (default 1)')
    parser.add_argument('--hours', type=float, help='simulated hours (default 72)')
    parser.add_argument('--rate-hz', type=float, help='IMU sample rate (default 100)')
    parser.add_argument('--yes', action='store_true',
                        help='run even when the work is estimated to take more than a day')


def run_options(args: argparse.Namespace, **overrides: object) -> RunOptions:
    """The run options given on the command line; ``overrides`` (one sweep run's) win."""
    values = {name: getattr(args, name, None) for name in RunOptions.__dataclass_fields__}
    values.update(overrides)
    return RunOptions(**values)  # type: ignore[arg-type]
