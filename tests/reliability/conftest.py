"""
Fixtures of the fault tests: file systems the test can fill or make read-only, and a short
recorded bag to damage.
"""

from collections.abc import Iterator
from pathlib import Path
import subprocess

from live import MountTmpfs, rins
import pytest


@pytest.fixture()
def mount_tmpfs(tmp_path: Path) -> Iterator[MountTmpfs]:
    """
    ``mount(name, size='2m', read_only=False)``: a fresh tmpfs at ``tmp_path / name``.

    Skips the test, saying why, where mounting is not permitted (it needs root or
    CAP_SYS_ADMIN); everything mounted is unmounted afterwards.
    """
    mounted: list[Path] = []

    def mount(name: str, *, size: str = '2m', read_only: bool = False) -> Path:
        where = tmp_path / name
        where.mkdir()
        options = f'size={size}' + (',ro' if read_only else '')
        try:
            result = subprocess.run(['mount', '-t', 'tmpfs', '-o', options, 'tmpfs',
                                     str(where)], capture_output=True, text=True, timeout=30)
        except FileNotFoundError:
            pytest.skip('no mount command here: a small or read-only file system is needed')
        if result.returncode != 0:
            pytest.skip(f'mounting a tmpfs is not permitted here (needs root or '
                        f'CAP_SYS_ADMIN): {result.stderr.strip()}')
        mounted.append(where)
        return where

    yield mount
    for where in reversed(mounted):
        subprocess.run(['umount', '-l', str(where)], capture_output=True, timeout=30)


@pytest.fixture(scope='module')
def recorded_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """7.2 s of ``rins simulate --record-imu``: 720 IMU samples and 721 joint states."""
    out = tmp_path_factory.mktemp('recorded') / 'sim'
    result = rins('simulate', '--hours', '0.002', '--record-imu', '--out', str(out))
    assert result.returncode == 0, result.stderr[-3000:]
    return out / 'bag'
