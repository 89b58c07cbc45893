"""
The integrated vertical channel end to end, without ROS: batch run, live navigator, topic
path; the plain strapdown's damped channel and the filter's free one.
"""

from collections.abc import Callable
from functools import cache
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import yaml

from rins_bringup.run_config import RunOptions, build_run_config, effective_parameters
from rins_core.aiding import SimulatedAiding, SimulatedHeightReference
from rins_core.batch import BatchRun, OutputChunk, RunConfig
from rins_core.ins_filter import DH
from rins_core.params import ConfigError
from rins_nav.navigator import Navigator, NavSolution, navigator_from_params

PERIOD_NS = 10_000_000  # 100 Hz
HOURS = 240.0 / 3600.0
NAV = {'vertical_channel': 'damped', 'vertical_time_constant_s': 20.0,
       'aiding_height_period_s': 1.0, 'aiding_height_sigma_m': 1.0}


def _params_file(directory: Path, nav: dict[str, object]) -> Path:
    path = directory / 'vertical.yaml'
    path.write_text(yaml.safe_dump({'nav_node': {'ros__parameters': nav}}))
    return path


@cache
def batch(tmp: str) -> tuple[RunConfig, tuple[OutputChunk, ...]]:
    """4 minutes of zha16 with Table 4 errors, the damped channel: every input kept."""
    config = build_run_config(_params_file(Path(tmp), NAV), RunOptions(hours=HOURS, seed=4))
    run = BatchRun(config, keep_imu=True)
    return run.config, tuple(run.chunks(7000))


@pytest.fixture(scope='module')
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunConfig, tuple[OutputChunk, ...]]:
    return batch(str(tmp_path_factory.mktemp('vertical')))


def navigate(config: RunConfig, chunks: tuple[OutputChunk, ...], nav_params: dict[str, object],
             topic: SimulatedHeightReference | None = None,
             feed: Callable[[Navigator, int], None] | None = None,
             ) -> tuple[Navigator, NavSolution]:
    """
    The batch run's inputs through the live navigator; ``topic`` feeds references, ``feed``
    is called with the navigator and ``k`` before each sample.
    """
    params = effective_parameters(None, RunOptions())['nav_node']
    params.update(nav_params, measurement_seed=config.seed)
    nav = navigator_from_params(params)
    solutions = []
    for out in chunks:
        assert out.joint_sample is not None and out.imu_sample is not None
        assert out.imu_dtheta_m is not None and out.imu_dv_m is not None
        assert out.joint_alpha is not None and out.joint_beta is not None
        assert out.joint_alpha_rate is not None and out.joint_beta_rate is not None
        imu = dict(zip(out.imu_sample.tolist(), range(len(out.imu_sample)), strict=True))
        for i, k in enumerate(out.joint_sample.tolist()):
            if topic is not None and k > 0 and k % 100 == 0:
                # The reference of sample k arrives before its IMU sample (stamped t_k).
                value = float(topic.references(k - 1, k)[0])
                assert nav.add_height_reference(k * PERIOD_NS, value) == k * PERIOD_NS
            if feed is not None:
                feed(nav, k)
            if k in imu:
                j = imu[k]
                nav.add_imu(k * PERIOD_NS, out.imu_dtheta_m[j] * config.rate_hz,
                            out.imu_dv_m[j] * config.rate_hz)
            nav.add_joint_state(k * PERIOD_NS, float(out.joint_alpha[i]),
                                float(out.joint_beta[i]), float(out.joint_alpha_rate[i]),
                                float(out.joint_beta_rate[i]))
            if k % 500 == 0:
                solutions.append(nav.step())
    solutions.append(nav.step())
    assert nav.take_issues() == [] and not nav.halted
    return nav, NavSolution(**{name: np.concatenate([getattr(s, name) for s in solutions])
                               for name in NavSolution.__dataclass_fields__}).outputs()


