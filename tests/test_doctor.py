"""`aia doctor`: every kind of damage is reported with what repair would do, nothing changes
without --repair, and a repair leaves a consistent session that `aia resume` finishes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from aia_engine.cli import main
from aia_engine.data.doctor import QUARANTINE, examine
from aia_engine.data.journal import read_journal
from aia_engine.data.lock import SessionLock
from conftest import build_session

@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    return build_session(tmp_path_factory.mktemp("doctor") / "pristine")


@pytest.fixture
def session(pristine, tmp_path) -> Path:
    copy = tmp_path / "s"
    subprocess.run(["cp", "-a", str(pristine), str(copy)], check=True)
    return copy


def snapshot(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def journal_kinds(path: Path) -> list[str]:
    return [e["event"] for e in read_journal(path / "journal.jsonl").events]


def doctor(capsys, *args) -> tuple[int, str]:
    code = main(["doctor", *map(str, args)])
    out = capsys.readouterr()
    return code, " ".join((out.out + out.err).split())


def flip_a_bit_in_the_frames(path: Path) -> None:
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        data[zf.getinfo("frames.npy").header_offset + 200] ^= 0x10
    path.write_bytes(bytes(data))


def rewrite_header(path: Path, **changes) -> None:
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    header = json.loads(arrays["header"].tobytes()) | changes
    arrays["header"] = np.frombuffer(json.dumps(header).encode(), np.uint8)
    np.savez(path, **arrays)


def with_a_pickle(path: Path) -> None:
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["actions"] = np.array([os.getcwd], dtype=object)
    np.savez(path, **arrays)


DAMAGE = {
    "truncated": (lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]), "damaged or not an episode file"),
    "zero-byte": (lambda p: p.write_bytes(b""), "damaged or not an episode file"),
    "bit-flipped": (flip_a_bit_in_the_frames, "Bad CRC-32"),
    "wrong version": (lambda p: rewrite_header(p, schema=2), "episode schema 2 is not supported"),
    "pickle-bearing": (with_a_pickle, "damaged or not an episode file"),
    "missing": (lambda p: p.unlink(), "missing"),
}


def test_a_sound_session_is_healthy(session, capsys):
    assert examine(session).healthy
    code, out = doctor(capsys, session)
    assert code == 0 and f"{session}: healthy (10 journal events, 8 files checked)" in out


@pytest.mark.parametrize("damage", DAMAGE)
def test_a_damaged_episode_is_reported_and_repair_rewinds_to_it(session, capsys, damage):
    spoil, problem = DAMAGE[damage]
    spoil(session / "episodes" / "r01_e00001.npz")
    before = snapshot(session)
    code, out = doctor(capsys, session)
    assert code == 1 and "problem: episodes/r01_e00001.npz: " in out and problem in out, out
    move = "" if damage == "missing" else "move it to quarantine/ and "
    assert (f"repair: {move}cut the journal back to before line 7; `aia resume` then redoes round 1 "
            "episode 1 and the 3 later event(s) built on it (their files go to quarantine/)") in out
    assert "1 problem(s), 1 repairable" in out and "(nothing was changed)" in out
    assert snapshot(session) == before  # nothing changes without --repair

    code, out = doctor(capsys, session, "--repair")
    assert code == 0 and "healthy now" in out
    assert journal_kinds(session) == ["created", "demo_saved", "demo_saved", "trained", "evaluated", "episode_saved"]
    moved = {str(p.relative_to(next((session / QUARANTINE).iterdir()))) for p in (session / QUARANTINE).rglob("*")
             if p.is_file()}
    expected = {"checkpoints/round_01.safetensors", "evals/round_01.json"} | (
        set() if damage == "missing" else {"episodes/r01_e00001.npz"})
    assert moved == expected  # moved aside, never deleted
    assert examine(session).healthy


def test_a_torn_last_journal_line_is_cut_only_when_asked(session, capsys):
    with open(session / "journal.jsonl", "ab") as f:
        f.write(b'{"event": "episode_sa')
    code, out = doctor(capsys, session)
    assert code == 1 and "journal.jsonl ends in a torn line (21 bytes" in out and "repair: cut the torn line off" in out
    assert (session / "journal.jsonl").read_bytes().endswith(b'"episode_sa')
    code, out = doctor(capsys, session, "--repair")
    assert code == 0 and "cut the torn last line off journal.jsonl (21 bytes)" in out
    assert journal_kinds(session)[-1] == "finished" and not (session / QUARANTINE).exists()


def test_a_damaged_line_in_the_middle_rewinds_the_journal_to_it(session, capsys):
    lines = (session / "journal.jsonl").read_bytes().split(b"\n")
    lines[5] = b'{"event": "episode_saved", "round": 1, "ind'
    (session / "journal.jsonl").write_bytes(b"\n".join(lines))
    code, out = doctor(capsys, session)
    assert code == 1 and "journal.jsonl: line 6 is not valid JSON" in out
    assert ("repair: cut the journal back to before line 6; `aia resume` then redoes the work of line 6 and "
            "the 4 later") in out
    code, out = doctor(capsys, session, "--repair")
    assert code == 0
    assert journal_kinds(session) == ["created", "demo_saved", "demo_saved", "trained", "evaluated"]
    assert not (session / "episodes" / "r01_e00000.npz").exists()  # its event was dropped: moved aside


def test_a_missing_checkpoint_rewinds_to_its_training(session, capsys):
    (session / "checkpoints" / "round_00.safetensors").unlink()
    code, out = doctor(capsys, session)
    assert code == 1 and "checkpoints/round_00.safetensors: missing" in out
    assert ("repair: cut the journal back to before line 4; `aia resume` then redoes the round 0 checkpoint "
            "and the 6 later event(s)") in out
    assert main(["doctor", str(session), "--repair"]) == 0
    assert journal_kinds(session) == ["created", "demo_saved", "demo_saved"]


def test_a_damaged_checkpoint_is_found_by_its_checksum(session, capsys):
    path = session / "checkpoints" / "round_01.safetensors"
    data = bytearray(path.read_bytes())
    data[-10] ^= 0x01
    path.write_bytes(bytes(data))
    code, out = doctor(capsys, session)
    assert code == 1 and "round_01.safetensors: damaged checkpoint (its weights do not match the checksum" in out


def test_a_damaged_evaluation_drops_only_its_event_and_the_finished_mark(session, capsys):
    (session / "evals" / "round_01.json").write_text("{ not json")
    code, out = doctor(capsys, session)
    assert code == 1 and "evals/round_01.json: cannot be read (JSONDecodeError" in out
    assert "drop its journal line 9 and the finished mark: `aia resume` evaluates round 1 again" in out
    assert main(["doctor", str(session), "--repair"]) == 0
    assert journal_kinds(session)[-2:] == ["episode_saved", "trained"]
    assert (session / "episodes" / "r01_e00001.npz").exists()


def keep_an_evaluation_episode(session: Path) -> Path:
    """Round 1's evaluation as a session writes it now: its first episode kept for review."""
    from aia_engine.data.episode import save_episode
    from conftest import make_episode

    kept = session / "evals" / "round_01" / "episode_00000.npz"
    kept.parent.mkdir()
    episode = make_episode(seed=0)
    episode.info = {"evaluation": {"index": 0, "every": 1, "length": episode.length}, "round": 1}
    save_episode(episode, kept)
    lines = (session / "journal.jsonl").read_text().splitlines()
    evaluated = json.loads(lines[8])
    assert evaluated["event"] == "evaluated" and evaluated["round"] == 1
    lines[8] = json.dumps(evaluated | {"kept_episodes": 1}, sort_keys=True)
    (session / "journal.jsonl").write_text("\n".join(lines) + "\n")
    return kept


