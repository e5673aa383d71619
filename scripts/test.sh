#!/usr/bin/env bash
# The test command: set up everything (idempotent), then run the whole suite.
# Extra arguments go to pytest (e.g. `bash scripts/test.sh -k launch`).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bash "$here/setup.sh"
source "$here/env.sh"
cd "$SVIP_ROOT"
# test/conftest.py puts each test module on a free ROS domain of this host (no participant
# there, none another run holds: svip.launch.domains), so parallel runs never cross-talk
export ROS_LOG_DIR="$SVIP_ROOT/log/test-ros"
# One process unless SVIP_TEST_WORKERS=N: N pytest-xdist workers, whole modules each
# (--dist loadfile: a module's graph and fixtures are started once). Not the default: two
# runs on 2 cores at load 7-19 failed on time limits (planning's 60 s, pytest-timeout's 300 s,
# Ray's start) that a serial run on the idle machine met; not yet measured on an idle one.
# The slowest tests are listed at the end: the suite must stay well inside CI's budget.
workers="${SVIP_TEST_WORKERS:-0}"
parallel=()
[ "$workers" != 0 ] && parallel=(-n "$workers" --dist loadfile)
exec "$VENV/bin/python" -m pytest -ra --durations=15 "${parallel[@]}" "$@"
