#!/usr/bin/env bash
# Stop a run of bench/sweep_by_seed.sh and commit what it has not finished, so that a run on a
# fresh disk resumes it: the unfinished cells and bases as docs/results/unfinished.tar.gz
# (`aia bench pack`; a base's pre-training resumes from its last checkpoint, minutes old).
#
#   bench/stop_sweep.sh ../sweep-SHA
#
# SWEEP_DIR and CHECKOUT as for bench/sweep_by_seed.sh. The runner must have been started in a
# session of its own (`setsid`), as its usage shows: the whole group is stopped.
set -u
if [ $# -ne 1 ]; then
  echo "usage: $0 WORKTREE  (the worktree the sweep runs from, e.g. $0 ../sweep-902c82c)" >&2
  exit 2
fi
MAIN=${CHECKOUT:-$(cd "$(dirname "$0")/.." && pwd)}
SHA=$(git -C "$1" rev-parse --short HEAD) || { echo "$0: no worktree at $1" >&2; exit 2; }
DIR=${SWEEP_DIR:-$MAIN/../sweeps/run}
PACK=$MAIN/docs/results/unfinished.tar.gz
PID=$(cat "$DIR/runner.pid" 2>/dev/null) || { echo "$0: $DIR has no runner.pid: no run to stop there" >&2; exit 2; }
if kill -0 "$PID" 2>/dev/null; then
  kill -TERM -- "-$PID" 2>/dev/null || kill -TERM "$PID"
  for _ in $(seq 60); do kill -0 -- "-$PID" 2>/dev/null || break; sleep 1; done
  kill -KILL -- "-$PID" 2>/dev/null
fi
echo "$(date -u +%FT%TZ) stopped by $0" >> "$DIR/by_seed.log"
"$MAIN/.venv/bin/aia" bench pack "$DIR" --out "$PACK" --commit "$SHA" || exit 1
cd "$MAIN" && git add -- "$PACK" &&
  git commit -q -m "results: the unfinished cells and bases of the sweep at $SHA, packed to resume on a fresh disk" -- "$PACK" &&
  git log --oneline -1
