#!/usr/bin/env bash
# Run sweep presets from a worktree pinned at one commit, one (seed, task) at a time, and after
# each one archive the results into this checkout, write the reports and the cost again, and
# commit them, naming the commit they ran at. Presets run in the order given, each one seed by
# seed; a stopped run is resumed by running it again: what the archive holds is skipped.
#
#   git worktree add ../sweep-SHA SHA && (cd ../sweep-SHA && python3.11 -m venv .venv &&
#       .venv/bin/pip install -q torch==2.13.0 -e .)
#   bench/sweep_by_seed.sh ../sweep-SHA "table2 table1 fig7" "0 1 2" [TASKS]
#
# TASKS defaults to each preset's own tasks, in its order. SWEEP_DIR (default ../sweeps/run) holds
# the sessions; AIA_CACHE_DIR defaults to SWEEP_DIR/cache; WORKERS defaults to 2. The archive is
# docs/results/archive of this checkout (or of CHECKOUT); the reports and sweep_cost.json go
# beside it, in docs/results.
#
# Where the disk does not outlive a working session, bench/stop_sweep.sh stops the run and
# commits its unfinished cells and bases as docs/results/unfinished.tar.gz (`aia bench pack`);
# a run into a SWEEP_DIR with no sessions unpacks it first, and the first commit of new results
# removes it (pairs run in order: the pair it carried is then done; a pair found done keeps it).
set -u
if [ $# -lt 3 ]; then
  echo "usage: $0 WORKTREE PRESETS SEEDS [TASKS]  (e.g. $0 ../sweep-902c82c \"table2 table1\" \"0 1 2\")" >&2
  exit 2
fi
MAIN=${CHECKOUT:-$(cd "$(dirname "$0")/.." && pwd)}  # CHECKOUT: for a copy of this script run elsewhere
WT=$(cd "$1" && pwd) || { echo "$0: no worktree at $1" >&2; exit 2; }
PRESETS=$2
SEEDS=$3
[ -x "$WT/.venv/bin/aia" ] || { echo "$0: $WT has no .venv with aia installed (see the usage above)" >&2; exit 2; }
ARCHIVER=$MAIN/.venv/bin/aia
[ -x "$ARCHIVER" ] || { echo "$0: this checkout has no .venv: run \`make .venv/.installed\` first" >&2; exit 2; }
if [ -n "$(git -C "$WT" status --porcelain --untracked-files=no)" ]; then
  echo "$0: $WT has uncommitted changes: a sweep runs only committed code" >&2
  exit 2
fi
preset_tasks() {  # the preset's tasks as the pinned code reads them (run there: -c imports from .)
  cd "$WT" && .venv/bin/python -c 'import sys
from aia_engine.bench.sweep.config import load_sweep
try:
    print(" ".join(dict.fromkeys(c.task for c in load_sweep(sys.argv[1]).cells)))
except Exception as error:
    sys.exit(f"{error}")' "$1"
}
for P in $PRESETS; do  # every preset is checked before the hours start
  (preset_tasks "$P" > /dev/null) || { echo "$0: $WT cannot run preset $P" >&2; exit 2; }
done
SHA=$(git -C "$WT" rev-parse --short HEAD)
DIR=${SWEEP_DIR:-$MAIN/../sweeps/run}
RESULTS=$MAIN/docs/results
ARCHIVE=$RESULTS/archive
LOG=$DIR/by_seed.log
export AIA_CACHE_DIR=${AIA_CACHE_DIR:-$DIR/cache}
PACK=$RESULTS/unfinished.tar.gz
mkdir -p "$DIR" "$ARCHIVE"
echo $$ > "$DIR/runner.pid"  # for bench/stop_sweep.sh
cp -r "$ARCHIVE"/. "$DIR"/  # what earlier runs finished is skipped
if [ -f "$PACK" ] && [ -z "$(find "$DIR/cells" "$DIR/shared" -name session -type d 2>/dev/null | head -1)" ]; then
  "$ARCHIVER" bench unpack "$PACK" --dir "$DIR" --commit "$SHA" >> "$LOG" 2>&1 || { tail -1 "$LOG" >&2; exit 1; }
fi
for PRESET in $PRESETS; do
  TASKS=${4:-$(preset_tasks "$PRESET")} || exit 2
  for S in $SEEDS; do
    for T in $TASKS; do
      echo "$(date -u +%FT%TZ) $PRESET $T seed $S: start at $SHA" >> "$LOG"
      (cd "$WT" && .venv/bin/aia bench sweep "$PRESET" --dir "$DIR" --workers "${WORKERS:-2}" --seeds "$S" --tasks "$T") \
        >> "$DIR/sweep.out" 2>&1
      rc=$?
      echo "$(date -u +%FT%TZ) $PRESET $T seed $S: exit $rc" >> "$LOG"
      [ $rc -eq 0 ] || exit $rc
      # This checkout's archiver, reporter and cost (the archive keeps the journals that
      # `aia bench cost` reads); the results they read are the worktree's, and each newly
      # archived one names the worktree's commit, which the reports print.
      "$ARCHIVER" bench archive "$DIR" --out "$ARCHIVE" --commit "$SHA" >> "$DIR/sweep.out" 2>&1 || exit 1
      "$ARCHIVER" bench report "$ARCHIVE" --out "$RESULTS" > "$DIR/report.out" 2>&1 || { cat "$DIR/report.out" >> "$DIR/sweep.out"; exit 1; }
      REPORTS=$(sed -n 's/^wrote //p' "$DIR/report.out")
      "$ARCHIVER" bench cost "$ARCHIVE" --json "$RESULTS/sweep_cost.json" >> "$DIR/sweep.out" 2>&1 || exit 1
      PATHS="$ARCHIVE $RESULTS/sweep_cost.json $REPORTS"
      for try in 1 2 3 4 5 6; do  # another commit in this checkout may hold the index for a moment
        (cd "$MAIN" && git add -- $PATHS) >> "$LOG" 2>&1 || { sleep 10; continue; }
        # Nothing new: a pair an earlier run finished. A pack stays for the pair it carries.
        (cd "$MAIN" && git diff --cached --quiet -- $PATHS) && break
        COMMIT=$PATHS
        if git -C "$MAIN" cat-file -e HEAD:docs/results/unfinished.tar.gz 2> /dev/null; then
          # New results: the pack's pair has landed (pairs run in order, and its pair was the
          # one in progress), so the pack goes in the same commit.
          (cd "$MAIN" && git rm -q --cached --ignore-unmatch -- "$PACK") >> "$LOG" 2>&1 || { sleep 10; continue; }
          rm -f "$PACK"
          COMMIT="$PATHS $PACK"
        fi
        (cd "$MAIN" && git commit -q -m "results: $PRESET, $T seed $S, at $SHA, with the reports" -- $COMMIT) \
          >> "$LOG" 2>&1 && break
        sleep 10
      done
    done
  done
  echo "$(date -u +%FT%TZ) $PRESET seeds $SEEDS: done" >> "$LOG"
done
