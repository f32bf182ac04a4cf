"""Crash safety, measured: the engine is SIGKILLed at random moments of one tiny session (during
an episode, while saving, between saving and journaling, while retraining, while evaluating),
25 times, and resumed each time.

After every kill the session on disk must hold every episode completed before it, once, with
its file unchanged; every file the journal names must load; anything else on disk must be a
crash leftover that `aia resume` or `aia doctor --repair` clears (a torn last journal line, a
file saved but not yet journaled, an unfinished temporary file, the dead writer's lock). The
last `aia resume` (a real `aia` process) must finish the session with every piece of work
journaled exactly once, in order.

The kills are aimed by watching the session: a kill "during an episode" or "while retraining /
evaluating" waits until the loop has reached that work (its lock is held, the work before it is
journaled, the log says training or evaluation began), then a random delay from a seeded RNG;
"while saving" kills the moment the file's temporary appears, "between saving and journaling"
the moment the final file is in place with no event yet (a window of milliseconds, which a kill
does not always hit: the figures say how often it did). The figures are printed (pytest -s)
and recorded in the README.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

from aia_engine.data.atomic import TMP_MARK
from aia_engine.data.doctor import examine
from aia_engine.data.journal import read_journal
from aia_engine.data.session import work_file

TINY = ["--task", "push_button", "--method", "ceil", "--demos", "2", "--rounds", "2",
        "--episodes-per-round", "2", "--eval-episodes", "1", "--workers", "1",
        "--pretrain-updates", "2", "--finetune-epochs", "1"]

DEMO = [{"event": "demo_saved", "index": i} for i in range(2)]
TRAIN = [{"event": "trained", "round": r} for r in range(3)]
EVAL = [{"event": "evaluated", "round": r} for r in range(3)]
EPISODE = {(r, k): {"event": "episode_saved", "round": r, "index": k} for r in (1, 2) for k in (0, 1)}
# The session's work in the order the loop does it.
WORK = [*DEMO, TRAIN[0], EVAL[0], EPISODE[1, 0], EPISODE[1, 1], TRAIN[1], EVAL[1],
        EPISODE[2, 0], EPISODE[2, 1], TRAIN[2], EVAL[2]]

# Each kill: the phase it aims at and the work it aims into, in session order.
PLAN = [
    ("episode", DEMO[0]), ("saving", DEMO[0]), ("episode", DEMO[1]),
    ("retraining", TRAIN[0]), ("retraining", TRAIN[0]), ("saving", TRAIN[0]),
    ("evaluating", EVAL[0]), ("evaluating", EVAL[0]),
    ("episode", EPISODE[1, 0]), ("saving", EPISODE[1, 0]), ("episode", EPISODE[1, 1]), ("saved", EPISODE[1, 1]),
    ("retraining", TRAIN[1]), ("saving", TRAIN[1]), ("evaluating", EVAL[1]), ("evaluating", EVAL[1]),
    ("episode", EPISODE[2, 0]), ("saving", EPISODE[2, 0]), ("episode", EPISODE[2, 1]), ("saved", EPISODE[2, 1]),
    ("retraining", TRAIN[2]), ("retraining", TRAIN[2]), ("saving", TRAIN[2]),
    ("evaluating", EVAL[2]), ("evaluating", EVAL[2]),
]
DELAY_S = {"episode": (0.0, 0.2), "retraining": (0.0, 1.0), "evaluating": (0.0, 0.8)}
POLL_S = 0.002
TRIGGER_TIMEOUT_S = 120


def key(event: dict) -> tuple:
    return (event["event"], event.get("round"), event.get("index"))


def started_marker(work: dict) -> str | None:
    """The log line the loop prints when it begins ``work`` (training and evaluation)."""
    if work["event"] == "trained":
        return "pre-training on" if work["round"] == 0 else f"round {work['round']}: fine-tuning on"
    if work["event"] == "evaluated":
        return f"round {work['round']}: evaluating on"
    return None


class ForkServer:
    """tests/fault_server.py: runs `aia` commands in warm forked children."""

    def __init__(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, str(Path(__file__).with_name("fault_server.py"))],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )
        assert json.loads(self.process.stdout.readline()) == {"ready": True}

    def start(self, argv: list[str], log: Path) -> int:
        self.process.stdin.write(json.dumps({"argv": argv, "log": str(log)}) + "\n")
        self.process.stdin.flush()
        return json.loads(self.process.stdout.readline())["pid"]

    def wait(self) -> int:
        return json.loads(self.process.stdout.readline())["exit"]

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait(timeout=30)


class Watcher:
    """What one child has done so far, read from the session directory and its log."""

    def __init__(self, session: Path, log: Path, pid: int) -> None:
        self.session, self.log, self.pid = session, log, pid
        self.started_ns = time.time_ns()

    def journaled(self) -> set[tuple]:
        try:
            return {key(e) for e in read_journal(self.session / "journal.jsonl").events}
        except Exception:  # noqa: BLE001  (the session may not exist yet)
            return set()

    def holds_lock(self) -> bool:
        try:
            return json.loads((self.session / "lock").read_text()).get("pid") == self.pid
        except (OSError, ValueError):
            return False

    def reached(self, work: dict) -> bool:
        """The loop is at ``work``: it holds the lock and everything before ``work`` is journaled."""
        before = WORK[: WORK.index(work)]
        return self.holds_lock() and {key(w) for w in before} <= self.journaled()

    def log_tail(self) -> str:
        try:
            return "\n".join(self.log.read_text(errors="replace").splitlines()[-30:])
        except OSError:
            return "(no log)"

    def logged(self, text: str) -> bool:
        try:
            return text in self.log.read_text(errors="replace")
        except OSError:
            return False

    def writing(self, work: dict) -> bool:
        """The file of ``work`` is being written: its temporary exists."""
        final = self.session / work_file(work)
        return final.with_name(f"{final.name}{TMP_MARK}{self.pid}").exists()

    def saved(self, work: dict) -> bool:
        """This child put the file of ``work`` in place and has not yet journaled it (a window of ms)."""
        try:
            written = (self.session / work_file(work)).stat().st_mtime_ns >= self.started_ns
        except FileNotFoundError:
            return False
        return written and key(work) not in self.journaled()


def wait_for(condition, watch: "Watcher", what: str) -> None:
    deadline = time.monotonic() + TRIGGER_TIMEOUT_S
    while not condition():
        assert _running(watch.pid), f"the engine ended before {what}; it said:\n{watch.log_tail()}"
        assert time.monotonic() < deadline, f"timed out waiting for {what}; the engine said:\n{watch.log_tail()}"
        time.sleep(POLL_S)


def aim_and_kill(phase: str, work: dict, watch: Watcher, rng: random.Random) -> None:
    """Wait for the moment ``phase`` of ``work``, then SIGKILL the child. Should ``work`` be
    journaled first (work shorter than the delay drawn), the kill lands on whatever comes next,
    and the figures count it out of its phase; should the child have finished the session by
    then, there is nothing left to kill."""
    name = f"{phase} of {key(work)}"
    passed = lambda: key(work) in watch.journaled()  # noqa: E731
    wait_for(lambda: watch.reached(work), watch, name)
    if phase == "saving":
        wait_for(lambda: watch.writing(work) or watch.saved(work) or passed(), watch, name)
    elif phase == "saved":
        wait_for(lambda: watch.saved(work) or passed(), watch, name)
    else:
        marker = started_marker(work)
        if marker:
            wait_for(lambda: watch.logged(marker) or passed(), watch, name)
        time.sleep(rng.uniform(*DELAY_S[phase]))
    with contextlib.suppress(ProcessLookupError):
        os.kill(watch.pid, signal.SIGKILL)


def what_the_kill_hit(phase: str, work: dict, watch: Watcher) -> dict:
    final = watch.session / work_file(work)
    journaled = key(work) in watch.journaled()
    return {
        "phase": phase,
        "work": key(work),
        "in_phase": not journaled,
        "temporary_left": any(p.name.startswith(final.name + TMP_MARK) for p in final.parent.glob("*")),
        "saved_not_journaled": final.exists() and not journaled,
    }


def crash_leftovers_only(session: Path) -> list[str]:
    """Findings of `aia doctor` that are not crash leftovers (a damaged or missing file, a bad
    journal line, a repeated event); leftovers are a torn last line, unjournaled files, the lock."""
    return [f.problem for f in examine(session).findings
            if not f.repairable or f.fix.rewind_to is not None or f.fix.drop_lines]


def file_digests(session: Path) -> dict[tuple, str]:
    events = read_journal(session / "journal.jsonl").events
    return {key(e): hashlib.sha256((session / work_file(e)).read_bytes()).hexdigest()
            for e in events if e["event"] in ("demo_saved", "episode_saved")}


def test_sigkill_in_every_phase_loses_and_repeats_nothing(tmp_path):
    session, log = tmp_path / "s", tmp_path / "engine.log"
    rng = random.Random(20240607)
    server = ForkServer()
    trials, digests, committed = [], {}, []
    try:
        argv = ["run", *TINY, "--session", str(session)]
        for phase, work in PLAN:
            watch = Watcher(session, log, server.start(argv, log))
            aim_and_kill(phase, work, watch, rng)
            if server.wait() != -signal.SIGKILL:  # it finished the session before the kill
                assert read_journal(session / "journal.jsonl").events[-1]["event"] == "finished", log.read_text()
                break
            trials.append(what_the_kill_hit(phase, work, watch))
            # What was committed before stays, in order, once, with its files unchanged.
            events = read_journal(session / "journal.jsonl").events
            assert events[: len(committed)] == committed, "a committed event was lost or changed"
            work_keys = [key(e) for e in events if e["event"] not in ("created", "finished")]
            assert len(work_keys) == len(set(work_keys)), "a piece of work was journaled twice"
            committed = events
            now = file_digests(session)
            assert {k: now[k] for k in digests} == digests, "a completed episode's file changed"
            digests = now
            assert crash_leftovers_only(session) == [], log.read_text()
            argv = ["resume", str(session)]
    finally:
        server.close()
    final = subprocess.run([sys.executable, "-m", "aia_engine.cli", "resume", str(session)],
                           capture_output=True, text=True, timeout=600)
    assert final.returncode == 0, final.stderr
    events = read_journal(session / "journal.jsonl").events
    assert [key(e) for e in events if e["event"] != "created" and e["event"] != "finished"] == [key(w) for w in WORK]
    assert events[-1]["event"] == "finished"
    assert {k: v for k, v in file_digests(session).items() if k in digests} == digests
    assert examine(session).healthy, [f.problem for f in examine(session).findings]
    report(trials)


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def report(trials: list[dict]) -> None:
    by_phase = Counter(t["phase"] for t in trials)
    in_phase = Counter(t["phase"] for t in trials if t["in_phase"])
    print(f"\nSIGKILL trials: {len(trials)}, all resumed; the session finished with every piece of work once")
    for phase in ("episode", "saving", "saved", "retraining", "evaluating"):
        print(f"  {phase:<11} {by_phase[phase]:>2} kills, {in_phase[phase]:>2} of them before the work was journaled")
    print(f"  kills that left a temporary file: {sum(t['temporary_left'] for t in trials)}; "
          f"a saved file not yet journaled: {sum(t['saved_not_journaled'] for t in trials)}")
    assert len(trials) >= 20
