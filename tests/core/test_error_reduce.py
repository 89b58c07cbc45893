"""
Error series reduced chunk by chunk: every figure bit for bit that of the whole series.

numpy's sums are the reference (its pairwise tree for ``(M,)`` arrays, row after row for
``(M, 3)``): the comparisons are exact, at many lengths and cuts, so a tree that differed
from numpy's at any level (block size, lanes, split rule, first value) fails.
"""

import dataclasses

import numpy as np
import pytest
from test_batch_group import CHUNK, _config

from rins_core.batch import ReducedResult, RunResult, run_batch, run_batch_group_reduced
from rins_core.error_reduce import PairwiseSum, ReducedErrors, pairwise_blocks
from rins_core.filter_nav import FilterSettings
from rins_core.nav_errors import ErrorFigure, ErrorSeries
from rins_core.params import ConfigError

# Lengths around every block and split boundary (8, 128, 256, odd), and the 72 h run's.
LENGTHS = [*range(0, 300), 1000, 1023, 1024, 1025, 8191, 8192, 8193, 100_001, 259_200]


def _cuts(rng: np.random.Generator, n: int) -> list[int]:
    return sorted(int(c) for c in rng.integers(0, n + 1, size=int(rng.integers(0, 7))))


def test_pairwise_sum_in_pieces_is_numpys_sum() -> None:
    rng = np.random.default_rng(5)
    for n in LENGTHS:
        # Squares of mixed magnitudes: every rounding of the tree shows in the last bits.
        x = (rng.standard_normal(n) * 10.0 ** rng.uniform(-6, 3, n)) ** 2
        total = PairwiseSum(n)
        for piece in np.split(x, _cuts(rng, n)):
            total.add(piece)
        assert total.total() == np.add.reduce(x), n  # bit for bit
    # The blocks cover the values, none longer than numpy's block.
    for n in LENGTHS:
        blocks = pairwise_blocks(n)
        assert blocks.sum() == n and (n == 0 or blocks.max() <= 128)


def test_a_sequential_sum_is_not_the_pairwise_one() -> None:
    # The check above can fail: a plain running sum differs from numpy's at these lengths.
    rng = np.random.default_rng(6)
    x = (rng.standard_normal(259_200) * 10.0 ** rng.uniform(-6, 3, 259_200)) ** 2
    assert np.cumsum(x)[-1] != np.add.reduce(x)


def test_a_sum_refuses_more_or_fewer_values() -> None:
    total = PairwiseSum(10)
    total.add(np.ones(6))
    with pytest.raises(ValueError, match='6 of the 10'):
        total.total()
    with pytest.raises(ValueError, match='11 values given'):
        total.add(np.ones(5))


def _series(rng: np.random.Generator, m: int) -> ErrorSeries:
    def column(*shape: int) -> np.ndarray:
        return rng.standard_normal((m, *shape)) * 10.0 ** rng.uniform(-5, 1, (m, *shape))

    return ErrorSeries(attitude=column(3), heading=column(), pitch=column(), roll=column(),
                       velocity=column(3), latitude=column(), longitude=column(),
                       lat_nmi=column(), lon_nmi=column())


def _pieces(series: ErrorSeries, cuts: list[int]) -> list[ErrorSeries]:
    fields = [f.name for f in dataclasses.fields(series)]
    parts = {name: np.split(getattr(series, name), cuts) for name in fields}
    return [ErrorSeries(**{name: parts[name][i] for name in fields})
            for i in range(len(cuts) + 1)]


def _same_figure(a: ErrorFigure, b: ErrorFigure) -> bool:
    return all(np.array_equal(getattr(a, n), getattr(b, n)) for n in ('final', 'max', 'rms'))


def test_reduced_errors_are_the_summary_of_the_whole_series() -> None:
    rng = np.random.default_rng(7)
    for m in (1, 2, 7, 129, 1000, 25_920):
        series = _series(rng, m)
        # A repeated largest magnitude: the first one is the figure, as np.argmax takes.
        if m > 3:
            series.heading[m - 1] = -series.heading[np.argmax(np.abs(series.heading))]
        time = np.arange(1, m + 1) * 1.5
        reducer = ReducedErrors(m, lambda n, dt: np.array([0, n - 1], dtype=np.int64))
        cuts = _cuts(rng, m)
        offsets = [0, *cuts, m]
        for i, piece in enumerate(_pieces(series, cuts)):
            reducer.add(time[offsets[i]:offsets[i + 1]], piece)
        reduced = reducer.result()
        whole = series.summary()
        for name in ('attitude', 'heading', 'pitch', 'roll', 'velocity', 'lat_nmi', 'lon_nmi'):
            assert _same_figure(getattr(reduced.summary, name), getattr(whole, name)), (m, name)
        v = series.velocity[:, :2]
        assert reduced.horizontal_velocity_rms == float(np.sqrt(np.mean(np.sum(v * v, axis=1))))
        assert np.array_equal(reduced.time, time[[0, m - 1]])
        assert np.array_equal(reduced.lat_nmi, series.lat_nmi[[0, m - 1]])
        assert np.array_equal(reduced.lon_nmi, series.lon_nmi[[0, m - 1]])


def _keep(n: int, dt: float) -> np.ndarray:
    # Every 7th output and the last (a rule of the caller's; the sweep's is every 10 min).
    index = np.arange(6, n, 7)
    return np.append(index, n - 1) if index[-1] != n - 1 else index


def test_a_reduced_group_gives_each_run_its_independent_figures() -> None:
    configs = [_config('body_diagonal', seed, draw) for seed, draw in
               ((1, 'fixed'), (2, 'signs'), (3, 'gaussian'))]
    reduced = run_batch_group_reduced(configs, _keep, chunk=CHUNK)
    finals = set()
    for config, result in zip(configs, reduced, strict=True):
        assert isinstance(result, ReducedResult)
        alone = run_batch(config, chunk=CHUNK)
        assert isinstance(alone, RunResult) and result.samples == alone.samples
        for name in ('attitude', 'heading', 'pitch', 'roll', 'velocity', 'lat_nmi',
                     'lon_nmi'):
            assert _same_figure(getattr(result.summary, name), getattr(alone.summary, name))
        assert result.horizontal_velocity_rms == alone.horizontal_velocity_rms
        index = _keep(alone.time.shape[0], float(alone.time[1] - alone.time[0]))
        assert np.array_equal(result.reduced.time, alone.time[index])
        assert np.array_equal(result.reduced.lat_nmi, alone.errors.lat_nmi[index])
        assert np.array_equal(result.reduced.lon_nmi, alone.errors.lon_nmi[index])
        finals.add(float(result.summary.lat_nmi.final))
    assert len(finals) == len(configs)  # three different runs, not three copies


def test_a_filter_run_is_not_reduced() -> None:
    config = dataclasses.replace(_config('traditional', 1), nav_filter=FilterSettings())
    with pytest.raises(ConfigError, match='nav_filter'):
        run_batch_group_reduced([config], _keep)

