"""Tests of ``rins analyze`` (rins_bringup.analyze), run as a real process."""

import argparse
import csv
import io
import json
import math
from pathlib import Path
import struct
import subprocess
import sys

import pytest

from rins_bringup import analyze
from rins_core.schedule import SchemeError, builtin_scheme_yaml

PI = math.pi
# the design document's reference accuracy; JSON carries floats at full (repr) precision.
REF = 1e-12


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'rins_bringup.cli', 'analyze', *args],
                          capture_output=True, text=True, timeout=120, check=False)


def _json(*args: str) -> dict:  # type: ignore[type-arg]
    result = _run(*args, '--format', 'json')
    assert result.returncode == 0, result.stderr
    doc: dict = json.loads(result.stdout)  # type: ignore[type-arg]
    return doc


@pytest.mark.parametrize('mount', ['traditional', 'body_diagonal'])
def test_json_scale_factor_reference(mount: str) -> None:
    doc = _json('--scheme', 'zha16', '--mount', mount, '--error', 'scale_factor')
    assert set(doc) == {'scheme', 'mount', 'error', 'steps', 'mean_attitude_error_enu',
                        'mean_velocity_error_en'}
    assert (doc['scheme'], doc['mount'], doc['error']) == ('zha16', mount, 'scale_factor')
    assert [s['step'] for s in doc['steps']] == list(range(1, 17))
    assert doc['steps'][1]['attitude_error_enu'] == pytest.approx([-PI, 0.0, PI], abs=REF)
    assert all(len(s['attitude_error_enu']) == 3 and len(s['velocity_error_en']) == 2
               for s in doc['steps'])


def test_json_installation_reference_and_means() -> None:
    body = _json('--scheme', 'zha16', '--mount', 'body_diagonal', '--error', 'installation')
    assert body['steps'][0]['attitude_error_enu'] == pytest.approx(
        [0.0, 4 * math.sqrt(2) / 3, 5 * PI / 3], abs=REF)
    assert body['mean_attitude_error_enu'] == pytest.approx([0.0, 0.0, 0.0], abs=REF)
    trad = _json('--scheme', 'zha16', '--mount', 'traditional', '--error', 'installation')
    assert trad['mean_attitude_error_enu'][1] == pytest.approx(0.0, abs=REF)
    assert abs(trad['mean_attitude_error_enu'][0]) > 0.5
    assert abs(trad['mean_attitude_error_enu'][2]) > 0.5


def test_scheme_from_yaml_file_gives_the_same_numbers(tmp_path: Path) -> None:
    path = tmp_path / 'my_zha16.yaml'
    path.write_text(builtin_scheme_yaml('zha16'), encoding='utf-8')
    from_file = _json('--scheme', str(path), '--mount', 'body_diagonal', '--error', 'bias')
    builtin = _json('--scheme', 'zha16', '--mount', 'body_diagonal', '--error', 'bias')
    assert from_file == builtin


def test_csv_matches_json() -> None:
    args = ('--scheme', 'zha8', '--mount', 'body_diagonal', '--error', 'installation')
    result = _run(*args, '--format', 'csv')
    assert result.returncode == 0, result.stderr
    rows = list(csv.reader(io.StringIO(result.stdout)))
    assert tuple(rows[0]) == analyze.CSV_HEADER
    assert len(rows) == 1 + 8 + 1 and rows[-1][0] == 'mean'
    doc = _json(*args)
    for row, step in zip(rows[1:-1], doc['steps'], strict=True):
        assert int(row[0]) == step['step']
        # repr floats round-trip exactly.
        assert [float(x) for x in row[1:]] == step['attitude_error_enu'] + step[
            'velocity_error_en']
    assert [float(x) for x in rows[-1][1:]] == (doc['mean_attitude_error_enu']
                                                + doc['mean_velocity_error_en'])


def test_table_has_units_and_one_row_per_step() -> None:
    result = _run('--scheme', 'zha16', '--mount', 'traditional', '--error', 'bias')
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert 'units of k' in out and 'k g t_r' in out and 'rad/s' in out
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.split()[:1] == ['step'])
    body = lines[header + 1:]
    assert [line.split()[0] for line in body] == [str(j) for j in range(1, 17)] + ['mean']
    assert all(len(line) == len(lines[header]) for line in body)  # aligned columns


def _png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    assert data[12:16] == b'IHDR'
    width, height = struct.unpack('>II', data[16:24])
    return width, height


def test_plot_writes_a_png(tmp_path: Path) -> None:
    path = tmp_path / 'zha16_installation.png'
    result = _run('--scheme', 'zha16', '--mount', 'body_diagonal', '--error', 'installation',
                  '--format', 'json', '--plot', str(path))
    assert result.returncode == 0, result.stderr
    json.loads(result.stdout)  # the requested output is still printed
    assert path.stat().st_size > 10_000
    width, height = _png_size(path)
    assert width > 800 and height > 500


@pytest.mark.parametrize(
    ('args', 'fragments'),
    [
        (['--scheme', 'zha99'], ['--scheme', "'zha99'", 'zha16', 'nor a readable file']),
        (['--mount', 'diagonal'], ['--mount', "'diagonal'", 'traditional']),
        (['--error', 'drift'], ['--error', "'drift'", 'scale_factor']),
        (['--format', 'xml'], ['--format', "'xml'", 'json']),
        (['--plot', '/nonexistent/dir/out.png'], ['--plot', '/nonexistent/dir', 'does not exist']),
        (['--plot', 'out.xyz'], ['--plot', "'out.xyz'", '.png']),
    ],
)
def test_bad_input_exits_2_naming_option_and_value(args: list[str], fragments: list[str],
                                                   tmp_path: Path) -> None:
    base = {'--scheme': 'zha16', '--mount': 'traditional', '--error': 'installation'}
    argv = {**base, **dict(zip(args[::2], args[1::2], strict=True))}
    result = subprocess.run(
        [sys.executable, '-m', 'rins_bringup.cli', 'analyze',
         *[x for kv in argv.items() for x in kv]],
        capture_output=True, text=True, timeout=120, check=False, cwd=tmp_path)
    assert result.returncode == 2
    assert result.stdout == ''  # nothing computed or printed
    for fragment in fragments:
        assert fragment in result.stderr, result.stderr
    assert list(tmp_path.iterdir()) == []


def test_bad_scheme_file_exits_2(tmp_path: Path) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text('moves: [{gimbal: middle, angle_deg: 180, rate_deg_per_s: 6, rest_s: 1}]\n',
                    encoding='utf-8')
    result = _run('--scheme', str(path), '--mount', 'traditional', '--error', 'bias')
    assert result.returncode == 2
    assert '--scheme' in result.stderr and str(path) in result.stderr
    assert 'moves[0].gimbal' in result.stderr and 'middle' in result.stderr
    assert result.stdout == ''


def test_add_arguments_and_run_in_process(capsys: pytest.CaptureFixture[str]) -> None:
    # The way the `rins` CLI wires the subcommand.
    parser = argparse.ArgumentParser(prog='rins analyze')
    analyze.add_arguments(parser)
    args = parser.parse_args(['--scheme', 'zha16', '--mount', 'traditional',
                              '--error', 'scale_factor', '--format', 'json'])
    assert analyze.run(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc['steps'][1]['attitude_error_enu'] == pytest.approx([-PI, 0.0, PI], abs=REF)
    args.scheme = 'nope'
    with pytest.raises(SchemeError, match="--scheme = 'nope'"):
        analyze.run(args)  # rins_bringup.cli.main reports it (exit 2)
