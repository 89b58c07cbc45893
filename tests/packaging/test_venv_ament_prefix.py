"""
The README's venv is an ament prefix by itself: with AMENT_PREFIX_PATH on ``.venv`` alone,
every rins package, executable and launch file resolves exactly as ros2cli (``ros2 pkg``,
``ros2 run``) and launch_ros (``ros2 launch``, ``Node``) resolve them, through
ament_index_python, and every executable honours the ROS arguments they append.

ros2cli's ``ros2 run`` (ros2pkg.api.get_executable_paths) takes the package prefix from
``get_package_prefix`` and runs an executable file under ``<prefix>/lib/<package>``;
launch_ros's ``ExecutableInPackage`` does the same, and ``ros2 launch`` finds the file
under ``get_package_share_directory``. launch_ros's ``Node`` always appends
``--ros-args -r __node:=<name>`` (and its parameters as ``--params-file``).
"""

import os
from pathlib import Path
import subprocess
import sys
import time

import pytest

REPO = Path(__file__).resolve().parents[2]
VENV = Path(sys.prefix)
PACKAGES = sorted(p.name for p in (REPO / 'src').iterdir() if (p / 'package.xml').exists())
ENV = {**os.environ, 'AMENT_PREFIX_PATH': str(VENV)}


def _ament(code: str) -> str:
    # A fresh interpreter: ament_index_python reads AMENT_PREFIX_PATH at call time, but a
    # clean process also proves nothing else (a sourced workspace) is needed.
    result = subprocess.run([sys.executable, '-c', code], env=ENV, capture_output=True,
                            text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_every_package_is_in_the_venvs_ament_index() -> None:
    out = _ament('from ament_index_python.packages import get_packages_with_prefixes as g\n'
                 'for name, prefix in sorted(g().items()): print(name, prefix)')
    found = dict(line.split(' ', 1) for line in out.splitlines())
    for package in PACKAGES:
        assert found.get(package) == str(VENV), (package, found.get(package))


@pytest.mark.parametrize('package', PACKAGES)
def test_share_holds_the_manifest(package: str) -> None:
    share = Path(_ament('from ament_index_python.packages import get_package_share_directory'
                        f" as s\nprint(s('{package}'))").strip())
    assert share == VENV / 'share' / package
    assert (share / 'package.xml').read_text() == (REPO / 'src' / package /
                                                   'package.xml').read_text()


def test_launch_file_and_config_are_installed() -> None:
    share = Path(_ament('from ament_index_python.packages import get_package_share_directory'
                        " as s\nprint(s('rins_bringup'))").strip())
    # ros2 launch searches the package's share folder for the file name.
    found = sorted(share.rglob('rins.launch.py'))
    assert found == [share / 'launch' / 'rins.launch.py']
    assert (share / 'config' / 'rins.yaml').read_text() == (REPO / 'config' /
                                                            'rins.yaml').read_text()


def _executables() -> list[tuple[str, Path]]:
    out = _ament(
        'import os\nfrom ament_index_python.packages import get_package_prefix\n'
        f'for pkg in {PACKAGES!r}:\n'
        "    base = os.path.join(get_package_prefix(pkg), 'lib', pkg)\n"
        '    for name in sorted(os.listdir(base)) if os.path.isdir(base) else []:\n'
        '        path = os.path.join(base, name)\n'
        '        if os.path.isfile(path) and os.access(path, os.X_OK):\n'
        '            print(pkg, path)\n')
    return [(line.split(' ', 1)[0], Path(line.split(' ', 1)[1])) for line in out.splitlines()]


def test_ros2_run_finds_every_node_and_the_cli() -> None:
    found = {(pkg, path.name) for pkg, path in _executables()}
    assert found >= {('rins_turntable', 'turntable_node'), ('rins_imu_sim', 'imu_sim_node'),
                     ('rins_nav', 'nav_node'), ('rins_bringup', 'rins')}


@pytest.mark.parametrize(('package', 'path'), _executables(), ids=lambda x: str(x))
def test_every_executable_takes_the_ros_arguments_launch_ros_appends(package: str,
                                                                     path: Path) -> None:
    argv = [str(path), '--help', '--ros-args', '-r', '__node:=probe']
    if path.name == 'rins':
        argv = [str(path), 'record', '--help', '--ros-args', '-r', '__node:=recorder']
    result = subprocess.run(argv, env=ENV, capture_output=True, text=True, timeout=120,
                            check=False)
    assert result.returncode == 0, result.stderr[-2000:]
    assert 'usage' in result.stdout.lower()


def test_rins_record_runs_under_the_name_launch_gives_it(tmp_path: Path) -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    out = tmp_path / 'bag'
    rins = VENV / 'lib' / 'rins_bringup' / 'rins'
    process = subprocess.Popen([str(rins), 'record', '--out', str(out), '--topics', '/chatter',
                                '--progress-topic', '', '--ros-args', '-r', '__node:=recorder'],
                               env=ENV, stderr=subprocess.PIPE, text=True)
    context = Context()
    rclpy.init(context=context)
    try:
        probe = Node('probe', context=context)
        deadline = time.monotonic() + 30.0
        names: list[str] = []
        while time.monotonic() < deadline and 'recorder' not in names:
            names = probe.get_node_names()
            time.sleep(0.1)
        assert 'recorder' in names, names
        probe.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        process.send_signal(2)
        _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    assert (out / 'metadata.yaml').is_file()
