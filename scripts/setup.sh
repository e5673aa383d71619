#!/usr/bin/env bash
# Idempotent set-up: apt packages, the venv at .venv/, pinned Python dependencies, the gym-aloha
# assets, the CMake path fix for the ROS wheels, the project packages, svip_msgs and the
# Interbotix driver's command messages (interbotix_xs_msgs, where not installed).
# Each step keeps a stamp (a hash of its inputs) in .venv/.svip-stamps and is skipped when its
# inputs are unchanged, so a second run takes seconds.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
cd "$SVIP_ROOT"

STAMPS="$VENV/.svip-stamps"
# chromium: the browser the console's test drives headless (Playwright's own browser download is
# not used); iproute2: `ip netns`, the hosts of test_graph_hosts and `svip bench cloud-latency`
APT_PACKAGES=(libusb-1.0-0 libegl1 libgl1 libgles2 chromium iproute2)
GYM_ALOHA="gym-aloha==0.1.5"
ROS_PY_PACKAGES=(svip_sim_bridge svip_perception svip_policy svip_planner svip_real_cell svip_standin)

say() { printf '[setup] %s\n' "$*"; }
hash_of() { cat "$@" 2>/dev/null | sha256sum | cut -c1-16; }
stamp_ok() { [ -f "$STAMPS/$1" ] && [ "$(cat "$STAMPS/$1")" = "$2" ]; }
stamp_set() { mkdir -p "$STAMPS"; echo "$2" >"$STAMPS/$1"; }

apt_step() {
  local missing=()
  for p in "${APT_PACKAGES[@]}"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  say "apt: installing ${missing[*]}"
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
}

venv_step() {
  if [ ! -x "$VENV/bin/python" ]; then
    say "creating venv at .venv/"
    python3 -m venv "$VENV"
  fi
}

pip_step() {
  local h
  h=$(hash_of requirements.txt)
  stamp_ok requirements "$h" && return 0
  say "pip: installing pinned dependencies (first run: a few minutes; log: build/pip-install.log)"
  {
    "$VENV/bin/python" -m pip install --disable-pip-version-check -r requirements.txt \
      && "$VENV/bin/python" -m pip install --disable-pip-version-check --no-deps "$GYM_ALOHA"
  } >"$SVIP_ROOT/build/pip-install.log" 2>&1 \
    || { tail -40 "$SVIP_ROOT/build/pip-install.log"; say "pip install failed"; exit 1; }
  rm -f "$STAMPS/cmake-fix" "$STAMPS/msgs" "$STAMPS/interbotix-msgs"
  stamp_set requirements "$h"
}

# The ROS message wheels export CMake targets that name the wheel build host's Python and numpy
# include folders; point them at this interpreter's.
cmake_fix_step() {
  stamp_ok cmake-fix "$(hash_of requirements.txt)" && return 0
  say "fixing include paths in the ROS wheels' CMake files"
  "$VENV/bin/python" - <<'PY'
import pathlib, re, sys, sysconfig
import numpy
venv = pathlib.Path(sys.prefix)
py_inc = sysconfig.get_paths()["include"]
np_inc = numpy.get_include()
pat_py = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
pat_np = re.compile(r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/_core/include")
n = 0
for f in (venv / "share").rglob("*.cmake"):
    text = f.read_text()
    new = pat_py.sub(py_inc, pat_np.sub(np_inc, text))
    if new != text:
        f.write_text(new)
        n += 1
print(f"[setup] rewrote {n} CMake files")
PY
  stamp_set cmake-fix "$(hash_of requirements.txt)"
}

project_step() {
  local files=(pyproject.toml)
  for p in "${ROS_PY_PACKAGES[@]}"; do files+=("$p/pyproject.toml"); done
  local h
  h=$(hash_of "${files[@]}")
  stamp_ok project "$h" && return 0
  say "pip: installing the project packages (editable)"
  local args=(-e .)
  for p in "${ROS_PY_PACKAGES[@]}"; do args+=(-e "$p"); done
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation \
    "${args[@]}" >"$SVIP_ROOT/build/pip-project.log" 2>&1 \
    || { tail -30 "$SVIP_ROOT/build/pip-project.log"; say "installing the project failed"; exit 1; }
  stamp_set project "$h"
}

# One rosidl message package into the venv: $1 the folder, $2 a Python import that proves it.
build_msgs() {
  local pkg="$1" probe="$2"
  say "building $pkg into the venv"
  local build="$SVIP_ROOT/build/$pkg" log="$SVIP_ROOT/build/$pkg.log"
  rm -rf "$build"
  CMAKE_PREFIX_PATH="$VENV" cmake -S "$pkg" -B "$build" -G Ninja \
    -DCMAKE_INSTALL_PREFIX="$VENV" -DPython3_EXECUTABLE="$VENV/bin/python" \
    -DBUILD_TESTING=OFF >"$log" 2>&1 \
    && cmake --build "$build" >>"$log" 2>&1 \
    && cmake --install "$build" >>"$log" 2>&1 \
    || { tail -40 "$log"; say "$pkg build failed (log: build/$pkg.log)"; exit 1; }
  "$VENV/bin/python" -c "$probe" || { say "$pkg built but does not import"; exit 1; }
}

msgs_step() {
  local h
  h=$(find svip_msgs -type f | sort | xargs cat | sha256sum | cut -c1-16)
  if ! stamp_ok msgs "$h"; then
    build_msgs svip_msgs "from svip_msgs.msg import SceneGraph"
    stamp_set msgs "$h"
  fi
  # The Interbotix driver's two command messages (the real cell's adapter): ours only where
  # Interbotix's own interbotix_xs_msgs is not installed.
  h=$(find interbotix_xs_msgs -type f | sort | xargs cat | sha256sum | cut -c1-16)
  stamp_ok interbotix-msgs "$h" && return 0
  if "$VENV/bin/python" -c "import sys, interbotix_xs_msgs as m; sys.exit(m.__file__.startswith(sys.prefix))" \
    >/dev/null 2>&1; then
    say "interbotix_xs_msgs is installed outside the venv: not building ours"
    return 0
  fi
  build_msgs interbotix_xs_msgs "from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand"
  stamp_set interbotix-msgs "$h"
}

mkdir -p "$SVIP_ROOT/build" "$ROS_LOG_DIR"
apt_step
venv_step
pip_step
cmake_fix_step
project_step
msgs_step
say "ready"
