"""What a worker does for one run of the sweep: the ``rins simulate`` pipeline, then figures."""

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rins_bringup.batch_cli import execute_run
from rins_bringup.report import summary_dict
from rins_bringup.run_config import RunOptions, build_run_config
from rins_core.batch import RunConfig, RunResult, run_batch_group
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


def decimated_series(result: RunResult) -> dict[str, list[float]]:
    """
    The |lat| and |lon| error series every :data:`SERIES_STEP_S` (nmi), with times in hours.

    The last output sample is always kept; runs too short for :data:`MIN_SERIES_POINTS` at
    that spacing keep that many points.
    """
    t = result.time
    n = t.shape[0]
    dt = float(t[1] - t[0]) if n > 1 else 1.0
    every = max(1, round(SERIES_STEP_S / dt))
    if n // every < MIN_SERIES_POINTS:
        every = max(1, n // MIN_SERIES_POINTS)
    index = np.arange(every - 1, n, every)
    if index.size == 0 or index[-1] != n - 1:
        index = np.append(index, n - 1)
    return {'series_t_h': (t[index] / HOUR).tolist(),
            'series_lat_abs_nmi': np.abs(result.errors.lat_nmi[index]).tolist(),
            'series_lon_abs_nmi': np.abs(result.errors.lon_nmi[index]).tolist()}


def run_task(config: RunConfig) -> dict[str, Any]:
    """
    The worker's side of one run: the ``rins simulate`` pipeline, then the figures.

    Returns
    -------
    dict, the flattened summary figures and the decimated error series
    """
    return run_figures(execute_run(config, None, False))


def run_figures(result: RunResult) -> dict[str, Any]:
    """A run's row figures: the flattened summary and the decimated error series."""
    return {**flatten_summary(summary_dict(result)), **decimated_series(result)}


def run_group_task(configs: list[RunConfig]) -> list[dict[str, Any] | str]:
    """
    The worker's side of runs that share their truth (seeds of one scheme and mounting).

    :func:`rins_core.batch.run_batch_group` computes each chunk of the truth once for all
    of them; every run's figures are bit for bit those :func:`run_task` gives it.

    Returns
    -------
    per run, its figures, or the text of its failure (``Type: message``)
    """
    return [f'{type(r).__name__}: {r}' if isinstance(r, Exception) else run_figures(r)
            for r in run_batch_group(configs)]
