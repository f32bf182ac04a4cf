# What bench/sweep_by_seed.sh and bench/stop_sweep.sh share (sourced; a copy of either script
# run from elsewhere needs this file beside it). Needs MAIN (the checkout the results go to), DIR
# (the sweep directory), SHA (the commit the sweep runs at) and LOG.

RESULTS=$MAIN/docs/results
ARCHIVE=$RESULTS/archive
ARCHIVER=$MAIN/.venv/bin/aia

# The pack of the sweep at commit $1, relative to the checkout: one per commit, so that sweeps at
# two commits, stopped in turn, never take or overwrite each other's unfinished cells.
pack_of() {
  printf 'docs/results/unfinished-%s.tar.gz' "$1"
}

# The sweep's finished cells into the archive, each naming SHA, then the reports and the cost
# beside it: this checkout's archiver, reporter and cost (the archive keeps the journals that
# `aia bench cost` reads). Sets RESULT_PATHS, what a results commit holds.
archive_results() {
  "$ARCHIVER" bench archive "$DIR" --out "$ARCHIVE" --commit "$SHA" >> "$DIR/sweep.out" 2>&1 || return 1
  "$ARCHIVER" bench report "$ARCHIVE" --out "$RESULTS" > "$DIR/report.out" 2>&1 ||
    { cat "$DIR/report.out" >> "$DIR/sweep.out"; return 1; }
  "$ARCHIVER" bench cost "$ARCHIVE" --json "$RESULTS/sweep_cost.json" >> "$DIR/sweep.out" 2>&1 || return 1
  RESULT_PATHS="$ARCHIVE $RESULTS/sweep_cost.json $(sed -n 's/^wrote //p' "$DIR/report.out" | tr '\n' ' ')"
}

# Stage PATHS...; status 1 when that changes nothing against HEAD. Retried: another commit in
# this checkout may hold the index for a moment.
stage() {
  local try
  for try in 1 2 3 4 5 6; do
    (cd "$MAIN" && git add -- "$@") >> "$LOG" 2>&1 && break
    sleep 10
  done
  ! (cd "$MAIN" && git diff --cached --quiet -- "$@")
}

# Commit what is staged of PATHS... with MESSAGE (the first argument), retried as `stage` is.
commit_staged() {
  local message=$1 try
  shift
  for try in 1 2 3 4 5 6; do
    (cd "$MAIN" && git commit -q -m "$message" -- "$@") >> "$LOG" 2>&1 && return 0
    sleep 10
  done
  return 1
}
