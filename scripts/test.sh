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
# the slowest tests are listed at the end: the suite must stay well inside CI's budget
exec "$VENV/bin/python" -m pytest -ra --durations=15 "$@"
