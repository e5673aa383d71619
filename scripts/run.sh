#!/usr/bin/env bash
# The main job: set up everything (idempotent), then bring the node graph up on the simulated
# cell on the shipped defaults (see `scripts/run.sh --help`). Extra arguments go to the main job.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bash "$here/setup.sh"
source "$here/env.sh"
cd "$SVIP_ROOT"
exec "$VENV/bin/python" -m svip_planner.main_job "$@"