def test_batch_damped_height_follows_the_reference(run) -> None:
    config, chunks = run
    assert config.vertical_channel == 'damped' and config.height_reference_every == 100
    t = np.concatenate([c.time for c in chunks])
    error = np.concatenate([c.nav_height - c.true_height for c in chunks])
    settled = t > 60.0  # 3 time constants of tau = 20 s
    # The loop's response to the 1 m reference noise is 0.32 m (1 sigma, the Lyapunov
    # figure, tested in test_strapdown_vertical); the IMU's errors add transients at the
    # gimbal moves (measured: 0.23 m RMS, 0.61 m largest). Unbounded growth, a sign error
    # or a lost reference would leave metres: the free channel of this run reaches 4.7 m.
    assert np.sqrt(np.mean(error[settled] ** 2)) < 1.0
    assert np.max(np.abs(error[settled])) < 4.0
    # The channel moved: not the held height.
    assert np.std(np.concatenate([c.nav_height for c in chunks])) > 0.05


def test_live_navigator_gives_the_batch_solution(run) -> None:
    config, chunks = run
    _, solution = navigate(config, chunks, NAV)
    np.testing.assert_array_equal(solution.sample, np.concatenate([c.sample for c in chunks]))
    # Same code and references; the increments are rate * dt of the batch's (1 ulp), which
    # the stable loop does not amplify (measured 4e-14 m and 7e-13 m/s); a reference at
    # the wrong sample moves the height by k1 e dt, about 1.5 mm for a 1 m difference.
    np.testing.assert_allclose(solution.height, np.concatenate([c.nav_height for c in chunks]),
                               rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(solution.v_n, np.concatenate([c.nav_v_n for c in chunks]),
                               rtol=0.0, atol=1e-9)


def test_references_through_the_topic_path_equal_the_configured_ones(run) -> None:
    config, chunks = run
    _, configured = navigate(config, chunks, NAV)
    source = SimulatedHeightReference(config.scenario, config.rate_hz, config.seed,
                                      period=100, sigma=1.0)
    nav, from_topic = navigate(config, chunks, {**NAV, 'aiding_height_period_s': 0.0},
                               topic=source)
    assert nav.height_references_received == 240
    np.testing.assert_array_equal(from_topic.height, configured.height)


def test_configuration_errors(tmp_path: Path) -> None:
    # The filter damps the free channel itself: its fixed-gain loop on top is refused.
    with pytest.raises(ConfigError, match="vertical_channel = 'damped': allowed: held or free "
                       'with the Kalman filter'):
        build_run_config(_params_file(tmp_path, NAV),
                         RunOptions(hours=0.01, start='align', align_minutes=3.0))
    # The free channel with the filter: its height states and the height measurement.
    free = build_run_config(_params_file(tmp_path, {**NAV, 'vertical_channel': 'free'}),
                            RunOptions(hours=0.01, start='align', align_minutes=3.0))
    assert free.vertical_channel == 'free' and free.nav_filter is not None
    assert free.nav_filter.vertical_channel == 'free' and free.nav_filter.layout().vertical
    assert [(a.kind, a.period_s, a.sigma) for a in free.nav_filter.aiding] == [
        ('height', 1.0, 1.0)]
    with pytest.raises(ConfigError, match='aiding_height_period_s = 0.0: allowed: > 0'):
        build_run_config(None, RunOptions(hours=0.01, vertical_channel='damped'))
    with pytest.raises(ConfigError, match='aiding_height_period_s = 0.015: allowed: a whole'):
        build_run_config(_params_file(tmp_path, {**NAV, 'aiding_height_period_s': 0.015}),
                         RunOptions(hours=0.01))
    with pytest.raises(ConfigError, match="vertical_channel = 'baro'"):
        build_run_config(_params_file(tmp_path, {'vertical_channel': 'baro'}),
                         RunOptions(hours=0.01))
    # The held default still runs with the filter.
    assert build_run_config(None, RunOptions(hours=0.01, start='align', align_minutes=3.0)
                            ).vertical_channel == 'held'


FREE = {'vertical_channel': 'free', 'aiding_height_period_s': 10.0,
        'aiding_height_sigma_m': 0.5}
ALIGN = {'start': 'align', 'align_duration_s': 180.0}


@cache
def filter_batch(tmp: str) -> tuple[RunConfig, tuple[OutputChunk, ...]]:
    """A 3 min alignment and 2 min of navigation, the filter's free channel: inputs kept."""
    config = build_run_config(_params_file(Path(tmp), FREE),
                              RunOptions(hours=120.0 / 3600.0, seed=4, start='align',
                                         align_minutes=3.0))
    run = BatchRun(config, keep_imu=True)
    return run.config, tuple(run.chunks(7000))


@pytest.fixture(scope='module')
def filter_run(tmp_path_factory: pytest.TempPathFactory
               ) -> tuple[RunConfig, tuple[OutputChunk, ...]]:
    return filter_batch(str(tmp_path_factory.mktemp('filter_vertical')))


def test_filter_free_channel_live_equals_batch_and_topic_equals_configured(filter_run) -> None:
    config, chunks = filter_run
    assert config.nav_filter is not None and config.nav_filter.layout().vertical
    height = np.concatenate([c.nav_height for c in chunks])
    error = height - np.concatenate([c.true_height for c in chunks])
    # Aligned at the known mooring height (1 m) and held by 0.5 m fixes every 10 s: the
    # filter's height sigma, taken from the outputs' covariance (the fix's variance).
    P = np.concatenate([c.nav_P[c.nav_P_index] for c in chunks])
    sigma_h = np.sqrt(P[:, DH, DH])
    assert np.all(np.abs(error) <= 4.0 * sigma_h) and np.max(sigma_h) < 1.0
    assert np.std(height) > 0.01  # integrated, not the held height
    _, live = navigate(config, chunks, {**FREE, **ALIGN})
    np.testing.assert_array_equal(live.sample, np.concatenate([c.sample for c in chunks]))
    # The batch's increments are rate * dt of the live ones (1 ulp): the filter's heading is
    # the ill-conditioned part (1e-10 rad, test_navigator_filter); the height follows
    # (measured 4e-11 m, the covariance 7e-12 relative); a fix at another epoch or a lost
    # dv_U feedback would move it by centimetres.
    np.testing.assert_allclose(live.height, height, rtol=0.0, atol=1e-9)
    # At the fix epochs both carry the covariance kept after the update (elsewhere the
    # batch's is that of the last kept epoch, the live one's that of the last epoch).
    at_fix = (live.sample > 18000) & (live.sample % 1000 == 0)
    assert np.count_nonzero(at_fix) == 12
    np.testing.assert_allclose(live.fix_covariance[at_fix, 2, 2], P[at_fix, DH, DH],
                               rtol=1e-9)
    # The same height fixes through the topic path (aiding/height with its variance).
    source = SimulatedAiding(config.scenario, config.nav_filter, config.rate_hz, config.seed)
    fixes = {}

    def topic(nav: Navigator, k: int) -> None:
        if k > 18000 and k % 1000 == 0:
            value = float(source('height', k)[0])
            fixes[k] = value
            assert nav.add_height_reference(k * PERIOD_NS, value, 0.5) == k * PERIOD_NS

    nav, from_topic = navigate(config, chunks, {**FREE, **ALIGN, 'aiding_height_period_s': 0.0},
                               feed=topic)
    assert len(fixes) == 12 and nav.height_references_received == 12
    np.testing.assert_allclose(from_topic.height, live.height, rtol=0.0, atol=1e-9)


def _study():
    """scripts/filter_vertical_study.py, whose per-seed run the test shares."""
    path = Path(__file__).parents[2] / 'scripts' / 'filter_vertical_study.py'
    spec = importlib.util.spec_from_file_location('filter_vertical_study', path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_filter_vertical_states_are_consistent_over_seeds() -> None:
    # The study's Monte Carlo, small: 8 seeds, a 5 min alignment and 20 min with 1 m height
    # fixes every 10 s (zha16, Table 4 errors). The NEES of (dv_U, dh) at the fix epochs,
    # averaged per seed, is 2 for a consistent filter; over 30 seeds of this run it measured
    # 2.01 with a standard deviation of 0.67 per seed (its errors are correlated over
    # minutes), so the mean of 8 seeds lies within 2 +- 4 x 0.67 / sqrt(8) = 2 +- 0.95
    # (measured 1.92). A height or v_U sigma 1.25 times too small (NEES 3.1) or 1.4 times
    # too large (NEES 1.0) fails.
    study = _study()
    per_seed = []
    for seed in range(1, 9):
        r = study.run_seed(seed, hours=20.0 / 60.0, align_minutes=5.0, period=10.0,
                           sigma=1.0, mount='traditional')
        assert len(r['nees']) == 120
        per_seed.append(float(np.mean(r['nees'])))
    mean = float(np.mean(per_seed))
    assert 2.0 - 0.95 < mean < 2.0 + 0.95, per_seed
