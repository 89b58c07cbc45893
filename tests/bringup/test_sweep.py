"""Tests of ``rins sweep`` (rins_bringup.sweep) on a 2-worker LocalCluster over short runs."""

import csv
import json
from pathlib import Path
import shutil
import sys

import cloudpickle
import numpy as np
import pyarrow.parquet as pq
import pytest

from rins_bringup import cli, sweep
from rins_bringup.report import true_error_columns
from rins_bringup.run_config import RunOptions
from rins_core.imu_model import default_error_model, draw_errors
from rins_core.units import DEG_PER_H

HOURS = '0.02'  # 72 s: 72 output samples at 1 Hz, well under a second per run
SEEDS = (1, 2, 3)
MOUNTS = ('traditional', 'body_diagonal')
# Figures that measure the machine, not the simulation.
TIMING = {'wall_s', 'microseconds_per_sample'}


def _sweep(out: Path, *extra: str, seeds: str = '1-3',
           mounts: str = 'traditional,body_diagonal') -> int:
    return cli.main(['sweep', '--schemes', 'zha16', '--mounts', mounts, '--seeds', seeds,
                     '--hours', HOURS, '--workers', '2', '--out', str(out), *extra])


def _rows(out: Path) -> list[dict]:  # type: ignore[type-arg]
    return sweep.read_rows(out)


