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
# Two pytest-xdist workers, whole modules each (--dist loadfile: a module's graph and fixtures
# are started once): the suite is mostly waiting on graphs and simulated time, so two workers
# on 2 cores take 14-20 minutes of tests (clean clones, load 2-8) where one process took
# 24 minutes with set-up on CI (docs/decisions.md, "The suite on two workers").
# SVIP_TEST_WORKERS=N for N workers; 0 or 1 for one process (as before).
# The slowest tests are listed at the end: the suite must stay well inside CI's budget.
workers="${SVIP_TEST_WORKERS:-2}"
case "$workers" in
  '' | *[!0-9]*) echo "SVIP_TEST_WORKERS must be a whole number, got '$workers'" >&2; exit 2 ;;
esac
parallel=()
[ "$workers" -gt 1 ] && parallel=(-n "$workers" --dist loadfile)
exec "$VENV/bin/python" -m pytest -ra --durations=15 "${parallel[@]}" "$@"
