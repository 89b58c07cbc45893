"""
The workspace builds with colcon and every node executable resolves the way `ros2 run` does.

`ros2 run <pkg> <exe>` looks the package up in the ament index of each prefix on
AMENT_PREFIX_PATH (``share/ament_index/resource_index/packages/<pkg>``) and runs
``<prefix>/lib/<pkg>/<exe>``. The test does exactly that on a fresh colcon install tree.
"""

import os
from pathlib import Path
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = sorted(p.name for p in (REPO / 'src').iterdir() if (p / 'package.xml').exists())


@pytest.fixture(scope='module')
def install_base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    colcon = shutil.which('colcon', path=str(Path(sys.executable).parent))
    assert colcon, 'colcon must be installed in the same venv as rclpy'
    base = tmp_path_factory.mktemp('colcon')
    result = subprocess.run(
        [colcon, 'build', '--build-base', str(base / 'build'), '--install-base',
         str(base / 'install'), '--event-handlers', 'console_direct-'],
        cwd=REPO / 'ros2_ws', capture_output=True, text=True, timeout=600,
        env={**os.environ, 'COLCON_LOG_PATH': str(base / 'log')},
    )
    print(result.stdout[-3000:])
    assert result.returncode == 0, result.stderr[-3000:]
    assert f'Summary: {len(PACKAGES)} packages finished' in result.stdout
    return base / 'install'


def test_workspace_sees_every_package() -> None:
    assert (REPO / 'ros2_ws' / 'src').resolve() == (REPO / 'src').resolve()
    assert set(PACKAGES) >= {'rins_core', 'rins_turntable', 'rins_imu_sim', 'rins_nav',
                             'rins_bringup', 'rins_ros'}


@pytest.mark.parametrize('package', PACKAGES)
def test_package_manifest_is_format_3_ament_python(package: str) -> None:
    root = ET.parse(REPO / 'src' / package / 'package.xml').getroot()
    assert root.get('format') == '3'
    assert root.findtext('name') == package
    assert root.findtext('export/build_type') == 'ament_python'
    assert (REPO / 'src' / package / 'resource' / package).exists()
    cfg = (REPO / 'src' / package / 'setup.cfg').read_text()
    assert f'install_scripts=$base/lib/{package}' in cfg


def resolve_like_ros2_run(prefixes: list[Path], package: str, executable: str) -> Path:
    for prefix in prefixes:
        if (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).exists():
            candidate = prefix / 'lib' / package / executable
            if candidate.is_file() and os.access(candidate, os.X_OK):
                return candidate
            raise FileNotFoundError(f'{package} found in {prefix} but no executable {executable}')
    raise LookupError(f'package {package} not in the ament index of {prefixes}')


def test_every_executable_resolves_and_starts(install_base: Path) -> None:
    prefixes = sorted(p for p in install_base.iterdir() if (p / 'share').is_dir())
    env = {**os.environ, 'AMENT_PREFIX_PATH': os.pathsep.join(map(str, prefixes))}
    started = []
    for package in PACKAGES:
        lib = install_base / package / 'lib' / package
        for exe in sorted(lib.iterdir()) if lib.is_dir() else []:
            path = resolve_like_ros2_run(prefixes, package, exe.name)
            result = subprocess.run([str(path), '--help'], capture_output=True, text=True,
                                    env=env, timeout=120)
            assert result.returncode == 0, (exe.name, result.stderr[-2000:])
            assert 'usage' in result.stdout.lower(), result.stdout
            started.append(f'{package}/{exe.name}')
    assert 'rins_bringup/rins' in started, started
