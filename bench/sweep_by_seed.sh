#!/usr/bin/env bash
# Run sweep presets from a worktree pinned at one commit, one (seed, task) at a time, and after
# each one archive the results into this checkout, write the reports and the cost again, and
# commit them, naming the commit they ran at. Presets run in the order given, each one seed by
# seed; a stopped run is resumed by running it again: what the archive holds is skipped.
#
#   git worktree add ../sweep-SHA SHA && (cd ../sweep-SHA && python3.11 -m venv .venv &&
#       .venv/bin/pip install -q torch==2.13.0 -e .)
#   bench/sweep_by_seed.sh ../sweep-SHA "table2 table1 fig7@seed" "0 1 2" [TASKS]
#
# A preset written PRESET@seed runs all its tasks of a seed at once and commits once per seed: for
# presets whose cells per (task, seed) are odd in number (fig7: three new cells each), so that no
# worker waits for the other's last cell. TASKS defaults to each preset's own tasks, in its order.
# SWEEP_DIR (default ../sweeps/run) holds the sessions; AIA_CACHE_DIR defaults to
# SWEEP_DIR/cache; WORKERS defaults to 2. The archive is docs/results/archive of this checkout (or
# of CHECKOUT); the reports and sweep_cost.json go beside it, in docs/results. A copy of this
# script run from elsewhere needs bench/sweep_lib.sh beside it.
#
# Where the disk does not outlive a working session, bench/stop_sweep.sh stops the run and
# commits what it finished and, as docs/results/unfinished-SHA.tar.gz, what it has not (`aia
# bench pack`); a run into a SWEEP_DIR with no sessions unpacks its own commit's pack first, and
# the first commit of new results removes it (units run in order: the unit it carried is then
# done; a unit found done keeps it). A pack of another commit's sweep is left alone.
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
LIB=$(dirname "$0")/sweep_lib.sh
[ -f "$LIB" ] || { echo "$0: $LIB is missing: copy bench/sweep_lib.sh beside this script" >&2; exit 2; }
# shellcheck source=bench/sweep_lib.sh
. "$LIB"  # RESULTS, ARCHIVE, ARCHIVER of this checkout, pack_of; its functions need DIR, SHA, LOG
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
  case ${P#*@} in "$P"|seed) ;; *) echo "$0: $P: the only unit after @ is 'seed' (e.g. fig7@seed)" >&2; exit 2;; esac
  (preset_tasks "${P%@seed}" > /dev/null) || { echo "$0: $WT cannot run preset ${P%@seed}" >&2; exit 2; }
done
SHA=$(git -C "$WT" rev-parse --short HEAD)
PACKED=$(pack_of "$SHA")  # relative to the checkout, as git names it
PACK=$MAIN/$PACKED
DIR=${SWEEP_DIR:-$MAIN/../sweeps/run}
LOG=$DIR/by_seed.log
export AIA_CACHE_DIR=${AIA_CACHE_DIR:-$DIR/cache}
mkdir -p "$DIR" "$ARCHIVE"
echo $$ > "$DIR/runner.pid"  # for bench/stop_sweep.sh
cp -r "$ARCHIVE"/. "$DIR"/  # what earlier runs finished is skipped
if [ -f "$PACK" ] && [ -z "$(find "$DIR/cells" "$DIR/shared" -name session -type d 2>/dev/null | head -1)" ]; then
  "$ARCHIVER" bench unpack "$PACK" --dir "$DIR" --commit "$SHA" >> "$LOG" 2>&1 || { tail -1 "$LOG" >&2; exit 1; }
fi
for SPEC in $PRESETS; do
  PRESET=${SPEC%@seed}
  NAME=$(basename "$PRESET" .toml)  # a preset given as a file is named by the file in titles
  TASKS=${4:-$(preset_tasks "$PRESET")} || exit 2
  [ "$SPEC" = "$PRESET" ] || TASKS="@all"  # one unit per seed: every task at once
  for S in $SEEDS; do
    for T in $TASKS; do
      if [ "$T" = "@all" ]; then UNIT="seed $S"; ONLY=(); else UNIT="$T seed $S"; ONLY=(--tasks "$T"); fi
      echo "$(date -u +%FT%TZ) $PRESET $UNIT: start at $SHA" >> "$LOG"
      (cd "$WT" && .venv/bin/aia bench sweep "$PRESET" --dir "$DIR" --workers "${WORKERS:-2}" --seeds "$S" "${ONLY[@]}") \
        >> "$DIR/sweep.out" 2>&1
      rc=$?
      echo "$(date -u +%FT%TZ) $PRESET $UNIT: exit $rc" >> "$LOG"
      [ $rc -eq 0 ] || exit $rc
      # The results this checkout's tools read are the worktree's, and each newly archived one
      # names the worktree's commit, which the reports print.
      archive_results || exit 1
      # Nothing new: a unit an earlier run finished. A pack stays for the unit it carries.
      stage $RESULT_PATHS || continue
      COMMIT=$RESULT_PATHS
      if git -C "$MAIN" cat-file -e "HEAD:$PACKED" 2> /dev/null; then
        # New results: the pack's unit has landed (units run in order, and its unit was the one
        # in progress), so the pack goes in the same commit.
        rm -f "$PACK"
        COMMIT="$COMMIT $PACK"
      fi
      commit_staged "results: $NAME, $UNIT, at $SHA, with the reports" $COMMIT || exit 1
    done
  done
  echo "$(date -u +%FT%TZ) $PRESET seeds $SEEDS: done" >> "$LOG"
done
