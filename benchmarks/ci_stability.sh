#!/usr/bin/env bash
# N consecutive fresh-clone CI runs (`CI=true bash .ci/run` in a new clone of a branch,
# with ../shared beside it and no venv), each with one CPU hog running beside it the
# whole time: the proof that the suite does not flake on a busy 2-core machine.
#
#   bash benchmarks/ci_stability.sh [N=5] [REPO=.] [BRANCH=main]
#   HOG=0 bash benchmarks/ci_stability.sh ...     the same on a quiet machine
#
# Prints one line per run (exit code, wall seconds, pytest's summary) and writes each
# run's whole output to /tmp/ci_stability/run<i>.log. The hog is a busy Python loop at
# normal priority (what another user's job is); it is stopped on every exit path.
set -uo pipefail
N="${1:-5}"
REPO="$(cd "${2:-.}" && pwd)"
BRANCH="${3:-main}"
WORK=/tmp/ci_stability
SHARED="$(cd "$REPO/.." && pwd)/shared"
mkdir -p "$WORK"
if [ "${HOG:-1}" = 1 ]; then
  python3 -c 'while True: pass' &
  HOG=$!
  trap 'kill $HOG 2>/dev/null' EXIT
  echo "hog pid $HOG; $N runs of .ci/run on fresh clones of $REPO ($BRANCH)"
else
  echo "no hog (HOG=0); $N runs of .ci/run on fresh clones of $REPO ($BRANCH)"
fi
fails=0
for i in $(seq 1 "$N"); do
  dir="$WORK/clone$i"
  rm -rf "$WORK/clone$i" "$WORK/shared"
  ln -s "$SHARED" "$WORK/shared"
  git clone -q --branch "$BRANCH" "$REPO" "$dir"
  start=$(date +%s)
  (cd "$dir" && env -u SEA_VSIC_VENV -u VIRTUAL_ENV CI=true bash .ci/run) > "$WORK/run$i.log" 2>&1 < /dev/null
  rc=$?
  secs=$(( $(date +%s) - start ))
  summary=$(grep -E '(passed|failed|error)' "$WORK/run$i.log" | tail -1)
  echo "run $i: exit $rc, ${secs} s, load $(cut -d' ' -f1-3 /proc/loadavg): $summary"
  [ "$rc" = 0 ] || fails=$((fails + 1))
done
echo "$fails of $N runs failed"
exit "$fails"
