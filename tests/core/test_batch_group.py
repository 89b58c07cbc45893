"""
Runs that share their truth (seeds and drawn errors differ): each chunk of the truth is
made once for the group, and every run's result is bit for bit its independent run's.
"""

import dataclasses
from typing import Any

import numpy as np
import pytest

from rins_core.batch import (
    BatchRun,
    Measurements,
    NonFiniteError,
    OutputChunk,
    RunConfig,
    RunResult,
    SharedTruth,
    run_batch,
    run_batch_group,
)
from rins_core.imu_model import default_error_model, draw_errors
from rins_core.params import ConfigError
from rins_core.schedule import builtin_scheme
from rins_core.trajectory import Scenario
from rins_core.turntable import Turntable, TurntableImperfections, mounting_matrix

CHUNK = 6000
"""Samples per chunk: a 200 s run is 4 chunks, the last one short."""


def _config(mount: str, seed: int, draw: str = 'fixed', **changes: Any) -> RunConfig:
    config = RunConfig(scenario=Scenario(), turntable=Turntable(builtin_scheme('zha16')),
                       C_m_p=mounting_matrix(mount), mount=mount,
                       errors=draw_errors(default_error_model(seed), draw), seed=seed,
                       rate_hz=100.0, duration_s=200.0, output_every=10, error_draw=draw)
    return dataclasses.replace(config, **changes)


def _flat(value: object, name: str = '') -> dict[str, object]:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        found: dict[str, object] = {}
        for f in dataclasses.fields(value):
            if f.name not in ('config', 'wall_s'):  # the same object; the machine's time
                found.update(_flat(getattr(value, f.name), f'{name}.{f.name}'))
        return found
    return {name: value}


def _assert_same(a: RunResult, b: RunResult) -> None:
    left, right = _flat(a), _flat(b)
    assert left.keys() == right.keys()
    for key, x in left.items():
        y = right[key]
        if isinstance(x, np.ndarray):
            assert isinstance(y, np.ndarray) and np.array_equal(x, y), key  # bit for bit
        else:
            assert x == y, key


@pytest.mark.parametrize('mount', ['traditional', 'body_diagonal'])
def test_a_group_gives_each_run_its_independent_bits(mount: str) -> None:
    configs = [_config(mount, seed, draw) for seed, draw in
               ((1, 'fixed'), (2, 'fixed'), (3, 'signs'), (4, 'gaussian'))]
    grouped = run_batch_group(configs, chunk=CHUNK)
    for config, result in zip(configs, grouped, strict=True):
        assert isinstance(result, RunResult)
        _assert_same(result, run_batch(config, chunk=CHUNK))
    # The seeds differ, so the runs do: the comparison is not of four copies of one.
    assert len({float(r.summary.lat_nmi.final) for r in grouped}) == len(configs)  # type: ignore[union-attr]


def test_the_truth_of_a_group_is_made_once_per_chunk() -> None:
    shared = SharedTruth(_config('traditional', 1))
    a = shared.increments(0, 100)
    assert shared.increments(0, 100) is a and shared.computed == 1
    shared.increments(100, 200)
    assert shared.computed == 2


def test_runs_of_another_truth_cannot_share_it() -> None:
    with pytest.raises(ConfigError, match='shared truth'):
        run_batch_group([_config('traditional', 1), _config('body_diagonal', 1)])
    with pytest.raises(ConfigError, match='shared truth'):
        run_batch_group([_config('traditional', 1), _config('traditional', 2, rate_hz=200.0)])
    with pytest.raises(ConfigError, match='at least one'):
        run_batch_group([])


def test_a_run_that_fails_leaves_the_others_to_finish(monkeypatch: pytest.MonkeyPatch
                                                       ) -> None:
    navigate = BatchRun.navigate

    def failing(run: BatchRun, m: Measurements) -> OutputChunk:
        if run.config.seed == 2 and m.k0 >= CHUNK:  # its second chunk
            raise NonFiniteError('injected: the navigation solution became non-finite')
        return navigate(run, m)

    monkeypatch.setattr(BatchRun, 'navigate', failing)
    configs = [_config('traditional', seed) for seed in (1, 2, 3)]
    results = run_batch_group(configs, chunk=CHUNK)
    assert isinstance(results[1], NonFiniteError)
    monkeypatch.undo()
    for i in (0, 2):
        assert isinstance(results[i], RunResult)
        _assert_same(results[i], run_batch(configs[i], chunk=CHUNK))  # type: ignore[arg-type]


def test_noisy_encoders_are_shared_only_with_their_seed() -> None:
    # Encoder noise (2 arcsec) and resolution: the group's one stream gives the runs of
    # encoder seed 5 their readings; the run of seed 6 draws its own.
    noisy = Turntable(builtin_scheme('zha16'), TurntableImperfections(
        encoder_resolution=1e-6, encoder_noise=1e-5))
    configs = [_config('traditional', seed, turntable=noisy, encoder_seed=encoder)
               for seed, encoder in ((1, 5), (2, 5), (3, 6))]
    grouped = run_batch_group(configs, chunk=CHUNK)
    for config, result in zip(configs, grouped, strict=True):
        assert isinstance(result, RunResult)
        _assert_same(result, run_batch(config, chunk=CHUNK))
    shared = SharedTruth(configs[0])
    assert shared.gimbals(configs[1]) is shared.gimbals(configs[0]) is not None
    assert shared.gimbals(configs[2]) is None


def test_the_gimbals_of_a_group_are_computed_once_per_chunk() -> None:
    configs = [_config('traditional', seed) for seed in (1, 2, 3)]
    shared = SharedTruth(configs[0])
    runs = [BatchRun(c, truth=shared) for c in configs]
    for run in runs:
        run.advance(CHUNK)
    gimbals = shared.gimbals(configs[0])
    assert gimbals is not None and gimbals.computed == 1 and shared.computed == 1
