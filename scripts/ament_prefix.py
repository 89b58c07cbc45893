"""
Make a Python environment an ament prefix for the packages installed editable into it.

``pip install -e`` (setuptools' develop mode) puts each package's executables where its
setup.cfg says (``lib/<package>``, where ``ros2 run`` looks) but skips ``data_files``: the
ament index marker, ``package.xml``, launch files and configuration that ``ros2 pkg``,
``ros2 run`` and ``ros2 launch`` find through ``share/``. This script installs them into
the prefix as symbolic links to the sources (so an edit shows at once), exactly at the paths
``setup.py`` gives them.

Usage: python ament_prefix.py PREFIX PACKAGE_DIR [PACKAGE_DIR ...]
"""

import os
from pathlib import Path
import runpy
import sys
from typing import Any


def data_files(package_dir: Path) -> list[tuple[str, list[str]]]:
    """The ``data_files`` of a package's setup.py, evaluated in its folder."""
    captured: dict[str, Any] = {}

    def fake_setup(**kwargs: Any) -> None:
        captured.update(kwargs)

    import setuptools

    real = setuptools.setup
    setuptools.setup = fake_setup  # type: ignore[assignment]
    cwd = Path.cwd()
    try:
        os.chdir(package_dir)
        runpy.run_path(str(package_dir / 'setup.py'), run_name='__main__')
    finally:
        os.chdir(cwd)
        setuptools.setup = real
    return [(dest, list(files)) for dest, files in captured.get('data_files', [])]


def install(prefix: Path, package_dir: Path) -> list[Path]:
    """Link every data file of the package into ``prefix``; the links made."""
    made = []
    for dest, files in data_files(package_dir):
        folder = prefix / dest
        folder.mkdir(parents=True, exist_ok=True)
        for name in files:
            source = (package_dir / name).resolve()
            link = folder / Path(name).name
            if link.is_symlink() or link.exists():
                link.unlink()
            link.symlink_to(source)
            made.append(link)
    return made


def main(argv: list[str]) -> int:
    prefix = Path(argv[1]).resolve()
    for package in argv[2:]:
        install(prefix, Path(package).resolve())
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
