"""
Tests for ``rins calibrate``: the files it writes, the calibration file as a ``--config``
of ``rins simulate``, the summary JSON's structure, the study's tables, bad options.
"""

import json

import numpy as np
from numpy.testing import assert_allclose
import pytest

from rins_bringup.calibrate_cli import parse_seeds
from rins_bringup.cli import main
from rins_bringup.cli_support import UsageError
from rins_bringup.run_config import RunOptions, build_run_config
from rins_core.calibration import TERMS

# 3 min from power-on: the coarse alignment (2 min) and one minute of calibration.
HOURS = '0.05'
DETERMINISTIC = 'bias,scale_factor,installation'


def test_calibrate_writes_the_calibration_file_summary_and_plot(tmp_path, capsys):
    out = tmp_path / 'cal'
    summary_path = tmp_path / 'extra.json'
    assert main(['calibrate', '--hours', HOURS, '--seed', '2', '--error-draw', 'gaussian',
                 '--out', str(out), '--summary-json', str(summary_path)]) == 0
    printed = capsys.readouterr().out
    for term in TERMS:
        assert term.key in printed
    summary = json.loads((out / 'summary.json').read_text())
    assert summary == json.loads(summary_path.read_text())
    assert summary['scheme'] == 'calib6' and summary['error_draw'] == 'gaussian'
    assert summary['filter_rate_hz'] == 1.0
    assert set(summary['terms']) == {t.key for t in TERMS}
    for term in TERMS:
        entry = summary['terms'][term.key]
        size = 6 if term.kind == 'installation' else 3
        assert all(len(entry[k]) == size for k in ('estimate', 'sigma', 'truth', 'error'))
        assert_allclose(np.subtract(entry['estimate'], entry['truth']), entry['error'],
                        rtol=1e-12, atol=1e-15)
        assert all(s > 0 for s in entry['sigma'])
    assert (out / 'calibration_sigma.png').stat().st_size > 10_000

    # The file is a params file whose calibrated_* are the summary's estimates.
    config = build_run_config(out / 'calibration.yaml', RunOptions())
    loaded = config.calibration
    assert loaded is not None
    for term in TERMS:
        value = np.asarray(getattr(loaded, f'{term.triad}_{term.kind}')) / term.unit
        assert_allclose(value, summary['terms'][term.key]['estimate'], rtol=1e-12,
                        atol=1e-15)
    assert main(['simulate', '--config', str(out / 'calibration.yaml'), '--seed', '2',
                 '--error-draw', 'gaussian', '--hours', '0.01', '--no-bag', '--out',
                 str(tmp_path / 'sim')]) == 0


def test_calibrate_study_tables(tmp_path, capsys):
    out = tmp_path / 'study'
    assert main(['calibrate', '--study', '--seeds', '2', '--nav-seeds', '1', '--hours', HOURS,
                 '--nav-hours', '0.01', '--nav-align-minutes', '3', '--jobs', '1',
                 '--error-draw', 'gaussian', '--out', str(out)]) == 0
    data = json.loads((out / 'study.json').read_text())
    assert data['seeds'] == [1, 2]
    rows = data['terms']
    assert len(rows) == 2 * sum(6 if t.kind == 'installation' else 3 for t in TERMS)
    assert all(r['seeds'] == 2 and r['error_p95'] >= r['error_p50'] for r in rows)
    cases = {r['case'] for r in data['navigation'] if 'final_position_nmi' in r}
    assert cases == {'all/uncalibrated', 'all/calibrated',
                     'bias,scale_factor,installation/uncalibrated',
                     'bias,scale_factor,installation/calibrated'}
    assert 'calibrated / uncalibrated' in capsys.readouterr().out
    # Each row says whether it meets the targets; the per-seed values are kept.
    for r in rows:
        assert r['p95_met'] == (r['error_p95'] <= r['target_p95'])
        assert r['consistent'] == (1 / 1.5 <= r['sigma_over_rms'] <= 1.5)
    assert sorted((r['mount'], r['seed']) for r in data['runs']) == [
        ('body_diagonal', 1), ('body_diagonal', 2), ('traditional', 1), ('traditional', 2)]
    assert sum('navigation' in r for r in data['runs']) == 2
    assert (out / 'study_terms.png').stat().st_size > 10_000


def test_calibrate_study_navigates_the_deterministic_part_alone(tmp_path):
    out = tmp_path / 'study'
    assert main(['calibrate', '--study', '--seeds', '1', '--nav-seeds', '1', '--hours', HOURS,
                 '--nav-hours', '0.01', '--nav-align-minutes', '3', '--jobs', '1',
                 '--nav-errors', 'deterministic', '--out', str(out)]) == 0
    data = json.loads((out / 'study.json').read_text())
    cases = {r['case'] for r in data['navigation'] if 'final_position_nmi' in r}
    assert cases == {'bias,scale_factor,installation/uncalibrated',
                     'bias,scale_factor,installation/calibrated'}
    ratios = [r for r in data['navigation'] if 'ratio_mean' in r]
    assert len(ratios) == 2 and all(r['case'].startswith(DETERMINISTIC) for r in ratios)


def test_parse_seeds():
    assert parse_seeds('3') == [1, 2, 3]
    assert parse_seeds('4-6') == [4, 5, 6]
    assert parse_seeds('2,9') == [2, 9]
    with pytest.raises(UsageError, match="--seeds = 'x'"):
        parse_seeds('x')


@pytest.mark.parametrize('argv, message', [
    (['calibrate', '--hours', '-1'], '--hours = -1.0: allowed: > 0'),
    (['calibrate', '--hours', '0.01'], 'hours = 0.01: allowed: longer than the coarse'),
    (['calibrate', '--study', '--seeds', '5-1'], "--seeds = '5-1'"),
    (['calibrate', '--error-draw', 'wild'], 'error_draw'),
])
def test_bad_options_are_named(argv, message, tmp_path, capsys):
    assert main([*argv, '--out', str(tmp_path / 'o')]) == 2
    assert message in capsys.readouterr().err
