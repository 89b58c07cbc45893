#!/usr/bin/env bash
# Create or update .venv/ with the pinned requirements and the project's packages.
# Skips all work when neither requirements.txt nor any package's metadata changed,
# so a second run costs well under a second.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$repo/.venv"
python="${RINS_PYTHON:-python3.11}"
command -v "$python" >/dev/null || python=python3

stamp_of_inputs() {
  # Package metadata, plus the names of the files the packages install into share/.
  (cd "$repo" && cat requirements.txt scripts/ament_prefix.py src/*/setup.py src/*/setup.cfg \
    src/*/package.xml && ls src/*/launch src/*/config src/*/resource 2>/dev/null) \
    | sha256sum | cut -d' ' -f1
}
wanted="$(stamp_of_inputs)"
stamp_file="$venv/.rins-bootstrap-stamp"
if [[ -x "$venv/bin/python" && -f "$stamp_file" && "$(cat "$stamp_file")" == "$wanted" ]]; then
  exit 0
fi

echo "rins: preparing $venv (first run or changed requirements)" >&2
[[ -x "$venv/bin/python" ]] || "$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$repo/requirements.txt"
packages=()
for pkg in "$repo"/src/*/; do packages+=(-e "$pkg"); done
# --no-build-isolation: the packages are plain setuptools projects and the venv has setuptools,
# so building them offline in the venv avoids fetching a fresh setuptools per package.
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps \
  --no-build-isolation "${packages[@]}"
# setup.cfg installs executables to lib/<package>/ (where `ros2 run` looks); the editable
# install skips data_files, so the ament index markers, package.xml, launch files and config
# are linked into share/ here: with them .venv is an ament prefix of its own
# (AMENT_PREFIX_PATH=.venv: ros2 pkg / run / launch find every rins package).
"$venv/bin/python" "$repo/scripts/ament_prefix.py" "$venv" "$repo"/src/*/
# The user-facing command also goes on the venv's PATH.
ln -sf ../lib/rins_bringup/rins "$venv/bin/rins"
echo "$wanted" > "$stamp_file"
