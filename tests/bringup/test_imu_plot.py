"""``rins imu-plot``: the core's IMU outputs, drawn; bad input named."""

from pathlib import Path

import numpy as np
import pytest

from rins_bringup.cli import main
from rins_bringup.imu_plot import imu_outputs
from rins_core.imu_model import ImuErrorInjector, default_error_model
from rins_core.imu_truth import TruthGenerator
from rins_core.schedule import builtin_scheme
from rins_core.trajectory import default_scenario
from rins_core.turntable import Turntable


def test_writes_a_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'imu.png'
    assert main(['imu-plot', '--duration', '20', '--out', str(out)]) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert '2000 samples' in capsys.readouterr().out


def test_later_window_continues_the_error_stream() -> None:
    sc, tt = default_scenario(), Turntable(builtin_scheme('zha16'))
    t, gyro, accel = imu_outputs(sc, tt, 'body_diagonal', 'none', 1, 100.0, 500, 700)
    np.testing.assert_array_equal(t, np.arange(501, 701) / 100.0)
    truth = TruthGenerator(sc, tt, 'body_diagonal', 100.0).increments(0, 700)
    np.testing.assert_array_equal(gyro, truth.dtheta_m[500:] * 100.0)
    _, gyro_all, _ = imu_outputs(sc, tt, 'body_diagonal', 'all', 3, 100.0, 500, 700)
    injector = ImuErrorInjector(default_error_model(), 100.0, seed=3)
    dtheta, _ = injector.apply(truth.dtheta_m, truth.dv_m)
    np.testing.assert_array_equal(gyro_all, dtheta[500:] * 100.0)


@pytest.mark.parametrize(('args', 'fragment'), [
    (['--errors', 'bogus'], "unknown word 'bogus'"),
    (['--scheme', 'nope'], "--scheme = 'nope': neither a built-in scheme"),
    (['--duration', '0'], '--duration 0.0: allowed'),
    (['--out', 'x.jpg'], "--out 'x.jpg': allowed: a file ending in .png"),
])
def test_bad_input_is_named(args: list[str], fragment: str,
                            capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    argv = ['imu-plot', '--out', str(tmp_path / 'a.png')] + args
    assert main(argv) == 2
    assert fragment in capsys.readouterr().err
