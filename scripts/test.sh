#!/usr/bin/env bash
# The test command: builds if needed, then runs the tests. Exits non-zero on any failure;
# pytest prints its summary line last.
#
#   scripts/test.sh                 every test (CI runs exactly this), in two phases:
#                                     1. every test not marked realtime/root, on 2 xdist workers
#                                     2. the realtime and root tests, one at a time, alone
#   scripts/test.sh --fast          the edit loop: every ROS-free test + one bring-up smoke test
#   scripts/test.sh ARGS...         pytest ARGS in one run (e.g. test/test_composed.py -k lockstep -x)
#
# Workers: SEA_VSIC_TEST_WORKERS (default 2, one per core of the 2-core class this suite is
# sized for; 0 runs in one process; -s among the arguments implies 0). Phase 2 exists
# because a real-time suite shares the machine with nothing of the suite's own: on 2 cores
# a second worker's processes (its DDS threads, its probe, its CPU-bound analysis) delay
# the real-time suite's own non-real-time parts (docs: README "Tests").
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash "$ROOT/scripts/setup.sh"
# shellcheck source=../env.sh
source "$ROOT/env.sh"
workers="${SEA_VSIC_TEST_WORKERS:-2}"
for arg in "$@"; do     # xdist workers cannot show a test's output: -s runs in one process
  case "$arg" in -s|--capture=no) workers=0 ;; esac
done
xdist=()
if [ "$workers" != 0 ]; then
  xdist=(-n "$workers" --dist loadgroup)
fi
if [ "${1:-}" = "--fast" ]; then
  shift
  exec python -m pytest "${xdist[@]}" -m "(not ros and not root and not slow) or smoke" "$@"
fi
if [ "$#" -gt 0 ]; then
  exec python -m pytest "${xdist[@]}" "$@"
fi
# The real ros2 CLI of the CLI tests (test/test_ros2cli.py's ros2_bin fixture: PATH
# first, else built from ../shared into .ros2cli/, ~20 s): built now, beside phase 1's
# collection, under the fixture's own lock, so that the first test that needs it does
# not wait for the whole build while the other worker has nothing else to do.
cli_build="${SEA_VSIC_SHARED:-$ROOT/../shared}/tools/ros2cli/build.sh"
cli_job=
if ! command -v ros2 > /dev/null && [ -f "$cli_build" ] && [ ! -x "$ROOT/.ros2cli/bin/ros2" ]; then
  flock "$ROOT/.ros2cli.lock" bash "$cli_build" "$SEA_VSIC_VENV" "$ROOT/.ros2cli" \
    > "$ROOT/log/ros2cli_build.out" 2>&1 &
  cli_job=$!
fi
status=0
python -m pytest "${xdist[@]}" -m "not realtime and not root" || status=$?
[ -z "$cli_job" ] || wait "$cli_job" || true     # a failed build: the fixture said why
echo "== phase 2: the realtime and root tests, one at a time, nothing else of the suite running"
python -m pytest -m "realtime or root" || status=$?
exit "$status"
