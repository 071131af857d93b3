#!/usr/bin/env bash
# One-command install: virtual environment with pinned ROS 2 Jazzy wheels and the
# scientific stack, then a colcon build of the workspace.
# Re-running is safe and fast: pip runs only when requirements.txt changed.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
# shellcheck source=../env.sh
source "$ROOT/env.sh"

PYTHON="${PYTHON:-python3}"
if [ ! -x "$SEA_VSIC_VENV/bin/python" ]; then
  echo "[setup] creating virtual environment $SEA_VSIC_VENV"
  "$PYTHON" -m venv "$SEA_VSIC_VENV"
fi
source "$ROOT/env.sh"   # again, now that the venv exists

stamp="$SEA_VSIC_VENV/.requirements.sha256"
want="$(cat requirements.txt constraints.txt | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "[setup] installing pinned requirements (first run takes about a minute)"
  "$SEA_VSIC_VENV/bin/python" -m pip install -q --disable-pip-version-check 'setuptools==79.0.1' 'wheel==0.48.0'
  "$SEA_VSIC_VENV/bin/python" -m pip install -q --disable-pip-version-check -r requirements.txt -c constraints.txt
  echo "$want" > "$stamp"
else
  echo "[setup] requirements up to date"
fi

echo "[setup] colcon build"
mkdir -p "$ROOT/log"
if ! "$SEA_VSIC_VENV/bin/colcon" --log-base "$ROOT/log" build --symlink-install \
    --base-paths src --build-base "$ROOT/build" --install-base "$ROOT/install" \
    --event-handlers console_direct- console_cohesion- status- terminal_title- desktop_notification- \
    > "$ROOT/log/colcon_build.out" 2>&1; then
  cat "$ROOT/log/colcon_build.out" >&2
  echo "[setup] colcon build failed (full log: log/latest_build)" >&2
  exit 1
fi
tail -n 3 "$ROOT/log/colcon_build.out"
echo "[setup] done. Use it with:  source env.sh"
