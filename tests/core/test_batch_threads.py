"""
The batch run's two stages in two threads give the bits of the run in one: every output
array of every chunk, both mountings, the plain strapdown and the filter, any chunk size.
"""

import dataclasses
import threading
from typing import Any

import numpy as np
import pytest

from rins_core.batch import (
    BatchRun,
    Measurements,
    MountedTruth,
    NonFiniteError,
    RunConfig,
    run_batch,
    run_batch_mountings,
)
from rins_core.config import NAV_PARAMS, filter_settings_from_params
from rins_core.imu_model import default_error_model
from rins_core.params import ConfigError, defaults
from rins_core.schedule import builtin_scheme
from rins_core.strapdown import StrapdownError
from rins_core.trajectory import Scenario
from rins_core.turntable import Turntable, mounting_matrix


def _config(mount: str, *, nav_filter: bool = False, duration_s: float = 300.0) -> RunConfig:
    settings = None
    if nav_filter:
        settings = filter_settings_from_params(
            {**defaults(NAV_PARAMS), 'start': 'align', 'align_duration_s': 120.0})
    return RunConfig(scenario=Scenario(), turntable=Turntable(builtin_scheme('zha16')),
                     C_m_p=mounting_matrix(mount), mount=mount, errors=default_error_model(7),
                     seed=7, rate_hz=100.0, duration_s=duration_s, output_every=10,
                     nav_filter=settings)


