#!/usr/bin/env bash
# Start (or, on a fresh disk, resume) bench/sweep_by_seed.sh at commit SHA in one command: what a
# lost disk took is made again first, each step only where it is missing — this checkout's
# .venv, the worktree ../sweep-SHA pinned at SHA with its own .venv, and copies of the runner
# scripts outside the checkout (so later edits on main never reach a running script) — then the
# runner starts in a session of its own, in the background, and this prints how to follow and
# stop it.
#
#   bench/start_sweep.sh SHA "table2 table1 fig7@seed" "0 1 2" [TASKS]
#
# SWEEPS (default ../sweeps beside this checkout) holds the sweep directory run-SHA, the work
# cache, the runner's copies in bin-SHA/ (with stop.sh, which runs bench/stop_sweep.sh with the
# same settings) and the runner's output run-SHA.out. WORKERS passes through to the runner.
set -u
if [ $# -lt 3 ]; then
  echo "usage: $0 SHA PRESETS SEEDS [TASKS]  (e.g. $0 b611b74 \"table2 table1\" \"0 1 2\")" >&2
  exit 2
fi
MAIN=$(cd "$(dirname "$0")/.." && pwd)
SHA=$(git -C "$MAIN" rev-parse --verify --quiet --short "$1^{commit}") ||
  { echo "$0: $1 is not a commit of $MAIN: give one that \`git log\` shows" >&2; exit 2; }
SWEEPS=${SWEEPS:-$(dirname "$MAIN")/sweeps}
WT=$(dirname "$MAIN")/sweep-$SHA
BIN=$SWEEPS/bin-$SHA
DIR=$SWEEPS/run-$SHA

if [ ! -x "$MAIN/.venv/bin/aia" ]; then
  echo "setting up $MAIN/.venv (the archiver, reporter and cost run from it)"
  make -C "$MAIN" .venv/.installed || exit 1
fi
if [ ! -d "$WT" ]; then
  echo "making the worktree $WT at $SHA"
  git -C "$MAIN" worktree prune
  git -C "$MAIN" worktree add --detach "$WT" "$SHA" > /dev/null || exit 1
fi
[ "$(git -C "$WT" rev-parse HEAD 2> /dev/null)" = "$(git -C "$MAIN" rev-parse "$SHA")" ] ||
  { echo "$0: $WT is not at $SHA: remove it (git worktree remove $WT) and run this again" >&2; exit 2; }
if [ ! -x "$WT/.venv/bin/aia" ]; then
  echo "installing $SHA's code into $WT/.venv"
  { python3.11 -m venv "$WT/.venv" && "$WT/.venv/bin/pip" install -q torch==2.13.0 -e "$WT"; } || exit 1
fi
if PID=$(cat "$DIR/runner.pid" 2> /dev/null) && kill -0 "$PID" 2> /dev/null; then
  echo "$0: a runner (pid $PID) is already running into $DIR: stop it first with $BIN/stop.sh" >&2
  exit 2
fi

mkdir -p "$BIN" "$DIR"
for f in sweep_by_seed.sh stop_sweep.sh sweep_lib.sh; do  # as committed, not as being edited
  git -C "$MAIN" show "HEAD:bench/$f" > "$BIN/$f.new" && mv "$BIN/$f.new" "$BIN/$f" || exit 1
done
SETTINGS="CHECKOUT=$(printf %q "$MAIN") SWEEP_DIR=$(printf %q "$DIR") AIA_CACHE_DIR=$(printf %q "$SWEEPS/cache")"
printf '#!/usr/bin/env bash\n# Stop the runner at %s and commit what it finished and packed.\nexport %s\nexec %q %q\n' \
  "$SHA" "$SETTINGS" "$BIN/stop_sweep.sh" "$WT" > "$BIN/stop.sh"
chmod +x "$BIN"/*.sh
rm -f "$DIR/runner.pid"
(
  eval "export $SETTINGS"
  cd "$SWEEPS" && exec setsid nohup "$BIN/sweep_by_seed.sh" "$WT" "$2" "$3" ${4:+"$4"} \
    > "$SWEEPS/run-$SHA.out" 2>&1 < /dev/null
) &
for _ in $(seq 120); do  # the runner writes its pid once it has checked the worktree and presets
  [ -s "$DIR/runner.pid" ] && break
  kill -0 $! 2> /dev/null || break
  sleep 1
done
if [ ! -s "$DIR/runner.pid" ]; then
  echo "$0: the runner did not start:" >&2
  cat "$SWEEPS/run-$SHA.out" >&2
  exit 1
fi
echo "runner $(cat "$DIR/runner.pid") at $SHA into $DIR"
echo "follow: tail -f $DIR/by_seed.log; stop and commit: $BIN/stop.sh"
