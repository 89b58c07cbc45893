"""
Point the ROS wheels' CMake export files at this environment's Python and numpy headers.

The ``ros-jazzy-*`` message wheels on PyPI were built in a manylinux image whose Python lives
in ``/opt/python/cp311-cp311``; their ``*__rosidl_generator_pyExport.cmake`` files keep that
prefix's include directories (Python's and numpy's) in ``INTERFACE_INCLUDE_DIRECTORIES``.
CMake refuses to generate a build that links a missing include directory, so an interface
package that depends on those messages (tf2_msgs on geometry_msgs) cannot be configured
until the paths name this environment's directories. Rewriting them is idempotent: a file
already fixed is left untouched, and any other path of the builder's prefix left behind
is an error, so a wheel built elsewhere fails here, not halfway through a build.

Run it with the environment's own interpreter: ``.venv/bin/python fix_cmake_exports.py .venv``.
"""

from pathlib import Path
import re
import sys
import sysconfig

# The wheel builder's interpreter prefix (manylinux: /opt/python/cp311-cp311).
BUILDER_PREFIX = re.compile(r'/opt/python/cp3\d+-cp3\d+t?')
# The two directories below that prefix the export files name, and what each stands for.
BUILDER_PYTHON_INCLUDE = re.compile(BUILDER_PREFIX.pattern + r'/include/python3\.\d+t?')
BUILDER_NUMPY_INCLUDE = re.compile(
    BUILDER_PREFIX.pattern + r'/lib/python3\.\d+t?/site-packages/numpy/_core/include')


class ExportPathError(RuntimeError):
    """An export file names a directory of the wheel builder that has no counterpart here."""


def include_dirs() -> tuple[Path, Path]:
    """Python's and numpy's include directories for this interpreter, checked to hold headers."""
    import numpy

    python_include = Path(sysconfig.get_paths()['include'])
    numpy_include = Path(numpy.get_include())
    if not (python_include / 'Python.h').is_file():
        raise ExportPathError(
            f'{sys.executable} has no Python.h in {python_include}: building ROS interface '
            'packages needs the Python development headers (Debian: python3.11-dev)')
    if not (numpy_include / 'numpy' / 'arrayobject.h').is_file():
        raise ExportPathError(f'numpy has no headers in {numpy_include}')
    return python_include, numpy_include


def rewrite(text: str, python_include: Path, numpy_include: Path) -> str:
    """``text`` with the builder's include directories replaced by this environment's."""
    text = BUILDER_NUMPY_INCLUDE.sub(lambda _: str(numpy_include), text)
    return BUILDER_PYTHON_INCLUDE.sub(lambda _: str(python_include), text)


def export_files(prefix: Path) -> list[Path]:
    """The CMake package files under ``prefix``: ``share/<pkg>/cmake``, ``lib/cmake``."""
    return sorted([*prefix.glob('share/*/cmake/*.cmake'), *prefix.glob('lib/cmake/**/*.cmake')])


def fix(prefix: Path) -> list[Path]:
    """Rewrite every export file under ``prefix`` that names the builder's paths; those changed."""
    python_include, numpy_include = include_dirs()
    changed = []
    for path in export_files(prefix):
        text = path.read_text()
        if not BUILDER_PREFIX.search(text):
            continue
        fixed = rewrite(text, python_include, numpy_include)
        left = BUILDER_PREFIX.search(fixed)
        if left:
            line = fixed[:left.start()].count('\n') + 1
            raise ExportPathError(f'{path}:{line} names {left.group(0)}, a directory of the '
                                  'wheel builder that this script does not know how to map')
        path.write_text(fixed)
        changed.append(path)
    return changed


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    try:
        changed = fix(Path(argv[1]))
    except ExportPathError as error:
        print(f'fix_cmake_exports: {error}', file=sys.stderr)
        return 1
    if changed:
        print(f'fix_cmake_exports: {len(changed)} CMake export files now name the Python and '
              f'numpy include directories of {sys.prefix}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
