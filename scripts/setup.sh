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
  echo "[setup] installing pinned requirements (first run takes about 40 s)"
  # uv installs the same pins as pip (checked: the same 170 distributions and versions)
  # in about 40 s where pip takes 60-90 s: its downloads run in parallel and its
  # resolver is compiled. --compile-bytecode as pip does: env.sh sets
  # PYTHONDONTWRITEBYTECODE, so a venv without .pyc files compiles numpy, scipy and
  # rclpy from source in every process it starts. SEA_VSIC_INSTALLER=pip installs with
  # pip instead (a machine that reaches only a pip mirror configured in pip.conf, which
  # uv does not read).
  if [ "${SEA_VSIC_INSTALLER:-uv}" = pip ]; then
    install=("$SEA_VSIC_VENV/bin/python" -m pip install -q --disable-pip-version-check)
  else
    "$SEA_VSIC_VENV/bin/python" -m pip install -q --disable-pip-version-check 'uv==0.13.15'
    install=("$SEA_VSIC_VENV/bin/python" -m uv pip install -q --compile-bytecode
             --python "$SEA_VSIC_VENV/bin/python")
  fi
  "${install[@]}" 'setuptools==79.0.1' 'wheel==0.48.0' -r requirements.txt -c constraints.txt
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