@pytest.fixture(scope='module')
def swept(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('sweep') / 'store'
    assert _sweep(out) == 0
    return out


def test_store_has_one_ok_row_per_run(swept: Path) -> None:
    rows = _rows(swept)
    assert sorted((r['mount'], r['seed']) for r in rows) == sorted(
        (m, s) for m in MOUNTS for s in SEEDS)
    for r in rows:
        assert (r['status'], r['error'], r['attempts']) == ('ok', None, 1)
        assert (r['scheme'], r['errors'], r['hours'], r['rate_hz']) == ('zha16', 'all', 0.02,
                                                                        100.0)
        assert r['samples'] == 7200  # 72 s at 100 Hz
        assert r['wall_s'] > 0
        # One attitude RMS column per axis, finite.
        assert all(np.isfinite(r[f'attitude_error_rms_{a}_arcsec']) for a in 'enu')
        # The decimated series ends at the last output sample (72 s) and holds |errors|.
        assert r['series_t_h'][-1] == pytest.approx(0.02, abs=1e-12)  # round-off of 72/3600
        assert r['series_lat_abs_nmi'][-1] == abs(r['lat_error_final_nmi'])
        assert min(r['series_lon_abs_nmi']) >= 0
    consolidated = pq.read_table(swept / 'results.parquet')
    assert consolidated.num_rows == len(rows)
    for name in ('final_errors.png', 'envelopes.png'):
        assert (swept / name).stat().st_size > 10_000


def test_aggregate_table_matches_the_rows(swept: Path) -> None:
    with (swept / 'aggregate.csv').open() as stream:
        table = list(csv.DictReader(stream))
    assert len(table) == len(MOUNTS) * len(sweep.AGGREGATE_FIGURES)
    rows = [r for r in _rows(swept) if r['mount'] == 'body_diagonal']
    lon_max = np.abs([r['lon_error_max_nmi'] for r in rows])
    entry = next(t for t in table if t['mount'] == 'body_diagonal'
                 and t['figure'] == 'lon_error_max_abs_nmi')
    # CSV carries repr floats, so the statistics round-trip exactly.
    assert int(entry['n']) == len(SEEDS)
    assert float(entry['mean']) == float(np.mean(lon_max))
    assert float(entry['std']) == float(np.std(lon_max, ddof=1))
    assert float(entry['p95']) == float(np.percentile(lon_max, 95.0))


def test_same_seed_is_bit_identical_alone_and_in_the_sweep(swept: Path, tmp_path: Path
                                                           ) -> None:
    row = next(r for r in _rows(swept) if r['mount'] == 'body_diagonal' and r['seed'] == 2)
    alone = sweep.simulate_summary(None, RunOptions(scheme='zha16', mount='body_diagonal',
                                                    seed=2, hours=float(HOURS)))
    # `rins simulate` itself (its own worker process); JSON floats are repr, hence exact.
    summary_json = tmp_path / 'summary.json'
    assert cli.main(['simulate', '--scheme', 'zha16', '--mount', 'body_diagonal', '--seed',
                     '2', '--hours', HOURS, '--no-bag', '--out', str(tmp_path / 'sim'),
                     '--summary-json', str(summary_json)]) == 0
    simulated = json.loads(summary_json.read_text())
    for summary in (alone, simulated):
        flat = sweep.flatten_summary(summary)
        compared = 0
        for key, value in flat.items():
            if key in TIMING or key in {'scheme', 'mount'}:
                continue
            assert row[key] == value, key  # bit-identical, no tolerance
            compared += 1
        assert compared == len(flat) - 4 > 30  # every figure of the summary


def test_resume_runs_only_the_missing_run(swept: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'store'
    shutil.copytree(swept, out)
    before = {r['run_id']: r for r in _rows(out)}
    missing = next(r for r in before.values() if r['mount'] == 'traditional'
                   and r['seed'] == 3)
    (out / 'runs' / f'{missing["run_id"]}.parquet').unlink()
    capsys.readouterr()
    assert _sweep(out) == 0
    err = capsys.readouterr().err
    assert '6 runs, 5 already done' in err
    assert '1/1 done' in err and 'zha16/traditional/3 ok' in err
    after = {r['run_id']: r for r in _rows(out)}
    assert set(after) == set(before)
    for run_id, r in after.items():
        if run_id == missing['run_id']:
            assert r['finished_at'] >= missing['finished_at']
            assert r['lat_error_final_nmi'] == missing['lat_error_final_nmi']
        else:
            assert r == before[run_id]  # untouched, timing included


class InjectedFaultError(RuntimeError):
    """The failure of the injected task."""


FAILING_SEED = 2


def _task_failing_on_seed_2(config):  # type: ignore[no-untyped-def]
    if config.seed == FAILING_SEED:
        raise InjectedFaultError('injected by the test')
    return sweep.run_task(config)


def test_failing_run_is_retried_recorded_and_the_sweep_goes_on(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'store'
    argv = ['sweep', '--schemes', 'zha16', '--mounts', 'traditional', '--seeds', '1-3',
            '--hours', HOURS, '--workers', '2', '--out', str(out)]
    # The workers are other processes: they get the task's code by value, not by import.
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        status = sweep.run(cli.build_parser().parse_args(argv), task=_task_failing_on_seed_2)
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert status == 1
    captured = capsys.readouterr()
    assert 'zha16/traditional/2 failed' in captured.err and 'retrying' in captured.err
    rows = {r['seed']: r for r in _rows(out)}
    assert rows[2]['status'] == 'failed' and rows[2]['attempts'] == sweep.MAX_ATTEMPTS
    assert 'InjectedFaultError' in rows[2]['error']
    assert rows[2]['lat_error_final_nmi'] is None
    assert [rows[s]['status'] for s in (1, 3)] == ['ok', 'ok']
    assert '1 failed runs' in captured.out
    with (out / 'aggregate.csv').open() as stream:
        assert {int(t['n']) for t in csv.DictReader(stream)} == {2}
    # Once the fault is gone, the rerun executes only the failed run.
    assert _sweep(out, seeds='1-3', mounts='traditional') == 0
    assert '3 runs, 2 already done' in capsys.readouterr().err
    assert all(r['status'] == 'ok' for r in _rows(out))


def test_error_draw_runs_are_new_runs_with_their_drawn_errors(
        swept: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'store'
    shutil.copytree(swept, out)
    capsys.readouterr()
    assert _sweep(out, '--error-draw', 'signs', seeds='1-2', mounts='traditional') == 0
    captured = capsys.readouterr()
    assert '2 runs, 0 already done' in captured.err
    rows = [r for r in _rows(out) if r['error_draw'] == 'signs']
    assert sorted(r['seed'] for r in rows) == [1, 2]
    for r in rows:
        drawn = draw_errors(default_error_model(seed=r['seed']), 'signs')
        columns = true_error_columns(drawn)
        assert {k: r[k] for k in columns} == columns  # the run's own draw, exactly
        assert r['true_gyro_bias_x_deg_per_h'] == pytest.approx(
            drawn.gyro.bias[0] / DEG_PER_H, rel=1e-15)
    # The fixed rows keep the configured values and are not run again.
    fixed = [r for r in _rows(out) if r['error_draw'] == 'fixed']
    assert len(fixed) == len(MOUNTS) * len(SEEDS)
    assert all(r['true_accel_installation_k32_arcsec'] == pytest.approx(10.0, rel=1e-15)
               for r in fixed)
    with (out / 'aggregate.csv').open() as stream:
        groups = {(t['mount'], t['error_draw']) for t in csv.DictReader(stream)}
    assert groups == {('traditional', 'fixed'), ('body_diagonal', 'fixed'),
                      ('traditional', 'signs')}
    assert 'error draw fixed, signs' in captured.out


def test_aggregate_only_recomputes_without_running(swept: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'store'
    shutil.copytree(swept, out)
    (out / 'aggregate.csv').unlink()
    (out / 'envelopes.png').unlink()
    assert cli.main(['sweep', '--aggregate-only', '--out', str(out)]) == 0
    captured = capsys.readouterr()
    assert 'lat max_abs' in captured.out and 'cluster' not in captured.err
    assert (out / 'aggregate.csv').read_text() == (swept / 'aggregate.csv').read_text()
    assert (out / 'envelopes.png').exists()


@pytest.mark.parametrize(('options', 'message'), [
    (['--seeds', '5-1'], '--seeds'),
    (['--seeds', '1,x'], '--seeds'),
    (['--schemes', 'no_such_scheme'], '--schemes no_such_scheme'),
    (['--mounts', 'sideways'], '--mounts sideways'),
    (['--mounts', 'traditional,traditional'], '--mounts'),
    (['--hours', '-1'], '--hours'),
    (['--hours', '0.0001'], 'at least one output period'),
    (['--rate-hz', '0'], 'rate_hz'),
    (['--errors', 'bogus'], 'errors'),
    (['--error-draw', 'uniform'], "error_draw = 'uniform'"),
    (['--workers', '0'], '--workers'),
    (['--config', '/nonexistent.yaml'], '--config'),
])
def test_bad_options_fail_before_anything_runs(tmp_path: Path, options: list[str],
                                               message: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    base = {'--schemes': 'zha16', '--mounts': 'traditional', '--seeds': '1-2',
            '--hours': HOURS}
    for flag, value in zip(options[::2], options[1::2], strict=True):
        base[flag] = value
    argv = ['sweep', *(x for item in base.items() for x in item), '--out',
            str(tmp_path / 'store')]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith('rins sweep: error: ') and message in err, err
    assert not (tmp_path / 'store').exists()


def test_parse_seeds() -> None:
    assert sweep.parse_seeds('1-3') == [1, 2, 3]
    assert sweep.parse_seeds('7') == [7]
    assert sweep.parse_seeds('1,3,10-12') == [1, 3, 10, 11, 12]
    with pytest.raises(sweep.SweepError, match='given twice'):
        sweep.parse_seeds('1-3,2')


def test_shared_truth_rows_are_the_rows_of_independent_runs(
        swept: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'independent'
    assert _sweep(out, '--no-shared-truth') == 0
    shared = {r['run_id']: r for r in _rows(swept)}
    independent = {r['run_id']: r for r in _rows(out)}
    assert shared.keys() == independent.keys() and len(shared) == len(SEEDS) * len(MOUNTS)
    for run_id, row in shared.items():
        other = independent[run_id]
        for key in row.keys() - TIMING - {'finished_at'}:
            assert row[key] == other[key], (key, row[key], other[key])  # bit for bit


def test_truth_groups_hold_one_truth_and_give_every_worker_work() -> None:
    from rins_bringup.run_config import build_run_config
    from rins_bringup.sweep.execute import truth_groups

    draws = ('fixed', 'signs', 'fixed', 'signs', 'fixed')
    specs = [sweep.RunSpec(scheme='zha16', mount=m, errors='all', error_draw=draw, seed=s,
                           hours=0.02, rate_hz=100.0, config_sha256='',
                           config=build_run_config(None, RunOptions(
                               mount=m, seed=s, hours=0.02, error_draw=draw)))
             for m in MOUNTS for s, draw in zip(range(1, 6), draws, strict=True)]
    for workers, sizes in ((2, [5, 5]), (4, [3, 2, 3, 2]), (64, [1] * 10)):
        groups = truth_groups(specs, workers)
        assert [len(g) for g in groups] == sizes
        assert all(len({s.mount for s in g}) == 1 for g in groups)  # one truth each
        assert sorted(s.run_id for g in groups for s in g) == sorted(s.run_id for s in specs)


def test_runs_that_reduce_their_series_go_in_larger_groups() -> None:
    import dataclasses

    from rins_bringup.run_config import build_run_config
    from rins_bringup.sweep.execute import MAX_GROUP, MAX_REDUCED_GROUP, truth_groups
    from rins_core.filter_nav import FilterSettings

    def specs(**changes: object) -> list[sweep.RunSpec]:
        return [sweep.RunSpec(scheme='zha16', mount='traditional', errors='all',
                              error_draw='fixed', seed=s, hours=0.02, rate_hz=100.0,
                              config_sha256='', config=dataclasses.replace(build_run_config(
                                  None, RunOptions(seed=s, hours=0.02)), **changes))
                for s in range(1, 51)]

    # One worker: the group's size is its cap alone (50 runs, one truth).
    assert [len(g) for g in truth_groups(specs(), 1)] == [MAX_REDUCED_GROUP] * 2 + [10]
    # Runs with a filter keep their series: the smaller cap.
    assert [len(g) for g in truth_groups(specs(nav_filter=FilterSettings()), 1)] == \
        [MAX_GROUP] * 5


# A short alignment (20 s coarse, 60 s in all), then 36 s of navigation: CI size.
SHORT_ALIGN = ('nav_node:\n  ros__parameters:\n    coarse_align_duration_s: 20.0\n'
               '    align_duration_s: 60.0\n')
ALIGNMENT_COLUMNS = ('alignment_heading_error_arcsec', 'alignment_level_error_e_arcsec',
                     'alignment_level_error_n_arcsec', 'alignment_heading_sigma_arcsec')


def test_start_align_rows_have_the_alignment_figures_shared_or_not(
        swept: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / 'short.yaml'
    config.write_text(SHORT_ALIGN)

    def align_sweep(out: Path, *extra: str) -> int:
        # One worker: the three seeds go as one group on one truth.
        return cli.main(['sweep', '--schemes', 'zha16', '--mounts', 'body_diagonal',
                         '--seeds', '1-3', '--hours', '0.01', '--config', str(config),
                         '--start', 'align', '--align-minutes', '1', '--workers', '1',
                         '--out', str(out), *extra])

    shared_out, alone_out = tmp_path / 'shared', tmp_path / 'alone'
    assert align_sweep(shared_out) == 0
    assert 'start align 1 min' in capsys.readouterr().out
    assert align_sweep(alone_out, '--no-shared-truth') == 0
    shared = {r['run_id']: r for r in _rows(shared_out)}
    alone = {r['run_id']: r for r in _rows(alone_out)}
    assert shared.keys() == alone.keys() and len(shared) == 3
    for run_id, row in shared.items():
        assert (row['start'], row['align_minutes'], row['status']) == ('align', 1.0, 'ok')
        assert row['samples'] == 9600  # 60 s of alignment and 36 s of navigation at 100 Hz
        assert all(np.isfinite(row[c]) for c in ALIGNMENT_COLUMNS)
        assert row['alignment_heading_sigma_arcsec'] > 0.0
        for key in row.keys() - TIMING - {'finished_at'}:
            assert row[key] == alone[run_id][key], key  # bit for bit
    # An aligned run is not the run from the truth of the same seed: a new run_id.
    assert not shared.keys() & {r['run_id'] for r in _rows(swept)}
    # `rins simulate --start align` of seed 2 (its own worker process): the same figures.
    summary_json = tmp_path / 'summary.json'
    assert cli.main(['simulate', '--config', str(config), '--mount', 'body_diagonal',
                     '--seed', '2', '--hours', '0.01', '--start', 'align', '--align-minutes',
                     '1', '--no-bag', '--out', str(tmp_path / 'sim'),
                     '--summary-json', str(summary_json)]) == 0
    flat = sweep.flatten_summary(json.loads(summary_json.read_text()))
    row = next(r for r in shared.values() if r['seed'] == 2)
    assert set(ALIGNMENT_COLUMNS) <= flat.keys()
    for key, value in flat.items():
        if key not in TIMING | {'scheme', 'mount'}:
            assert row[key] == value, key  # JSON floats are repr: exact


def test_local_workers_reuse_their_heap() -> None:
    import argparse
    import os

    from rins_bringup.sweep.execute import WORKER_MALLOC, _start_client

    client = _start_client(argparse.Namespace(scheduler=None, workers=1))
    try:
        seen = client.run(lambda: {k: os.environ.get(k) for k in WORKER_MALLOC})
    finally:
        client.close()
        client.cluster.close()
    assert list(seen.values()) == [WORKER_MALLOC]
