#!/usr/bin/env bash
# The test command: builds if needed, then runs every test in the repo.
# Exits non-zero on any failure; pytest prints its summary line last.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash "$ROOT/scripts/setup.sh"
# shellcheck source=../env.sh
source "$ROOT/env.sh"
exec python -m pytest "$@"
