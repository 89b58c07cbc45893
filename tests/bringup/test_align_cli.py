"""
rins align, rins simulate --start align and rins align-study, run as the command line runs
them (short alignments): outputs, summary keys, option errors.
"""

import json

import numpy as np
import pytest

from rins_bringup.cli import main

# A short alignment: 20 s coarse, 60 s in all.
SHORT = ('nav_node:\n  ros__parameters:\n    coarse_align_duration_s: 20.0\n'
         '    align_duration_s: 60.0\n')


@pytest.fixture
def short_config(tmp_path):
    path = tmp_path / 'short.yaml'
    path.write_text(SHORT)
    return path


def test_rins_align_writes_table_csv_png_and_summary(tmp_path, short_config, capsys):
    out = tmp_path / 'align'
    summary_path = tmp_path / 'align.json'
    assert main(['align', '--config', str(short_config), '--mount', 'body_diagonal',
                 '--out', str(out), '--summary-json', str(summary_path)]) == 0
    printed = capsys.readouterr().out
    assert 'heading err' in printed and '\n     60 ' in printed
    summary = json.loads((out / 'summary.json').read_text())
    assert summary == json.loads(summary_path.read_text())
    assert summary['align_minutes'] == 1.0 and summary['mount'] == 'body_diagonal'
    assert len(summary['alignment_level_error_arcsec']) == 2
    assert summary['alignment_heading_sigma_arcsec'] > 0.0
    csv = (out / 'align.csv').read_text().splitlines()
    # One row per filter epoch of the fine alignment, 20 s to 60 s, plus the header.
    assert len(csv) == 1 + 41
    assert csv[0].startswith('time_s,heading_error_arcsec,heading_sigma_arcsec')
    assert float(csv[-1].split(',')[0]) == 60.0
    assert float(csv[-1].split(',')[1]) == pytest.approx(
        summary['alignment_heading_error_arcsec'], rel=1e-12)
    assert (out / 'align.png').stat().st_size > 10_000


def test_simulate_start_align_summary_has_the_alignment_figures(tmp_path, short_config):
    summary_path = tmp_path / 's.json'
    assert main(['simulate', '--config', str(short_config), '--start', 'align',
                 '--hours', '0.01', '--no-bag', '--out', str(tmp_path / 'sim'),
                 '--summary-json', str(summary_path)]) == 0
    summary = json.loads(summary_path.read_text())
    for key in ('alignment_heading_error_arcsec', 'alignment_level_error_arcsec',
                'alignment_heading_sigma_arcsec'):
        assert key in summary
    assert np.isfinite(summary['alignment_heading_error_arcsec'])
    # The run is the alignment then 36 s of navigation: 96 s of samples.
    assert summary['samples'] == 9600 and summary['hours'] == 0.01


def test_simulate_from_truth_has_no_alignment_figures(tmp_path):
    summary_path = tmp_path / 's.json'
    assert main(['simulate', '--hours', '0.01', '--no-bag', '--out', str(tmp_path / 'sim'),
                 '--summary-json', str(summary_path)]) == 0
    assert not any(k.startswith('alignment_') for k in json.loads(summary_path.read_text()))


@pytest.mark.parametrize('argv, message', [
    (['align', '--align-minutes', '0'], '--align-minutes = 0'),
    (['align', '--align-minutes', '2.005'], 'align_duration_s = 120.3'),
    (['simulate', '--start', 'align', '--align-minutes', '1', '--no-bag'],
     'coarse_align_duration_s = 120.0: allowed: at most align_duration_s'),
    (['align-study', '--parts', 'everything'], "--parts: 'everything'"),
])
def test_bad_options_are_named(argv, message, tmp_path, capsys):
    assert main([*argv, '--out', str(tmp_path / 'o')]) == 2
    assert message in capsys.readouterr().err


def test_align_study_alignment_part_two_seeds(tmp_path, short_config, capsys):
    out = tmp_path / 'study'
    assert main(['align-study', '--config', str(short_config), '--parts', 'alignment',
                 '--seeds', '2', '--align-minutes', '1', '--jobs', '1',
                 '--out', str(out)]) == 0
    report = json.loads((out / 'study.json').read_text())
    rows = report['alignment']
    assert {(r['mount'], r['turntable']) for r in rows} == {
        (m, t) for m in ('traditional', 'body_diagonal') for t in ('zha16', 'static')}
    assert all(r['seeds'] == 2 for r in rows)
    assert {r['quantity'] for r in report['nees']} == {'nees', 'nees_attitude'}
    assert (out / 'study_nees.png').exists() and (out / 'study_heading.png').exists()
    assert 'heading RMS' in capsys.readouterr().out


def test_align_study_aided_part_reports_consistency_figures(tmp_path, short_config, capsys):
    out = tmp_path / 'study'
    assert main(['align-study', '--config', str(short_config), '--parts', 'aided',
                 '--seeds', '2', '--align-minutes', '1', '--hours', '0.5', '--fix-period-s',
                 '300', '--jobs', '1', '--out', str(out)]) == 0
    rows = json.loads((out / 'study.json').read_text())['aided']
    assert [r['mount'] for r in rows] == ['traditional', 'body_diagonal']
    for r in rows:
        assert r['seeds'] == 2
        # The plumbing: shares, ordered (the reference itself: tests/core/
        # test_filter_consistency.py against the binomial closed form).
        assert 0.0 <= r['worst_expected_p5'] <= r['worst_expected_median'] <= 1.0
        assert np.isfinite(r['north_z2_mean']) and r['north_z2_mean'] > 0.0
    assert 'worst expected' in capsys.readouterr().out
    assert (out / 'study_aided.png').exists()
