"""What a worker does for one run of the sweep: the ``rins simulate`` pipeline, then figures."""

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rins_bringup.batch_cli import execute_run
from rins_bringup.report import summary_dict
from rins_bringup.run_config import RunOptions, build_run_config
from rins_core.batch import (
    ReducedResult,
    RunConfig,
    RunResult,
    run_batch_group,
    run_batch_group_reduced,
)
from rins_core.units import HOUR

SERIES_STEP_S = 600.0
"""Spacing of the decimated |lat| and |lon| error series kept per run (10 min)."""
MIN_SERIES_POINTS = 20
"""Short runs keep at least this many series points (spacing shrinks accordingly)."""

AXES = ('e', 'n', 'u')


def simulate_summary(config_path: str | Path | None, options: RunOptions) -> dict[str, Any]:
    """
    One batch run as ``rins simulate --no-bag`` does it, returning its summary.

    Parameters
    ----------
    config_path : params file or None (built-in defaults)
    options : the command-line overrides

    Returns
    -------
    dict, :func:`rins_bringup.report.summary_dict` of the run
    """
    return summary_dict(execute_run(build_run_config(config_path, options), None, False))


def flatten_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """
    Summary figures as scalar columns: ``x_error_rms_arcsec[0]`` is ``x_error_rms_e_arcsec``.

    A two-value figure (``alignment_level_error_arcsec``: about East and North) takes the
    axes ``e`` and ``n``.
    """
    out: dict[str, Any] = {}
    for key, value in summary.items():
        if isinstance(value, list):
            name, _, unit = key.rpartition('_')
            for axis, v in zip(AXES[:len(value)] if len(value) == 2 else AXES, value,
                               strict=True):
                out[f'{name}_{axis}_{unit}'] = float(v)
        else:
            out[key] = value
    return out


def decimation_index(n: int, dt: float) -> NDArray[np.int64]:
    """
    The output indices of the decimated series: every :data:`SERIES_STEP_S` and the last.

    ``n`` outputs ``dt`` seconds apart; runs too short for :data:`MIN_SERIES_POINTS` at
    that spacing keep that many points.
    """
    every = max(1, round(SERIES_STEP_S / dt))
    if n // every < MIN_SERIES_POINTS:
        every = max(1, n // MIN_SERIES_POINTS)
    index = np.arange(every - 1, n, every)
    if index.size == 0 or index[-1] != n - 1:
        index = np.append(index, n - 1)
    return index.astype(np.int64)


def decimated_series(result: RunResult | ReducedResult) -> dict[str, list[float]]:
    """
    The |lat| and |lon| error series every :data:`SERIES_STEP_S` (nmi), with times in hours.

    The last output sample is always kept (:func:`decimation_index`); a reduced result has
    kept those samples as it ran.
    """
    if isinstance(result, ReducedResult):
        kept = result.reduced
        t, lat, lon = kept.time, kept.lat_nmi, kept.lon_nmi
    else:
        t = result.time
        n = t.shape[0]
        index = decimation_index(n, float(t[1] - t[0]) if n > 1 else 1.0)
        t, lat, lon = t[index], result.errors.lat_nmi[index], result.errors.lon_nmi[index]
    return {'series_t_h': (t / HOUR).tolist(),
            'series_lat_abs_nmi': np.abs(lat).tolist(),
            'series_lon_abs_nmi': np.abs(lon).tolist()}


def run_task(config: RunConfig) -> dict[str, Any]:
    """
    The worker's side of one run: the ``rins simulate`` pipeline, then the figures.

    Returns
    -------
    dict, the flattened summary figures and the decimated error series
    """
    return run_figures(execute_run(config, None, False))


def run_figures(result: RunResult | ReducedResult) -> dict[str, Any]:
    """A run's row figures: the flattened summary and the decimated error series."""
    return {**flatten_summary(summary_dict(result)), **decimated_series(result)}


def run_group_task(configs: list[RunConfig]) -> list[dict[str, Any] | str]:
    """
    The worker's side of runs that share their truth (seeds of one scheme and mounting).

    :func:`rins_core.batch.run_batch_group` computes each chunk of the truth once for all
    of them; every run's figures are bit for bit those :func:`run_task` gives it. Runs
    without a filter reduce their error series as they go
    (:func:`~rins_core.batch.run_batch_group_reduced`), so a group's memory does not grow
    with its runs' length.

    Returns
    -------
    per run, its figures, or the text of its failure (``Type: message``)
    """
    results: list[RunResult | ReducedResult | Exception] = []
    if all(c.nav_filter is None for c in configs):
        results.extend(run_batch_group_reduced(configs, decimation_index))
    else:
        results.extend(run_batch_group(configs))
    return [f'{type(r).__name__}: {r}' if isinstance(r, Exception) else run_figures(r)
            for r in results]
