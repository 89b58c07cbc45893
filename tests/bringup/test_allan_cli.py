"""
``rins allan``: the targets on 3 h static records, the outputs, and bags with and without truth.
"""

import json
import math
from pathlib import Path
import subprocess

import numpy as np
import pytest
import yaml

from rins_bringup.allan import analyse, bag_record, simulate_static
from rins_bringup.bag import BagWriter, read_raw
from rins_core.allan import (
    FLICKER_FLOOR,
    GAUSS_MARKOV_PEAK,
    AllanCurve,
    fit_noise_terms,
    gauss_markov_adev,
)
from rins_core.imu_model import TRIADS
from rins_core.units import DEG_PER_H, DEG_PER_SQRT_H, MICRO_G

RINS = str(Path(__file__).resolve().parents[2] / '.venv' / 'bin' / 'rins')

GM_CONFIG = """\
imu_sim_node:
  ros__parameters:
    gyro_bias_instability_deg_per_h: [0.1]
    gyro_correlation_time_s: [10.0]
    accel_bias_instability_ug: [5.0]
    accel_correlation_time_s: [10.0]
"""
"""A Gauss-Markov bias a 3 h record resolves: its hump (at 1.89 T = 19 s) has ~550 EDF and
the white noise adds 0.2 % to it (gyro 0.018 deg/h at 19 s against 0.062 deg/h of hump;
accel 0.23 against 3.1 micro-g). A bias of T = 1 h would peak at 1.9 h with ~1 EDF in 3 h."""


def test_3h_static_record_recovers_white_noise_within_3_percent() -> None:
    record, model = simulate_static(None, hours=3.0, seed=11, errors=None)
    results = analyse(record, progress=False)
    for triad in TRIADS:
        for axis, result in enumerate(results[triad]):
            fit = result.terms.white_noise
            configured = model.triad(triad).white_noise[axis]
            assert not fit.bound
            assert fit.value == pytest.approx(configured, rel=0.03), (triad, axis)
            # The Allan deviation's own uncertainty at tau = 1 s, where N is read: EDF
            # ~1.5e4 for 1.08e6 samples (m = 100), i.e. 0.57 %: the 3 % target is more
            # than 5 of it (and the fit leans on the shorter taus, with more EDF still).
            assert fit.edf > 1.4e4
            assert 5.0 * fit.relative_sigma < 0.03


def test_3h_static_record_recovers_a_gauss_markov_bias_within_20_percent(
        tmp_path: Path) -> None:
    config = tmp_path / 'gm.yaml'
    config.write_text(GM_CONFIG)
    record, model = simulate_static(str(config), hours=3.0, seed=5, errors=None)
    results = analyse(record, progress=False)
    for triad in TRIADS:
        errors = model.triad(triad)
        for axis, result in enumerate(results[triad]):
            sigma = errors.bias_instability[axis]
            fit = result.terms.bias_instability
            assert not fit.bound
            assert fit.value == pytest.approx(sigma, rel=0.20), (triad, axis)
            # What the same fit reads on the closed-form curve (white + Gauss-Markov):
            # 0.6174 / 0.664 = 0.93 sigma, a 7 % shortfall that is the method's, leaving
            # 13 % of the 20 %; the estimate's own relative uncertainty at the hump is
            # 1 / sqrt(2 EDF) = 3.0 % (Greenhall's EDF for flicker, ~550 there), so the
            # target is 4.3 of it away. The reading must agree with the closed form within
            # 4 of it.
            curve = result.curve
            exact = np.sqrt(errors.white_noise[axis] ** 2 / curve.tau + gauss_markov_adev(
                curve.tau, sigma=sigma, correlation_time=errors.correlation_time[axis]) ** 2)
            expected = fit_noise_terms(AllanCurve(tau=curve.tau, adev=exact, edf=curve.edf))
            assert expected.bias_instability.value / sigma == pytest.approx(
                GAUSS_MARKOV_PEAK / FLICKER_FLOOR, rel=0.02)
            assert fit.relative_sigma < 0.031
            assert fit.value == pytest.approx(expected.bias_instability.value,
                                              rel=4.0 * fit.relative_sigma), (triad, axis)
            # The white noise is still read within 3 % below the hump's rise.
            assert result.terms.white_noise.value == pytest.approx(errors.white_noise[axis],
                                                                   rel=0.03)


