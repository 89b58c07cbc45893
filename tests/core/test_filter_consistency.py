"""
Statistical checks of the alignment filter with the default parameters and the Table 4
errors, over a few seeds: NEES against its chi-square band, the heading error against the
filter's sigma, and the position error of an aided run against its 3-sigma.

The seeds are fixed, so these tests are deterministic; their tolerances are the chi-square
quantiles for the number of seeds and states used, so that a consistent filter passes and
an over- or under-confident one (a wrong noise, a sign error, a missing coupling) fails.
The full study (20 seeds, 30 min, 72 h) is ``rins align-study``.
"""

import dataclasses

import numpy as np
import pytest
from scipy import stats

from rins_core.batch import BatchRun, RunConfig
from rins_core.config import NAV_PARAMS, filter_settings_from_params
from rins_core.filter_nav import POSITION_FIX, Aiding
from rins_core.filter_track import chi2_band, concatenate_tracks
from rins_core.imu_model import default_error_model
from rins_core.ins_filter import DLAT, DLON, PHI_U
from rins_core.params import defaults
from rins_core.schedule import builtin_scheme
from rins_core.trajectory import Scenario
from rins_core.turntable import BODY_DIAGONAL_C_M_P, Turntable
from rins_core.units import ARCSEC

SEEDS = (1, 2, 3, 4)
MOUNTS = {'traditional': np.eye(3), 'body_diagonal': BODY_DIAGONAL_C_M_P}
ALIGN_S = 600.0


def _config(mount, seed, **nav):
    params = {**defaults(NAV_PARAMS), 'start': 'align', 'align_duration_s': ALIGN_S, **nav}
    return RunConfig(scenario=Scenario(), turntable=Turntable(builtin_scheme('zha16')),
                     C_m_p=MOUNTS[mount], mount=mount, errors=default_error_model(seed),
                     seed=seed, rate_hz=100.0, duration_s=0.0,
                     nav_filter=filter_settings_from_params(params))


def _track(config):
    run = BatchRun(config)
    return concatenate_tracks([o.filter_track for o in run.chunks() if o.filter_track])


@pytest.fixture(scope='module')
def tracks():
    return {(m, s): _track(_config(m, s)) for m in MOUNTS for s in SEEDS}


def test_nees_of_the_alignment_within_its_chi_square_band(tracks):
    # The checked times: every 60 s of the last 5 minutes of a 10-minute alignment.
    first = next(iter(tracks.values()))
    checked = np.nonzero((first.time >= ALIGN_S - 300.0) & (first.time % 60.0 == 0.0))[0]
    assert len(checked) == 6
    dof = first.error.shape[1]
    # Two-sided 99 % band of the mean of len(SEEDS) chi-square(dof) variables.
    low, high = chi2_band(dof, len(SEEDS), confidence=0.99)
    for mount in MOUNTS:
        mean = np.mean([tracks[mount, s].nees[checked] for s in SEEDS], axis=0)
        assert np.all((mean > low) & (mean < high)), (mount, mean, low, high)


def test_heading_error_against_the_filter_sigma(tracks):
    # sum of (error / sigma)^2 over the runs is chi-square with one degree per run for a
    # consistent filter; its two-sided 99 % quantiles are the tolerance.
    z = []
    for track in tracks.values():
        z.append(track.error[-1, PHI_U] / track.sigma[-1, PHI_U])
    total = float(np.sum(np.square(z)))
    n = len(z)
    assert stats.chi2.ppf(0.005, n) < total < stats.chi2.ppf(0.995, n), (z, total)


def test_aided_position_error_within_three_sigma():
    # A position fix every 10 min (sigma 5 m) after the alignment, 2 h of navigation: the
    # North and East errors against the filter's 3-sigma at every record (10 s). For a
    # consistent filter a component leaves its 3-sigma 0.27 % of the time; the target is
    # at most 1 %.
    config = _config('traditional', 1)
    assert config.nav_filter is not None
    config = dataclasses.replace(
        config, duration_s=7200.0,
        nav_filter=dataclasses.replace(config.nav_filter,
                                       aiding=(Aiding(POSITION_FIX, 600.0, 5.0),)))
    track = _track(config)
    nav = track.phase == 2
    inside = np.abs(track.error[nav][:, [DLAT, DLON]]) <= 3.0 * track.sigma[nav][:, [DLAT, DLON]]
    assert nav.sum() > 700
    assert np.mean(inside) >= 0.99, np.mean(inside, axis=0)


def test_thirty_minute_alignment_against_the_targets():
    # Issue 14's targets for 20 seeds: heading error RMS at most 10 arcsec and level RMS at
    # most 2 arcsec after 30 min. With N runs whose errors have RMS s, N rms_N^2 / s^2 is
    # about chi-square(N): a filter meeting the targets gives rms_N below the target times
    # sqrt(chi2_0.99(N) / N) with 99 % probability. (rins align-study has the 20 seeds.)
    runs = [_track(_config(m, s, align_duration_s=1800.0)) for m in MOUNTS for s in (1, 2)]
    n = len(runs)
    factor = float(np.sqrt(stats.chi2.ppf(0.99, n) / n))
    heading = np.array([t.heading_error[-1] for t in runs])
    level = np.array([t.error[-1, :2] for t in runs])
    assert np.sqrt(np.mean(heading**2)) < 10.0 * ARCSEC * factor, heading / ARCSEC
    assert np.all(np.sqrt(np.mean(level**2, axis=0)) < 2.0 * ARCSEC * factor), level / ARCSEC


def test_worst_share_reference_is_the_binomial_worst_of_whole_intervals() -> None:
    """
    Intervals either wholly within or wholly outside: a run's outside count is binomial.

    With ``p`` of the pooled intervals outside, a run of ``n`` intervals has Binomial(n, p)
    of them out and the worst of ``R`` runs the largest of ``R`` such counts, whose
    distribution is ``F(c)^R``: its median and 95th percentile give the reference's median
    and 5th percentile of the worst share.
    """
    from scipy import stats  # type: ignore[import-untyped]

    from rins_core.filter_track import within_3sigma_intervals, worst_share_reference

    n, runs, records = 432, 20, 60
    outside = np.zeros(20 * n, dtype=bool)
    outside[::100] = True  # p = 0.01 of the pooled intervals
    pooled = np.where(outside[:, None], [[0, records]], [[records, records]])
    intervals = [pooled[i * n:(i + 1) * n] for i in range(20)]
    median, low = worst_share_reference(intervals, runs, draws=4000, seed=3)
    counts = np.arange(n + 1)
    cdf_max = stats.binom.cdf(counts, n, 0.01) ** runs
    c_median = counts[np.searchsorted(cdf_max, 0.5)]
    c_95 = counts[np.searchsorted(cdf_max, 0.95)]
    # The resampled quantiles land on the exact count or its neighbour (4000 draws: the
    # quantile's sampling error is under one count where F^R jumps by 0.1 or more a count).
    assert abs(median - (1.0 - c_median / n)) <= 1.0 / n + 1e-12
    assert abs(low - (1.0 - c_95 / n)) <= 1.0 / n + 1e-12
    # Intervals from records: a record at a fix epoch opens the next interval.
    t = np.arange(0.0, 1800.0, 10.0)
    error = np.zeros((t.size, 2))
    error[(t >= 600.0) & (t < 1200.0), 1] = 4.0
    got = within_3sigma_intervals(t, error, np.ones((t.size, 2)), 600.0, 0.0)
    assert got.tolist() == [[60, 60], [0, 60], [60, 60]]