def test_a_damaged_kept_evaluation_episode_drops_its_evaluation(session, capsys):
    """The review plays a round's kept evaluation episodes: one that no longer loads is found,
    and repair has the round evaluated again (which writes it again), as for its record."""
    kept = keep_an_evaluation_episode(session)
    assert examine(session).healthy
    kept.write_bytes(kept.read_bytes()[:100])
    code, out = doctor(capsys, session)
    assert code == 1 and "evals/round_01/episode_00000.npz: damaged or not an episode file" in out
    assert ("move it to quarantine/ and drop its evaluation's journal line 9 and the finished mark: "
            "`aia resume` evaluates round 1 again") in out
    assert main(["doctor", str(session), "--repair"]) == 0
    assert journal_kinds(session)[-2:] == ["episode_saved", "trained"]
    assert not kept.exists() and not (session / "evals" / "round_01.json").exists()
    assert [p.name for p in (session / QUARANTINE).rglob("*.npz")] == ["episode_00000.npz"]
    code, out = doctor(capsys, session)
    assert code == 0, out


def test_a_repeated_event_keeps_its_first_line(session, capsys):
    lines = (session / "journal.jsonl").read_bytes().split(b"\n")
    lines.insert(7, lines[5])
    (session / "journal.jsonl").write_bytes(b"\n".join(lines))
    code, out = doctor(capsys, session)
    assert code == 1 and "journal.jsonl: line 8 repeats the event of line 6 (round 1 episode 0)" in out
    assert main(["doctor", str(session), "--repair"]) == 0
    assert journal_kinds(session).count("episode_saved") == 2 and examine(session).healthy


