"""Hostile files in a session: nothing the studio writes follows a symbolic link out of the
session, only regular files are opened (a FIFO never hangs a reader), and a repair either
completes or changes nothing.

The commands that meet a special file run as real `aia` processes under a memory limit and a
timeout, so that a regression fails the test (a hang or a runaway allocation) instead of stalling
the machine; those that meet a link run in the test's process.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from aia_engine.cli import main
from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.data.doctor import examine
from conftest import build_session
from test_disk_full import fill, tmpfs

MEMORY_LIMIT = 4 << 30  # bytes of address space: torch and pybullet load in far less
TIMEOUT_S = 240  # generous on a loaded machine; a hang is what it catches


def limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def aia(*args) -> tuple[int, str]:
    """Run `aia ARGS`; its exit status and its output (stdout and stderr, whitespace folded)."""
    return python("-m", "aia_engine.cli", *args)


def python(*args) -> tuple[int, str]:
    """Run Python with ``args`` under the limits; its exit status and its output."""
    done = subprocess.run([sys.executable, *map(str, args)], capture_output=True,
                          text=True, timeout=TIMEOUT_S, preexec_fn=limit_memory, stdin=subprocess.DEVNULL,
                          env={**os.environ, "COLUMNS": "300"})
    out = " ".join((done.stdout + done.stderr).replace("│", " ").split())
    assert "Traceback" not in out, out
    return done.returncode, out


def run(capsys, *args) -> tuple[int, str]:
    """`aia ARGS` in this process: its exit status and its output (whitespace folded)."""
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    out = " ".join((captured.out + captured.err).replace("│", " ").split())
    assert "Traceback" not in out, out
    return code, out


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    return build_session(tmp_path_factory.mktemp("hostile") / "pristine")


@pytest.fixture
def session(pristine, tmp_path) -> Path:
    copy = tmp_path / "s"
    subprocess.run(["cp", "-a", str(pristine), str(copy)], check=True)
    return copy


@pytest.fixture
def outside(tmp_path) -> Path:
    """A directory outside the session, where a link points."""
    directory = tmp_path / "outside"
    directory.mkdir()
    (directory / "precious").write_text("keep me")
    return directory


def tree(path: Path) -> dict[str, bytes | None]:
    """Every entry below ``path`` and its bytes (None for what is not a regular file)."""
    return {str(p.relative_to(path)): p.read_bytes() if p.is_file() and not p.is_symlink() else None
            for p in sorted(path.rglob("*"))}


def add_orphan(session: Path) -> None:
    """Something for repair to do: a file no journal event names."""
    (session / "episodes" / "r02_e00000.npz").write_bytes(b"saved just before a crash")


# -- symbolic links --------------------------------------------------------------------------------


def test_a_symlinked_lock_is_never_written_through_by_resume_or_repair(session, outside, capsys):
    target = outside / "precious"
    (session / "lock").symlink_to(target)
    add_orphan(session)
    before = tree(session)
    for command in (("resume", session), ("doctor", session, "--repair")):
        code, out = run(capsys, *command)
        assert code == 1, out
        assert f"{session / 'lock'} is a symbolic link to {target}" in out, out
        assert f"`rm {session / 'lock'}`" in out
        assert target.read_text() == "keep me" and tree(session) == before
    code, out = run(capsys, "doctor", session)
    assert code == 1 and f"lock is a symbolic link to {target}" in out


def test_a_symlinked_quarantine_is_refused_and_nothing_moves(session, outside, capsys):
    (session / "quarantine").symlink_to(outside)
    add_orphan(session)
    before = tree(session)
    code, out = run(capsys, "doctor", session, "--repair")
    assert code == 1 and f"{session / 'quarantine'} is a symbolic link to {outside}" in out, out
    assert sorted(p.name for p in outside.iterdir()) == ["precious"]
    assert tree(session) == before


@pytest.mark.parametrize("name", ["episodes", "checkpoints", "evals", "journal.jsonl"])
def test_resume_refuses_a_session_whose_journal_or_work_folders_are_links(session, tmp_path, name, capsys):
    moved = tmp_path / f"elsewhere-{name}"
    os.rename(session / name, moved)
    (session / name).symlink_to(moved)
    before, elsewhere = tree(session), tree(moved) if moved.is_dir() else moved.read_bytes()
    code, out = run(capsys, "resume", session)
    assert code == 1 and f"{session / name} is a symbolic link to {moved}" in out, out
    assert tree(session) == before
    assert (tree(moved) if moved.is_dir() else moved.read_bytes()) == elsewhere
    code, out = run(capsys, "doctor", session)
    assert code == 1 and f"{name} is a symbolic link to {moved}" in out


@pytest.mark.parametrize("fmt", ["md", "csv"])
def test_a_symlinked_export_folder_is_refused(session, outside, capsys, fmt):
    (session / "export").symlink_to(outside)
    code, out = run(capsys, "export", session, "--format", fmt)
    assert code == 1 and f"{session / 'export'} is a symbolic link to {outside}" in out, out
    assert sorted(p.name for p in outside.iterdir()) == ["precious"]


def test_a_link_planted_under_a_temporary_name_is_not_written_through(tmp_path, outside):
    target = tmp_path / "record.json"
    (tmp_path / f"record.json.tmp-{os.getpid()}").symlink_to(outside / "precious")
    write_bytes_atomic(target, b"new")
    assert target.read_bytes() == b"new" and (outside / "precious").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["outside", "record.json"]


def test_a_linked_work_file_is_moved_aside_not_followed(session, outside, capsys):
    episode = session / "episodes" / "r01_e00001.npz"
    os.rename(episode, outside / "episode.npz")
    episode.symlink_to(outside / "episode.npz")
    code, out = run(capsys, "doctor", session)
    assert code == 1 and "episodes/r01_e00001.npz: is a symbolic link, not a regular file" in out, out
    code, out = run(capsys, "doctor", session, "--repair")
    assert code == 0, out
    assert (outside / "episode.npz").is_file() and not os.path.lexists(episode)
    assert [p.is_symlink() for p in (session / "quarantine").rglob("r01_e00001.npz")] == [True]


# -- a repair is all or nothing -----------------------------------------------------------------------


def test_a_repair_that_cannot_move_a_file_changes_nothing(session, tmp_path, capsys):
    """quarantine/ on another file system (a mount point): a rename cannot move files there."""
    (session / "episodes" / "r01_e00001.npz").write_bytes(b"damaged")  # the journal is cut back to it
    add_orphan(session)
    before = tree(session)
    with tmpfs(session / "quarantine", "1m"):
        code, out = run(capsys, "doctor", session, "--repair")
        assert code == 1 and "the repair stopped" in out and "nothing was changed" in out, out
        assert "is on another file system" in out
        assert {k: v for k, v in tree(session).items() if not k.startswith("quarantine")} == before
        assert list((session / "quarantine").iterdir()) == []
    code, out = run(capsys, "doctor", session, "--repair")  # once quarantine/ is an ordinary folder again
    assert code == 0, out
    assert examine(session).healthy


# -- special files --------------------------------------------------------------------------------


def test_fifos_in_place_of_work_files_are_reported_and_moved_aside_never_opened(session):
    names = ["episodes/r01_e00000.npz", "evals/round_00.json", "checkpoints/round_01.safetensors"]
    for name in names:
        os.unlink(session / name)
        os.mkfifo(session / name)
    code, out = aia("doctor", session)
    assert code == 1, out
    for name in names:
        assert f"{name}: is a FIFO (named pipe), not a regular file" in out, out
    summary = session.parent / "summary.json"
    code, out = aia("export", session, "--format", "json", "--out", summary)
    assert code == 0, out
    for name in names[:2]:  # an export reads no checkpoint
        assert f"{name} is unreadable" in summary.read_text()
    code, out = aia("sessions", "--sessions-dir", session.parent)
    assert code == 0 and "finished" in out, out
    code, out = aia("doctor", session, "--repair")
    assert code == 0, out
    aside = sorted(str(p.relative_to(p.parents[1])) for p in (session / "quarantine").rglob("*") if p.is_fifo())
    assert aside == sorted(names)


def test_a_fifo_in_place_of_the_description_journal_or_lock_hangs_nothing(session):
    os.unlink(session / "session.json")
    os.mkfifo(session / "session.json")
    os.mkfifo(session / "lock")
    for command, expected in (
        (("doctor", session), "session.json is a FIFO (named pipe), not a regular file"),
        (("doctor", session, "--repair"), "lock is a FIFO (named pipe), not a lock file"),
        (("export", session), "session.json is a FIFO (named pipe), not a regular file"),
    ):
        code, out = aia(*command)
        assert code == 1 and expected in out, (command, out)
    code, out = aia("sessions", "--sessions-dir", session.parent)
    assert code == 0 and "unreadable" in out and "is a FIFO (named pipe), not a regular file" in out, out
    code, out = python("-c", "import sys; from aia_tui.sessions import list_sessions; "
                       "print([s.problem for s in list_sessions(sys.argv[1])])", session.parent)
    assert code == 0 and "['session.json is a FIFO (named pipe), not a regular file']" in out, out
    os.unlink(session / "journal.jsonl")
    os.mkfifo(session / "journal.jsonl")
    code, out = aia("doctor", session)
    assert code == 1 and "journal.jsonl is a FIFO (named pipe), not a regular file" in out, out


# -- a full disk --------------------------------------------------------------------------------


def test_an_export_on_a_full_disk_leaves_no_export_folder(tmp_path, capsys):
    with tmpfs(tmp_path / "disk", "64m") as disk:
        session = build_session(disk / "s")
        filler = fill(disk)
        code, out = run(capsys, "export", session)
        assert code == 1 and ("the disk is full" in out or "No space left on device" in out), out
        assert not os.path.lexists(session / "export")
        filler.unlink()
        code, out = run(capsys, "export", session)
        assert code == 0 and (session / "export" / "summary.md").is_file(), out
