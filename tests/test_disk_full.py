"""A full disk: writes fail with a message naming the file (and the session), leave nothing
half-written, keep everything written before, and the session resumes once there is space.

The disk is a small tmpfs mounted for the test; where mounting is not permitted (not root, no
CAP_SYS_ADMIN, a container without mount rights) the tests are skipped, saying so.
"""

from __future__ import annotations

import contextlib
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from aia_engine.data.atomic import TMP_MARK, DiskFullError, write_bytes_atomic
from aia_engine.data.doctor import examine
from aia_engine.data.episode import save_episode
from aia_engine.data.journal import Journal, read_journal
from aia_engine.data.lock import SessionLock
from conftest import make_episode

TINY = ["--task", "push_button", "--method", "ceil", "--demos", "2", "--rounds", "1",
        "--episodes-per-round", "2", "--eval-episodes", "1", "--workers", "1",
        "--pretrain-updates", "2", "--finetune-epochs", "1"]
# Room for the demonstrations, the round-0 checkpoint (3.7 MB), its evaluation and the round-1
# episodes (up to 300 steps, ~0.4 MB each), not for the round-1 checkpoint.
SESSION_DISK = "6m"


@contextlib.contextmanager
def tmpfs(directory: Path, size: str):
    directory.mkdir(parents=True, exist_ok=True)
    if shutil.which("mount") is None:
        pytest.skip("no mount command here: the full-disk tests need one to make a small tmpfs")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size},mode=0700", "tmpfs", str(directory)],
                             capture_output=True, text=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({mounted.stderr.strip()}); the full-disk tests need root "
                    "or CAP_SYS_ADMIN")
    try:
        yield directory
    finally:
        if subprocess.run(["umount", str(directory)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(directory)], capture_output=True)


def resize(directory: Path, size: str) -> None:
    subprocess.run(["mount", "-o", f"remount,size={size}", str(directory)], check=True)


def fill(directory: Path) -> Path:
    """Fill the file system holding ``directory`` to the last byte; returns the filler file."""
    filler = directory / "filler"
    with open(filler, "wb", buffering=0) as f:
        for chunk in (65536, 4096, 1):
            try:
                while True:
                    f.write(b"\0" * chunk)
            except OSError:
                pass
    return filler


def temporaries(directory: Path) -> list[Path]:
    return [p for p in directory.rglob("*") if TMP_MARK in p.name]


@pytest.fixture
def disk(tmp_path):
    with tmpfs(tmp_path / "disk", "1m") as directory:
        yield directory


def test_an_atomic_write_on_a_full_disk_keeps_the_old_file_and_no_temporary(disk):
    target = disk / "record.json"
    write_bytes_atomic(target, b'{"old": true}\n')
    filler = fill(disk)
    with pytest.raises(DiskFullError, match=f"the disk is full: no space left on the device to write {target}"):
        write_bytes_atomic(target, b"x" * 100_000)
    assert target.read_bytes() == b'{"old": true}\n' and temporaries(disk) == []
    with pytest.raises(DiskFullError, match="episode_00000.npz"):
        save_episode(make_episode(), disk / "episode_00000.npz")
    assert not (disk / "episode_00000.npz").exists() and temporaries(disk) == []
    filler.unlink()
    write_bytes_atomic(target, b"x" * 100_000)
    assert target.stat().st_size == 100_000


def test_a_journal_append_on_a_full_disk_leaves_no_torn_line(disk):
    journal = Journal(disk / "journal.jsonl")
    journal.append("created")
    before = journal.path.read_bytes()
    filler = fill(disk)
    with pytest.raises(DiskFullError, match="journal.jsonl"):
        journal.append("note", text="x" * 10_000)  # more than the slack in the file's last page
    assert journal.path.read_bytes() == before
    filler.unlink()
    journal.append("note", text="x" * 10_000)
    assert [e["event"] for e in read_journal(journal.path).events] == ["created", "note"]


def test_a_lock_that_cannot_be_written_is_not_left_behind(disk):
    filler = fill(disk)
    with pytest.raises(DiskFullError, match="lock"):
        SessionLock(disk).acquire()
    assert not (disk / "lock").exists()
    filler.unlink()
    with SessionLock(disk) as lock:
        assert lock.held


def test_a_session_that_fills_the_disk_stops_naming_it_and_resumes_once_there_is_space(tmp_path):
    with tmpfs(tmp_path / "disk", SESSION_DISK) as disk:
        session = disk / "s"
        run = subprocess.run([sys.executable, "-m", "aia_engine.cli", "run", *TINY, "--session", str(session)],
                             capture_output=True, text=True, timeout=600)
        assert run.returncode == 1, run.stderr
        message = " ".join(run.stderr.split())
        assert f"session {session} stopped: the disk is full" in message, message
        assert f"aia resume {session}" in message and "Traceback" not in run.stderr
        assert temporaries(session) == [] and not (session / "lock").exists()
        events = read_journal(session / "journal.jsonl").events
        done = {e["event"] for e in events}
        assert {"demo_saved", "trained", "evaluated", "episode_saved"} <= done and "finished" not in done
        assert examine(session).healthy, [f.problem for f in examine(session).findings]  # all of it loads
        journal = (session / "journal.jsonl").read_bytes()
        resize(disk, "64m")
        resumed = subprocess.run([sys.executable, "-m", "aia_engine.cli", "resume", str(session)],
                                 capture_output=True, text=True, timeout=600)
        assert resumed.returncode == 0, resumed.stderr
        assert (session / "journal.jsonl").read_bytes().startswith(journal)
        assert read_journal(session / "journal.jsonl").events[-1]["event"] == "finished"
        assert examine(session).healthy
        print(f"\nfull disk: {message[message.index('error:'):]}\nstopped after {len(events)} journal events; "
              "resumed and finished once the disk grew")
