#!/usr/bin/env bash
# Real-terminal check of the teaching app with the real engine, in tmux (100x30):
# start a tiny session, wait for a teaching episode, take over, drive the arm, release, abort
# the episode (which saves it), quit with confirmation, then check that the saved episode
# recorded exactly one take-over and the operator's steps.
# Prints the paint rate and key-to-motion latency the teach screen measured.
#
#   bash tests/tmux_check.sh            (about a minute; needs tmux: apt-get install -y tmux)
#
# Exit status 0 when every check passed. The panes it saw are left in $OUT (default a temp dir).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
OUT=${OUT:-$(mktemp -d)}
NAME="aia-check-$$"
SESSIONS="$OUT/sessions"
mkdir -p "$SESSIONS"
command -v tmux >/dev/null || { echo "tmux is not installed (apt-get install -y tmux)"; exit 2; }

run_teach="import sys; from aia_tui.app import run_teach; sys.exit(run_teach(task='pick_and_lift', method='aia', \
sessions_dir='$SESSIONS', graphics='halfblock', rounds=1, episodes_per_round=3, demos=2, eval_episodes=2, workers=1, \
pretrain_updates=5, finetune_epochs=1))"
tmux new-session -d -s "$NAME" -x 100 -y 30 \
  "env -u COLUMNS -u LINES XDG_CONFIG_HOME='$OUT' TERM=xterm-256color COLORTERM=truecolor $PY -c \"$run_teach\"; echo EXIT=\$?; sleep 30"
trap 'tmux kill-session -t "$NAME" 2>/dev/null || true' EXIT

pane() { tmux capture-pane -p -t "$NAME"; }
wait_for() {  # wait_for TEXT SECONDS
  local deadline=$((SECONDS + $2))
  until pane | grep -qF -- "$1"; do
    if ((SECONDS > deadline)); then echo "FAIL: '$1' did not appear"; pane; exit 1; fi
    sleep 0.3
  done
}
check() { pane | grep -qF -- "$1" || { echo "FAIL: '$1' not on screen"; pane; exit 1; }; echo "ok: $1"; }

wait_for "teaching · step" 180
pane > "$OUT/teaching.txt"
check "AGENT in control"
check "space take over"
tmux send-keys -t "$NAME" Space
wait_for "YOU are in control" 5
check "w/s a/d move"
for _ in $(seq 1 25); do tmux send-keys -t "$NAME" w; sleep 0.04; done   # key repeat: ~25/s
for _ in $(seq 1 10); do tmux send-keys -t "$NAME" r; sleep 0.04; done
sleep 0.5
tmux send-keys -t "$NAME" Space
wait_for "AGENT in control" 5
wait_for "key→motion" 5
step_now() { pane | grep -oE "teaching · step [0-9]+" | grep -oE "[0-9]+$"; }
first_step=$(step_now)
tmux pipe-pane -t "$NAME" -o "cat > '$OUT/stream.bin'"  # what the app writes to the terminal
sleep 4  # a few seconds of agent control: the paint rate settles
tmux pipe-pane -t "$NAME"
last_step=$(step_now)
pane > "$OUT/after.txt"
echo "measured: the engine ran $(((last_step - first_step) / 4)) steps/s (control rate 20)"
rates=$(grep -oE "wrist [0-9]+ fps · scene [0-9]+ fps · key→motion [0-9]+ ms" "$OUT/after.txt")
echo "measured: $rates"
fps=$(echo "$rates" | sed -E 's/wrist ([0-9]+) fps.*/\1/')
bytes=$(stat -c %s "$OUT/stream.bin")
echo "measured: $((bytes / 4)) bytes/s to the terminal, about $((bytes / 4 / (fps > 0 ? fps : 1))) bytes per displayed frame (both views and the panels)"
tmux send-keys -t "$NAME" x
wait_for "episode 1 saved" 10
tmux send-keys -t "$NAME" C-q
wait_for "Quit AIA Studio?" 5
tmux send-keys -t "$NAME" y
wait_for "EXIT=0" 20

$PY - "$SESSIONS" <<'EOF'
import collections, sys
from aia_tui.sessions import episode_controls, list_sessions, read_session
session = list_sessions(sys.argv[1])[0]
first = read_session(session.path).episodes[-1]  # the demos come first; then r1 e0, the one driven
controls = episode_controls(first.file)
kinds = collections.Counter(controls)
print(f"saved {first.label}: {first.length} steps, {first.interventions} take-over(s), {dict(kinds)}")
assert (first.round, first.index, first.interventions) == (1, 0, 1), first
assert kinds["operator"] >= 1, kinds
start = controls.index("operator") if "operator" in controls else controls.index("idle")
end = len(controls) - controls[::-1].index(next(k for k in controls[::-1] if k in ("operator", "idle")))
assert all(k in ("operator", "idle") for k in controls[start:end]), controls  # one contiguous take-over
assert controls[end:] and set(controls[end:]) <= {"agent", "bad"}, controls  # released before the abort
EOF
echo "all checks passed (panes in $OUT)"
