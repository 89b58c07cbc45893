"""
From the ``rins sweep`` options to validated runs, before anything is submitted.

Every configuration is built and checked on the client; the workers get pickled
:class:`~rins_core.batch.RunConfig` objects, so they need the code, not the files.
"""

import argparse
from collections.abc import Callable, Iterable
from dataclasses import dataclass
import hashlib
import json
from pathlib import Path
from typing import Any

from rins_bringup.cli_support import UsageError, run_options
from rins_bringup.run_config import build_run_config, effective_parameters
from rins_core.batch import RunConfig
from rins_core.params import ConfigError
from rins_core.units import HOUR


class SweepError(UsageError):
    """A bad sweep option or results folder; reported with exit status 2."""


MAX_SEEDS = 1_000_000
"""Most seeds one sweep takes (its plan alone holds a configuration per run)."""


@dataclass(frozen=True)
class RunSpec:
    """
    One run of the sweep: its key, the validated configuration and its store file name.

    Attributes
    ----------
    scheme : str, the --schemes entry (built-in name or scheme file)
    mount : str
    errors : str, the effective ``imu_sim_node.errors``
    error_draw : str, the effective ``imu_sim_node.error_draw``
    seed : int
    hours, rate_hz : float, effective duration and IMU rate
    config_sha256 : str, hash of the params file and scheme file ('' when neither)
    config : RunConfig
    start : str, the effective ``nav_node.start`` (truth | align)
    align_minutes : float, the alignment time before the ``hours`` (0 with truth)
    """

    scheme: str
    mount: str
    errors: str
    error_draw: str
    seed: int
    hours: float
    rate_hz: float
    config_sha256: str
    config: RunConfig
    start: str = 'truth'
    align_minutes: float = 0.0

    def key(self) -> dict[str, Any]:
        """The fields that identify the run in the store."""
        return {'scheme': self.scheme, 'mount': self.mount, 'errors': self.errors,
                'error_draw': self.error_draw, 'seed': self.seed, 'hours': self.hours,
                'rate_hz': self.rate_hz, 'config_sha256': self.config_sha256,
                'start': self.start, 'align_minutes': self.align_minutes}

    @property
    def run_id(self) -> str:
        """
        A stable name of the key: 20 hex digits of its SHA-256.

        A fixed draw hashes the key without ``error_draw``, and a run from the truth without
        ``start`` and ``align_minutes``, so that stores made before those existed keep
        resuming.
        """
        key = self.key()
        if key['error_draw'] == 'fixed':
            del key['error_draw']
        if key['start'] == 'truth':
            del key['start'], key['align_minutes']
        text = json.dumps(key, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    @property
    def label(self) -> str:
        """``scheme/mount/seed``, as the progress lines name the run."""
        return f'{self.scheme}/{self.mount}/{self.seed}'


def parse_list(text: str, *, option: str) -> list[str]:
    """A comma list without empty or repeated items."""
    items = [item.strip() for item in text.split(',')]
    if not all(items):
        raise SweepError(f'{option} {text!r}: empty item in the comma list')
    if len(set(items)) != len(items):
        raise SweepError(f'{option} {text!r}: an item is repeated')
    return items


def parse_seeds(text: str) -> list[int]:
    """Seeds from ``'1-100'``, ``'7'`` or ``'1,3,10-12'`` (ranges inclusive), in order."""
    seeds: list[int] = []
    for item in parse_list(text, option='--seeds'):
        first, dash, last = item.partition('-')
        try:
            lo = int(first)
            hi = int(last) if dash else lo
        except ValueError:
            raise SweepError(f'--seeds {text!r}: {item!r} is not a seed or a range '
                             'FIRST-LAST of non-negative integers') from None
        if lo < 0 or hi < lo:
            raise SweepError(f'--seeds {text!r}: {item!r}: allowed: 0 <= FIRST <= LAST')
        if len(seeds) + hi - lo + 1 > MAX_SEEDS:
            raise SweepError(f'--seeds {text!r}: more than {MAX_SEEDS} seeds; allowed: at '
                             f'most {MAX_SEEDS} per sweep (split it into several sweeps)')
        seeds.extend(range(lo, hi + 1))
    if len(set(seeds)) != len(seeds):
        raise SweepError(f'--seeds {text!r}: a seed is given twice')
    return seeds


SCHEDULER_TIMEOUT_S = 5.0
"""How long a sweep tries to reach ``--scheduler`` before it refuses to start."""


def check_scheduler(address: str) -> None:
    """
    Check that ``--scheduler`` is a ``tcp://HOST:PORT`` address something listens on.

    Raises
    ------
    SweepError
        For a malformed address, or one where nothing answers within
        :data:`SCHEDULER_TIMEOUT_S`.
    """
    import socket
    from urllib.parse import urlsplit

    text = address if '://' in address else f'tcp://{address}'
    try:
        parts = urlsplit(text)
        scheme, host, port = parts.scheme, parts.hostname, parts.port
    except ValueError:
        scheme, host, port = '', None, None
    if scheme != 'tcp' or not host or port is None:
        raise SweepError(f'--scheduler {address!r}: allowed: tcp://HOST:PORT (a Dask '
                         'scheduler address, e.g. tcp://head:8786)')
    try:
        socket.create_connection((host, port), timeout=SCHEDULER_TIMEOUT_S).close()
    except OSError as exc:
        raise SweepError(f'--scheduler {address!r}: no scheduler answers there ({exc}); '
                         'start one (dask scheduler) or drop --scheduler for a local '
                         'cluster') from None


def _file_sha256(paths: Iterable[str | Path]) -> str:
    digest = hashlib.sha256()
    for path in paths:
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()


def plan_runs(args: argparse.Namespace,
              budget: Callable[[int, int], object] | None = None) -> list[RunSpec]:
    """
    Validate every option and build every run's configuration, before any work starts.

    ``budget(samples, runs)`` is called with the totals once the first run of
    each scheme and mounting is checked and before the others are built, so that work too
    large is refused at once.

    Raises
    ------
    SweepError
        Naming the option (or the scheme and mounting whose configuration is bad).
    """
    schemes = parse_list(args.schemes, option='--schemes')
    mounts = parse_list(args.mounts, option='--mounts')
    seeds = parse_seeds(args.seeds)
    if args.workers is not None and args.workers < 1:
        raise SweepError(f'--workers = {args.workers}: allowed: >= 1')
    if args.workers is not None and args.scheduler:
        raise SweepError('--workers: only for the local cluster; an existing cluster '
                         '(--scheduler) has its own workers')
    if args.config is not None and not Path(args.config).is_file():
        raise SweepError(f'--config {args.config!r}: no such file')
    if args.scheduler:
        check_scheduler(args.scheduler)
    if budget is not None:
        samples = 0
        for scheme in schemes:
            for mount in mounts:
                try:
                    first = build_run_config(args.config, run_options(
                        args, scheme=scheme, mount=mount, seed=seeds[0]))
                except ConfigError as exc:
                    raise SweepError(f'--schemes {scheme} with --mounts {mount}: {exc}') \
                        from None
                samples += first.n_samples * len(seeds)
        budget(samples, len(schemes) * len(mounts) * len(seeds))
    runs = []
    for scheme in schemes:
        files = [f for f in (args.config, scheme) if f is not None and Path(f).is_file()]
        sha = _file_sha256(files) if files else ''
        for mount in mounts:
            where = f'--schemes {scheme} with --mounts {mount}'
            try:
                errors = str(effective_parameters(
                    args.config, run_options(args, scheme=scheme, mount=mount, seed=seeds[0]))
                    ['imu_sim_node']['errors'])
                configs = [build_run_config(
                    args.config, run_options(args, scheme=scheme, mount=mount, seed=s))
                    for s in seeds]
            except ConfigError as exc:
                raise SweepError(f'{where}: {exc}') from None
            runs.extend(RunSpec(scheme=scheme, mount=mount, errors=errors,
                                error_draw=c.error_draw, seed=c.seed,
                                hours=c.duration_s / HOUR, rate_hz=c.rate_hz,
                                config_sha256=sha, config=c,
                                start='align' if c.align_s > 0.0 else 'truth',
                                align_minutes=c.align_s / 60.0) for c in configs)
    return runs