def _arrays(value: object, name: str = '') -> dict[str, object]:
    """Every array (and scalar) inside an output, by a dotted name."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        found: dict[str, object] = {}
        for f in dataclasses.fields(value):
            found.update(_arrays(getattr(value, f.name), f'{name}.{f.name}'))
        return found
    return {name: value}


def _assert_same(serial: list[Any], threaded: list[Any]) -> None:
    assert len(serial) == len(threaded)
    for a, b in zip(serial, threaded, strict=True):
        left, right = _arrays(a), _arrays(b)
        assert left.keys() == right.keys()
        for key in left:
            x, y = left[key], right[key]
            if isinstance(x, np.ndarray):
                # Bit for bit (NaN only where the other has NaN in the same place).
                assert isinstance(y, np.ndarray) and x.dtype == y.dtype, key
                assert np.array_equal(x, y, equal_nan=x.dtype.kind == 'f'), key
            else:
                assert x == y, key


@pytest.mark.parametrize('mount', ['traditional', 'body_diagonal'])
@pytest.mark.parametrize('chunk', [7777, 30_000])
def test_threads_give_the_bits_of_one_thread(mount: str, chunk: int) -> None:
    config = _config(mount)
    serial = list(BatchRun(config, keep_imu=True).chunks(chunk))
    threaded = list(BatchRun(config, keep_imu=True).chunks(chunk, threads=True))
    assert len(serial) == -(-config.n_samples // chunk)
    _assert_same(serial, threaded)


@pytest.mark.parametrize('mount', ['traditional', 'body_diagonal'])
def test_threads_give_the_bits_of_one_thread_with_the_filter(mount: str) -> None:
    config = _config(mount, nav_filter=True, duration_s=60.0)
    serial = list(BatchRun(config).chunks(5000))
    threaded = list(BatchRun(config).chunks(5000, threads=True))
    assert any(o.filter_track is not None for o in serial)
    _assert_same(serial, threaded)


def test_run_batch_with_threads_is_the_same_result() -> None:
    config = _config('body_diagonal', duration_s=120.0)
    a = run_batch(config, chunk=5000)
    b = run_batch(config, chunk=5000, threads=True)
    assert a.samples == b.samples == config.n_samples
    # Everything but the configuration (the same object) and the wall time.
    _assert_same([a.time, a.errors, a.summary], [b.time, b.errors, b.summary])


def test_measurements_out_of_order_are_refused() -> None:
    run = BatchRun(_config('traditional', duration_s=10.0))
    first = run.measure(100)
    second = run.measure(100)
    with pytest.raises(ValueError, match='in order'):
        run.navigate(second)
    run.navigate(first)
    run.navigate(second)
    assert run.samples_done == 200


class InjectedError(RuntimeError):
    pass


def test_a_failure_in_either_stage_fails_the_threaded_run(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # Navigation stage (the caller's thread): measurements the strapdown refuses.
    run = BatchRun(_config('traditional', duration_s=20.0))
    measure = run.measure

    def spoiled(n: int) -> Measurements:
        m = measure(n)
        return dataclasses.replace(m, dtheta_m=np.full_like(m.dtheta_m, np.nan)) \
            if m.k0 >= 1000 else m

    monkeypatch.setattr(run, 'measure', spoiled)
    got = []
    with pytest.raises(StrapdownError, match='non-finite'):
        for out in run.chunks(500, threads=True):
            got.append(out)
    assert len(got) == 2  # the chunks before it, then the failure: never a result
    # Measuring stage (the other thread): its failure is raised in the caller.
    run = BatchRun(_config('traditional', duration_s=20.0))
    measure = run.measure

    calls = []

    def failing(n: int) -> Measurements:
        calls.append(n)
        if len(calls) == 4:
            raise InjectedError('measuring failed')
        return measure(n)

    monkeypatch.setattr(run, 'measure', failing)
    got = []
    with pytest.raises(InjectedError):
        for out in run.chunks(500, threads=True):
            got.append(out)
    assert len(got) == 3


@pytest.mark.parametrize('chunk', [7777, 30_000])
def test_mountings_side_by_side_give_the_bits_of_separate_runs(chunk: int) -> None:
    configs = [_config('traditional'), _config('body_diagonal')]
    separate = [list(BatchRun(c, keep_imu=True).chunks(chunk)) for c in configs]
    got: list[list[Any]] = [[], []]
    results = run_batch_mountings(configs, chunk=chunk, keep_imu=True,
                                  on_chunk=[got[0].append, got[1].append])
    for j, config in enumerate(configs):
        _assert_same(separate[j], got[j])
        alone = run_batch(config, chunk=chunk)
        assert results[j].samples == alone.samples == config.n_samples
        _assert_same([alone.time, alone.errors, alone.summary],
                     [results[j].time, results[j].errors, results[j].summary])


def test_mountings_side_by_side_with_the_filter() -> None:
    configs = [_config(m, nav_filter=True, duration_s=60.0)
               for m in ('traditional', 'body_diagonal')]
    got: list[list[Any]] = [[], []]
    run_batch_mountings(configs, chunk=5000, on_chunk=[got[0].append, got[1].append])
    for j, config in enumerate(configs):
        separate = list(BatchRun(config).chunks(5000))
        assert any(o.filter_track is not None for o in separate)
        _assert_same(separate, got[j])


def test_mounted_truth_refuses_other_motions_and_chunks_out_of_order() -> None:
    a = _config('traditional')
    with pytest.raises(ConfigError, match='scenario, gimbals, rate'):
        MountedTruth([a, dataclasses.replace(a, rate_hz=200.0)], chunk=100)
    with pytest.raises(ConfigError, match='scenario, gimbals, rate'):
        MountedTruth([a, dataclasses.replace(a, duration_s=100.0)], chunk=100)
    truth = MountedTruth([a, _config('body_diagonal')], chunk=100)
    try:
        with pytest.raises(ValueError, match='computed ahead: 1..100'):
            truth.view(0).increments(100, 200)
    finally:
        truth.close()


def test_a_failing_mounting_fails_the_runs_side_by_side(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # One run's navigation fails in its third chunk: raised in the caller, never a result,
    # and the threads stop (the test would hang otherwise).
    # (The integration is where a non-finite solution is found: in the navigation's thread.)
    integrate = BatchRun.integrate

    def failing(self: BatchRun, m: Measurements) -> Any:
        if self.config.mount == 'body_diagonal' and m.k0 >= 1000:
            raise NonFiniteError('injected')
        return integrate(self, m)

    threads_before = threading.active_count()
    monkeypatch.setattr(BatchRun, 'integrate', failing)
    seen: list[Any] = []
    with pytest.raises(NonFiniteError, match='injected'):
        run_batch_mountings([_config('traditional', duration_s=20.0),
                             _config('body_diagonal', duration_s=20.0)], chunk=500,
                            on_chunk=[seen.append, None])
    assert len(seen) == 2
    assert threading.active_count() == threads_before


def test_a_threaded_run_left_early_stops_its_threads() -> None:
    # The caller stops after two chunks (a failure of its own, a break): the truth's and
    # the errors' threads end with the iteration (what they computed ahead is dropped).
    before = threading.active_count()
    run = BatchRun(_config('traditional', duration_s=20.0))
    stream = run.chunks(500, threads=True)
    got = [next(stream), next(stream)]
    stream.close()
    assert threading.active_count() == before
    assert [o.sample[-1] for o in got] == [500, 1000]
    assert run.samples_done == 1000
