#!/usr/bin/env bash
# Stop a run of bench/sweep_by_seed.sh and commit what it has done, so that a run on a fresh disk
# loses nothing: the cells it finished into the archive, with the reports and the cost, and the
# unfinished cells and bases as docs/results/unfinished-SHA.tar.gz (`aia bench pack`; a base's
# pre-training resumes from its last checkpoint, minutes old), in one commit.
#
#   bench/stop_sweep.sh ../sweep-SHA
#
# SWEEP_DIR and CHECKOUT as for bench/sweep_by_seed.sh, and bench/sweep_lib.sh beside this
# script. The runner must have been started in a session of its own (`setsid`), as its usage
# shows: the whole group is stopped.
set -u
if [ $# -ne 1 ]; then
  echo "usage: $0 WORKTREE  (the worktree the sweep runs from, e.g. $0 ../sweep-902c82c)" >&2
  exit 2
fi
MAIN=${CHECKOUT:-$(cd "$(dirname "$0")/.." && pwd)}
LIB=$(dirname "$0")/sweep_lib.sh
[ -f "$LIB" ] || { echo "$0: $LIB is missing: copy bench/sweep_lib.sh beside this script" >&2; exit 2; }
SHA=$(git -C "$1" rev-parse --short HEAD) || { echo "$0: no worktree at $1" >&2; exit 2; }
DIR=${SWEEP_DIR:-$MAIN/../sweeps/run}
LOG=$DIR/by_seed.log
# shellcheck source=bench/sweep_lib.sh
. "$LIB"
PACK=$MAIN/$(pack_of "$SHA")
PID=$(cat "$DIR/runner.pid" 2>/dev/null) || { echo "$0: $DIR has no runner.pid: no run to stop there" >&2; exit 2; }
if kill -0 "$PID" 2>/dev/null; then
  kill -TERM -- "-$PID" 2>/dev/null || kill -TERM "$PID"
  for _ in $(seq 60); do kill -0 -- "-$PID" 2>/dev/null || break; sleep 1; done
  kill -KILL -- "-$PID" 2>/dev/null
fi
echo "$(date -u +%FT%TZ) stopped by $0" >> "$LOG"
archive_results || { echo "$0: archiving the finished cells failed: see $DIR/sweep.out" >&2; exit 1; }
"$ARCHIVER" bench pack "$DIR" --out "$PACK" --commit "$SHA" || exit 1
stage $RESULT_PATHS "$PACK" || { echo "$0: nothing new to commit" >&2; exit 0; }
commit_staged "results: what the sweep at $SHA finished, and its unfinished cells and bases packed to resume on a fresh disk" \
  $RESULT_PATHS "$PACK" || { echo "$0: the commit failed: see $LOG" >&2; exit 1; }
git -C "$MAIN" log --oneline -1