def test_orphans_and_unfinished_writes_go_to_quarantine(session, capsys):
    (session / "episodes" / "r02_e00000.npz").write_bytes(b"saved just before a crash")
    (session / "checkpoints" / "round_02.safetensors.tmp-4242").write_bytes(b"half")
    (session / "session.json.tmp-4243").write_bytes(b"{")
    code, out = doctor(capsys, session)
    assert code == 1 and "episodes/r02_e00000.npz: on disk but not in the journal" in out
    assert "checkpoints/round_02.safetensors.tmp-4242: an unfinished write (a crash while saving)" in out
    assert main(["doctor", str(session), "--repair"]) == 0
    quarantined = sorted(p.name for p in (session / QUARANTINE).rglob("*") if p.is_file())
    assert quarantined == ["r02_e00000.npz", "round_02.safetensors.tmp-4242", "session.json.tmp-4243"]
    assert len(journal_kinds(session)) == 10


def test_a_pre_training_state_left_after_round_0_was_trained_is_an_orphan(session, capsys):
    (session / "checkpoints" / "round_00.training.safetensors").write_bytes(b"left by a crash")
    code, out = doctor(capsys, session)
    assert code == 1 and "checkpoints/round_00.training.safetensors: on disk but not in the journal" in out


def test_a_stale_lock_is_reported_and_removed_on_repair(session, capsys):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    (session / "lock").write_text(json.dumps({"pid": int(dead.stdout), "host": os.uname().nodename, "started": 0}))
    code, out = doctor(capsys, session)
    assert code == 1 and f"lock: a stale lock left by process {int(dead.stdout)} on {os.uname().nodename}" in out
    assert (session / "lock").exists()
    code, out = doctor(capsys, session, "--repair")
    assert code == 0 and "removed the stale lock" in out and not (session / "lock").exists()


def test_a_session_being_written_is_only_read(session, capsys):
    (session / "episodes" / "r02_e00000.npz").write_bytes(b"orphan")
    with SessionLock(session):
        code, out = doctor(capsys, session)
        assert code == 1 and f"{session} is being written now by process {os.getpid()}" in out
        code, out = doctor(capsys, session, "--repair")
        assert code == 1 and f"is being written by process {os.getpid()}" in out
        assert (session / "episodes" / "r02_e00000.npz").exists()


@pytest.mark.parametrize("content, problem", [
    (None, "is not a session directory (no session.json)"),
    ("{ not json", "session.json is damaged (not valid JSON)"),
    (json.dumps({"schema": 7}), "was written with session schema 7"),
])
def test_a_bad_session_description_cannot_be_repaired_here(session, capsys, content, problem):
    if content is None:
        (session / "session.json").unlink()
    else:
        (session / "session.json").write_text(content)
    for args in ((session,), (session, "--repair")):
        code, out = doctor(capsys, *args)
        assert code == 1 and problem in out
        assert "cannot repair: session.json describes the session (task, method, seeds): restore it from a backup" in out


def test_what_is_not_a_session_is_refused(tmp_path, capsys):
    code, out = doctor(capsys, tmp_path)
    assert code == 1 and f"{tmp_path} is not a session directory (no session.json, no journal.jsonl)" in out
    code, out = doctor(capsys, tmp_path / "nowhere")
    assert code == 1 and "is not a directory" in out
    with pytest.raises(SystemExit) as info:
        main(["doctor"])
    assert info.value.code == 2


def test_resume_finishes_a_repaired_session(session, capsys):
    (session / "episodes" / "r01_e00001.npz").write_bytes(b"")
    assert main(["doctor", str(session), "--repair"]) == 0
    assert main(["resume", str(session)]) == 0
    assert journal_kinds(session)[-5:] == ["episode_saved", "episode_saved", "trained", "evaluated", "finished"]
    assert examine(session).healthy
