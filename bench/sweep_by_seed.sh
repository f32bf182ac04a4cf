#!/usr/bin/env bash
# Run a sweep preset from a worktree pinned at one commit, one (seed, task) at a time, and after
# each one archive the results into this checkout and commit them, naming the commit they ran at.
# A stopped run is resumed by running it again: what the archive holds is skipped.
#
#   git worktree add ../sweep-SHA SHA && (cd ../sweep-SHA && python3.11 -m venv .venv &&
#       .venv/bin/pip install -q torch==2.13.0 -e .)
#   bench/sweep_by_seed.sh ../sweep-SHA table2 "0 1 2" [TASKS]
#
# SWEEP_DIR (default ../sweeps/run) holds the sessions; AIA_CACHE_DIR defaults to SWEEP_DIR/cache;
# WORKERS defaults to 2. The archive is docs/results/archive of this checkout (or of CHECKOUT).
set -u
if [ $# -lt 3 ]; then
  echo "usage: $0 WORKTREE PRESET SEEDS [TASKS]  (e.g. $0 ../sweep-902c82c table2 \"0 1 2\")" >&2
  exit 2
fi
MAIN=${CHECKOUT:-$(cd "$(dirname "$0")/.." && pwd)}  # CHECKOUT: for a copy of this script run elsewhere
WT=$(cd "$1" && pwd) || { echo "$0: no worktree at $1" >&2; exit 2; }
PRESET=$2
SEEDS=$3
TASKS=${4:-"push_button pick_and_lift put_rubbish_in_bin close_microwave unplug_charger take_lid_off_saucepan"}
[ -x "$WT/.venv/bin/aia" ] || { echo "$0: $WT has no .venv with aia installed (see the usage above)" >&2; exit 2; }
ARCHIVER=$MAIN/.venv/bin/aia
[ -x "$ARCHIVER" ] || { echo "$0: this checkout has no .venv: run \`make .venv/.installed\` first" >&2; exit 2; }
if [ -n "$(git -C "$WT" status --porcelain --untracked-files=no)" ]; then
  echo "$0: $WT has uncommitted changes: a sweep runs only committed code" >&2
  exit 2
fi
SHA=$(git -C "$WT" rev-parse --short HEAD)
DIR=${SWEEP_DIR:-$MAIN/../sweeps/run}
ARCHIVE=$MAIN/docs/results/archive
LOG=$DIR/by_seed.log
export AIA_CACHE_DIR=${AIA_CACHE_DIR:-$DIR/cache}
mkdir -p "$DIR" "$ARCHIVE"
cp -r "$ARCHIVE"/. "$DIR"/  # what earlier runs finished is skipped
for S in $SEEDS; do
  for T in $TASKS; do
    echo "$(date -u +%FT%TZ) $PRESET $T seed $S: start at $SHA" >> "$LOG"
    (cd "$WT" && .venv/bin/aia bench sweep "$PRESET" --dir "$DIR" --workers "${WORKERS:-2}" --seeds "$S" --tasks "$T") \
      >> "$DIR/sweep.out" 2>&1
    rc=$?
    echo "$(date -u +%FT%TZ) $PRESET $T seed $S: exit $rc" >> "$LOG"
    [ $rc -eq 0 ] || exit $rc
    # This checkout's archiver (it keeps the journals that `aia bench cost` reads); the results
    # it copies are the worktree's.
    "$ARCHIVER" bench archive "$DIR" --out "$ARCHIVE" >> "$DIR/sweep.out" 2>&1 || exit 1
    for try in 1 2 3 4 5 6; do  # another commit in this checkout may hold the index for a moment
      (cd "$MAIN" && git add docs/results/archive) >> "$LOG" 2>&1 || { sleep 10; continue; }
      (cd "$MAIN" && git diff --cached --quiet -- docs/results/archive) && break  # nothing new
      (cd "$MAIN" && git commit -q -m "results: $PRESET, $T seed $S, at $SHA" -- docs/results/archive) \
        >> "$LOG" 2>&1 && break
      sleep 10
    done
  done
done
echo "$(date -u +%FT%TZ) $PRESET seeds $SEEDS: done" >> "$LOG"
