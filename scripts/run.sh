#!/usr/bin/env bash
# The main job: set up everything (idempotent), then bring the node graph up on the simulated
# cell on the shipped defaults (see `svip main --help`). Extra arguments go to `svip main`.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bash "$here/setup.sh"
source "$here/env.sh"
cd "$SVIP_ROOT"
exec "$VENV/bin/svip" main "$@"
