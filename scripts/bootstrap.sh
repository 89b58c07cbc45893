#!/usr/bin/env bash
# Create or update .venv/ with the pinned requirements and the project's packages, and build
# the interface packages of interfaces/ (tf2_msgs, which no wheel ships) into it.
# Skips all work when neither the requirements, any package's metadata nor the interface
# sources changed, so a second run costs well under a second.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$repo/.venv"
python="${RINS_PYTHON:-python3.11}"
command -v "$python" >/dev/null || python=python3

stamp_of_interfaces() {
  # The interface build depends on every wheel it builds against, its tools and its sources.
  (cd "$repo" && cat requirements.txt requirements-interfaces.txt \
    && find interfaces -type f ! -name '*.pyc' -print0 | LC_ALL=C sort -z | xargs -0 sha256sum) \
    | sha256sum | cut -d' ' -f1
}
stamp_of_inputs() {
  # Package metadata, plus the names of the files the packages install into share/.
  (cd "$repo" && cat requirements.txt scripts/ament_prefix.py src/*/setup.py src/*/setup.cfg \
    src/*/package.xml && ls src/*/launch src/*/config src/*/resource 2>/dev/null \
    && stamp_of_interfaces) | sha256sum | cut -d' ' -f1
}
wanted="$(stamp_of_inputs)"
stamp_file="$venv/.rins-bootstrap-stamp"
if [[ -x "$venv/bin/python" && -f "$stamp_file" && "$(cat "$stamp_file")" == "$wanted" ]]; then
  exit 0
fi

echo "rins: preparing $venv (first run or changed requirements)" >&2
[[ -x "$venv/bin/python" ]] || "$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$repo/requirements.txt" \
  -r "$repo/requirements-interfaces.txt"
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

# The message wheels' CMake exports name the wheel builder's Python and numpy headers; after
# every install (a reinstalled wheel brings them back) they are pointed at this venv's.
"$venv/bin/python" "$repo/interfaces/fix_cmake_exports.py" "$venv"
interfaces_wanted="$(stamp_of_interfaces)"
interfaces_stamp="$venv/.rins-interfaces-stamp"
if [[ ! -f "$interfaces_stamp" || "$(cat "$interfaces_stamp")" != "$interfaces_wanted" ]]; then
  for tool in cmake make cc c++; do
    if ! command -v "$tool" >/dev/null; then
      echo "rins: building interfaces/ needs $tool (cmake, make and a C and C++ compiler;" \
        "Debian: apt-get install cmake build-essential)" >&2
      exit 1
    fi
  done
  echo "rins: building interfaces/ (tf2_msgs) into $venv with colcon (about a minute)" >&2
  work="$venv/build/interfaces"
  # A rebuild starts clean: what the last build installed goes (a removed message leaves no
  # module behind), then its build tree.
  for manifest in "$work"/build/*/install_manifest.txt; do
    [[ -f "$manifest" ]] || continue
    while IFS= read -r file; do
      [[ "$file" == "$venv"/* ]] && rm -f -- "$file"
    done < "$manifest"
  done
  rm -rf "$work"
  mkdir -p "$work"
  # Only the venv: a sourced ROS install (its AMENT_PREFIX_PATH, CMAKE_PREFIX_PATH, PYTHONPATH,
  # LD_LIBRARY_PATH) or the user's colcon defaults must not leak into what goes into .venv.
  # ros_wheels_bootstrapper's guard is unset so the venv's python sets its own library path.
  # CMake takes python from Python3_EXECUTABLE, else it could find another interpreter.
  if ! env -u PYTHONPATH -u LD_LIBRARY_PATH -u COLCON_PREFIX_PATH -u COLCON_DEFAULTS_FILE \
      -u _ROS_WHEELS_BOOTSTRAP_COMPLETE AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv" \
      COLCON_HOME="$work/colcon-home" COLCON_LOG_PATH="$work/log" \
      "$venv/bin/colcon" build --base-paths "$repo/interfaces" --build-base "$work/build" \
      --install-base "$venv" --merge-install --event-handlers console_direct- status- \
      desktop_notification- terminal_title- \
      --cmake-args -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
      "-DPython3_EXECUTABLE=$venv/bin/python" >"$work/colcon.out" 2>&1; then
    tail -n 60 "$work/colcon.out" >&2
    echo "rins: building interfaces/ failed; the whole log is in $work/log" >&2
    exit 1
  fi
  echo "$interfaces_wanted" > "$interfaces_stamp"
fi
echo "$wanted" > "$stamp_file"
