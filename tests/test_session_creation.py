"""Creating a session is atomic: a kill or a full disk at any moment of it leaves either a whole
session or nothing at its path, and a directory holding only what an unfinished creation left
(older versions made the folders first) is taken over by `aia run`, which says so; `aia sessions`
and `aia doctor` describe such remains truly instead of calling them unreadable."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import aia_engine.cli.teaching_commands
from aia_engine.cli import main
from aia_engine.data.atomic import TMP_MARK, DiskFullError
from aia_engine.data.journal import read_journal
from aia_engine.data.session import Session, SessionError, SessionSpec
from aia_engine.teach.sessions import create_session
from test_disk_full import fill, tmpfs

SPEC = SessionSpec(task="push_button", method="ceil", rounds=1, episodes_per_round=2, initial_demos=2,
                   eval_episodes=1, eval_workers=1, pretrain_updates=2, finetune_epochs=1)

# A child that creates a session and SIGKILLs itself at one moment of the creation.
KILL_AT = """
import os, signal, sys
import aia_engine.data.session as session
from aia_engine.data.session import SessionSpec
from aia_engine.teach.sessions import create_session

def die(*args, **kwargs):
    os.kill(os.getpid(), signal.SIGKILL)

moment = sys.argv[2]
if moment == "before session.json":
    session.write_bytes_atomic = die
elif moment == "before the created event":
    session.Journal.append = die
elif moment == "before the rename":
    session.os.rename = die
create_session(SessionSpec(**{json_spec}), sys.argv[1])
"""


def kill_during_creation(path: Path, moment: str) -> None:
    script = KILL_AT.replace("{json_spec}", repr(SPEC.as_dict()))
    child = subprocess.run([sys.executable, "-c", script, str(path), moment], capture_output=True, text=True,
                           timeout=300)
    assert child.returncode == -signal.SIGKILL, child.stderr


def siblings(path: Path) -> list[str]:
    return sorted(p.name for p in path.parent.iterdir())


@pytest.mark.parametrize("moment", ["before session.json", "before the created event", "before the rename"])
def test_a_kill_during_creation_leaves_nothing_at_the_path_and_the_retry_creates_it(tmp_path, moment):
    path = tmp_path / "s"
    kill_during_creation(path, moment)
    assert not path.exists()
    assert [name.startswith(f"s{TMP_MARK}") for name in siblings(path)] == [True]  # only the dead one's work
    session = create_session(SPEC, str(path))
    assert siblings(path) == ["s"] and session.took_over is None
    assert [e["event"] for e in read_journal(path / "journal.jsonl").events] == ["created"]
    assert Session.open(path).spec == SPEC
    assert sorted(p.name for p in path.iterdir()) == ["checkpoints", "episodes", "evals", "journal.jsonl",
                                                     "session.json"]


def old_remains(path: Path, description: bool = False) -> Path:
    """What the creation of older versions left when killed (or stopped by a full disk) early:
    the work folders, perhaps session.json and an empty journal."""
    for sub in ("episodes", "checkpoints", "evals"):
        (path / sub).mkdir(parents=True)
    if description:
        (path / "session.json").write_text(json.dumps({"schema": 1, "spec": SPEC.as_dict()}))
        (path / "journal.jsonl").write_bytes(b"")
    else:
        (path / "session.json.tmp-999999999").write_bytes(b'{"sch')  # no process has that pid
    return path


@pytest.mark.parametrize("description", [False, True], ids=["folders only", "session.json, no event"])
def test_aia_run_takes_over_the_remains_of_an_unfinished_creation_and_says_so(tmp_path, capsys, monkeypatch,
                                                                              description):
    path = old_remains(tmp_path / "s", description)
    monkeypatch.setattr(aia_engine.cli.teaching_commands, "_drive", lambda session: 0)  # the creation is what counts
    assert main(["run", "--task", "push_button", "--method", "bc", "--session", str(path)]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert f"took over {path}: it held only the remains of a session creation that stopped before it was " \
           "complete" in out and "(nothing had been saved in it)" in out
    assert [e["event"] for e in read_journal(path / "journal.jsonl").events] == ["created"]
    assert Session.open(path).spec.method == "bc"


def test_a_directory_with_anything_else_is_still_refused(tmp_path):
    path = old_remains(tmp_path / "s")
    (path / "episodes" / "notes.txt").write_text("mine")
    with pytest.raises(SessionError, match="exists and is not empty"):
        create_session(SPEC, str(path))
    assert (path / "episodes" / "notes.txt").read_text() == "mine"
    finished = tmp_path / "done"
    create_session(SPEC, str(finished))
    with pytest.raises(SessionError, match=f"already holds a session; resume it with `aia resume {finished}`"):
        create_session(SPEC, str(finished))


def test_an_empty_directory_is_used_and_one_being_created_is_not_removed(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert create_session(SPEC, str(empty)).took_over is None
    assert Session.open(empty).spec == SPEC
    live = tmp_path / f"t{TMP_MARK}1"  # process 1 lives as long as the machine: a creation in progress
    live.mkdir()
    create_session(SPEC, str(tmp_path / "t"))
    assert live.is_dir()


def test_sessions_and_doctor_say_what_the_remains_are(tmp_path, capsys):
    root = tmp_path / "sessions"
    old_remains(root / "old")
    dead = root / f"new{TMP_MARK}999999999"
    dead.mkdir(parents=True)
    assert main(["sessions", "--sessions-dir", str(root)]) == 0
    out = " ".join(capsys.readouterr().out.replace("│", " ").split())
    assert "unreadable" not in out
    assert "is not a session: it holds only the remains of a session creation" in out
    assert "an unfinished session creation left by process 999999999, which is gone" in out
    assert main(["doctor", str(root / "old")]) == 1
    out = " ".join(capsys.readouterr().err.split())
    assert f"`aia run --session {root / 'old'}` takes it over, or remove it" in out
    assert "nothing was saved in it, so there is nothing to repair" in out and "Traceback" not in out


def test_a_full_disk_during_creation_leaves_nothing(tmp_path):
    with tmpfs(tmp_path / "disk", "1m") as disk:
        filler = fill(disk)
        with pytest.raises(DiskFullError, match=str(disk / "s")):
            create_session(SPEC, str(disk / "s"))
        assert sorted(p.name for p in disk.iterdir()) == ["filler"]
        filler.unlink()
        create_session(SPEC, str(disk / "s"))
        assert Session.open(disk / "s").spec == SPEC