def test_command_writes_png_kalibr_yaml_and_summary(tmp_path: Path) -> None:
    out = tmp_path / 'allan'
    summary_file = tmp_path / 'summary.json'
    done = subprocess.run([RINS, 'allan', '--simulate-static', '--hours', '0.25', '--seed',
                           '3', '--out', str(out), '--summary-json', str(summary_file)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert 'differenced against its truth' in done.stdout
    assert (out / 'allan.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    summary = json.loads(summary_file.read_text())
    assert summary == json.loads((out / 'allan.json').read_text())
    assert summary['differenced_against_truth'] is True and summary['seed'] == 3
    for key in ('gyro_arw_deg_per_sqrt_h', 'accel_white_noise_ug_per_sqrt_hz',
                'gyro_bias_instability_deg_per_h', 'accel_random_walk_ug_per_sqrt_s'):
        assert len(summary[key]) == 3
    # 0.25 h: EDF ~1200 at tau = 1 s, 2 % per axis; 15 % is > 7 of it.
    np.testing.assert_allclose(summary['gyro_arw_deg_per_sqrt_h'], 0.0003, rtol=0.15)
    np.testing.assert_allclose(summary['accel_white_noise_ug_per_sqrt_hz'], 1.0, rtol=0.15)
    kalibr = yaml.safe_load((out / 'imu.yaml').read_text())
    assert kalibr['update_rate'] == 100.0 and kalibr['rostopic'] == '/imu/data_raw'
    # Kalibr's units (rad/s/sqrt(Hz), m/s^2/sqrt(Hz)), the largest axis; 7 printed digits.
    assert kalibr['gyroscope_noise_density'] == pytest.approx(
        max(summary['gyro_arw_deg_per_sqrt_h']) * DEG_PER_SQRT_H, rel=1e-6)
    assert kalibr['accelerometer_noise_density'] == pytest.approx(
        max(summary['accel_white_noise_ug_per_sqrt_hz']) * MICRO_G, rel=1e-6)
    walk = summary['gyro_rate_random_walk_deg_per_h_per_sqrt_h']
    assert kalibr['gyroscope_random_walk'] == pytest.approx(
        max(walk) * DEG_PER_H / math.sqrt(3600.0), rel=1e-6)
    assert kalibr['accelerometer_random_walk'] > 0.0
    header = (out / 'imu.yaml').read_text()
    assert 'upper bound' in header  # white noise only: no +1/2 stretch in 0.25 h


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp('allan_bags')
    result = {}
    for errors in ('none', 'random'):
        out = root / errors
        subprocess.run([RINS, 'simulate', '--record-imu', '--hours', '0.05', '--errors',
                        errors, '--out', str(out)], check=True, capture_output=True)
        result[errors] = out / 'bag'
    return result


def test_bag_record_is_differenced_against_its_truth(bags: dict[str, Path]) -> None:
    record = bag_record(bags['none'], None)
    assert record.differenced and 'differenced against its truth' in record.note
    assert record.gyro.shape == (18000, 3)
    # Error-free IMU on the swaying ship and turning gimbals (rates up to 0.1 rad/s): the
    # truth regenerated from the recorded joint states equals the recorded increments to
    # round-off (a few ulp of 1e-3 rad per sample, times 100 Hz).
    assert np.max(np.abs(record.gyro)) < 1e-12
    assert np.max(np.abs(record.accel)) < 1e-10
    noisy = bag_record(bags['random'], None)
    results = analyse(noisy, progress=False)
    for axis in range(3):
        fit = results['gyro'][axis].terms.white_noise
        # 3 min: EDF ~270 at tau = 1 s, 4.3 %; within 5 of it.
        assert fit.value == pytest.approx(0.0003 * DEG_PER_SQRT_H,
                                          rel=5.0 * fit.relative_sigma)


def test_bag_without_truth_is_analysed_raw_and_says_so(bags: dict[str, Path],
                                                       tmp_path: Path) -> None:
    raw = tmp_path / 'imu_only'
    with BagWriter(raw) as writer:
        writer.add_topic('/imu/data_raw', 'sensor_msgs/msg/Imu')
        for topic, _, stamp, data in read_raw(bags['random'], ['/imu/data_raw']):
            writer.write(topic, stamp, data)
    record = bag_record(raw, None)
    assert not record.differenced
    assert 'no truth in the bag' in record.note and 'at rest only' in record.note
    # The raw rates carry the Earth rate and the sway (up to ~0.1 rad/s).
    assert np.max(np.abs(record.gyro)) > 1e-2


def test_bad_input_exits_2_before_work(bags: dict[str, Path], tmp_path: Path) -> None:
    def allan(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([RINS, 'allan', *args], capture_output=True, text=True)

    other = tmp_path / 'other.yaml'
    other.write_text('imu_sim_node:\n  ros__parameters:\n    roll_amplitude_deg: 2.0\n')
    wrong = allan('--bag', str(bags['none']), '--config', str(other), '--out',
                  str(tmp_path / 'a'))
    assert wrong.returncode == 2 and 'differs from the configured scenario' in wrong.stderr
    missing = allan('--bag', str(tmp_path / 'nothing'), '--out', str(tmp_path / 'b'))
    assert missing.returncode == 2 and 'not found' in missing.stderr
    seeded = allan('--bag', str(bags['none']), '--seed', '2', '--out', str(tmp_path / 'c'))
    assert seeded.returncode == 2 and '--seed applies to --simulate-static only' in seeded.stderr
    hours = allan('--simulate-static', '--hours', '-1', '--out', str(tmp_path / 'd'))
    assert hours.returncode == 2 and '--hours -1.0: allowed: > 0' in hours.stderr
    quiet = allan('--simulate-static', '--errors', 'bias', '--hours', '0.01', '--out',
                  str(tmp_path / 'e'))
    assert quiet.returncode == 2 and 'does not vary' in quiet.stderr
    for name in 'abcde':
        assert not (tmp_path / name).exists()
