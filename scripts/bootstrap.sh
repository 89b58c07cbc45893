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
  (cd "$repo" && cat requirements.txt src/*/setup.py src/*/setup.cfg src/*/package.xml) \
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
# setup.cfg installs executables to lib/<package>/ (where `ros2 run` looks), which makes .venv
# an ament prefix of its own; the user-facing command also goes on the venv's PATH.
ln -sf ../lib/rins_bringup/rins "$venv/bin/rins"
echo "$wanted" > "$stamp_file"
