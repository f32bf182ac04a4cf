"""Property-based tests of the readers of files a crash, a disk or a person may have damaged:
whatever bytes an episode file or a journal holds, reading it gives the data or the project's
own error (which names the file), never another exception; and valid data round-trips."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aia_engine.data.doctor import examine
from aia_engine.data.episode import Episode, EpisodeFileError, load_episode, save_episode
from aia_engine.data.journal import Journal, JournalError, read_journal
from aia_engine.data.labels import Feedback, Source
from conftest import make_episode

FAST = settings(max_examples=60, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])



def episode_bytes(episode: Episode) -> bytes:
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "episode_00000.npz"
        save_episode(episode, path)
        return path.read_bytes()


VALID_BYTES = episode_bytes(make_episode(length=3, stages=2))


def read_episode_bytes(data: bytes, frames: bool = True):
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "episode_00000.npz"
        path.write_bytes(data)
        try:
            return load_episode(path, frames=frames)
        except EpisodeFileError as exc:
            assert str(path) in str(exc)
            return exc


def mutated(data: bytes, edits) -> bytes:
    raw = bytearray(data)
    for kind, position, value in edits:
        at = position % (len(raw) + 1)
        if kind == "flip" and raw:
            raw[at % len(raw)] ^= 1 << (value % 8)
        elif kind == "set" and raw:
            raw[at % len(raw)] = value
        elif kind == "insert":
            raw[at:at] = bytes([value])
        elif kind == "delete":
            del raw[at:at + 1 + value % 64]
        elif kind == "truncate":
            del raw[at:]
    return bytes(raw)


EDITS = st.lists(st.tuples(st.sampled_from(["flip", "set", "insert", "delete", "truncate"]),
                           st.integers(0, 10**6), st.integers(0, 255)), min_size=1, max_size=6)


@FAST
@given(st.binary(max_size=2000), st.booleans())
def test_any_bytes_read_as_an_episode_load_or_raise_episode_file_error(data, frames):
    assert isinstance(read_episode_bytes(data, frames), (Episode, EpisodeFileError))


@FAST
@given(st.sampled_from([b"PK\x03\x04", b"\x93NUMPY\x01\x00", b"\x80\x04\x95"]), st.binary(max_size=200), st.booleans())
def test_any_bytes_after_a_zip_npy_or_pickle_signature_load_or_raise_episode_file_error(magic, tail, frames):
    assert isinstance(read_episode_bytes(magic + tail, frames), (Episode, EpisodeFileError))


@settings(FAST, max_examples=150)
@given(EDITS, st.booleans())
def test_a_damaged_valid_episode_loads_or_raises_episode_file_error(edits, frames):
    result = read_episode_bytes(mutated(VALID_BYTES, edits), frames)
    assert isinstance(result, (Episode, EpisodeFileError))


@st.composite
def episodes(draw):
    length, stages = draw(st.integers(0, 4)), draw(st.integers(0, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    json_values = st.recursive(
        st.none() | st.booleans() | st.integers(-10**9, 10**9) | st.text(max_size=8),
        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
        max_leaves=6)
    return Episode(
        task=draw(st.text(max_size=12)),
        seed=draw(st.integers(0, 2**31 - 1)),
        frames=rng.integers(0, 256, (length, 128, 128, 3), dtype=np.uint8),
        scene_frames=rng.integers(0, 256, (length, 6, 8, 3), dtype=np.uint8) if draw(st.booleans()) else None,
        proprio=rng.normal(size=(length, 8)).astype(np.float32),
        actions=rng.normal(size=(length, 8)).astype(np.float32),
        source=rng.choice([int(s) for s in Source], length).astype(np.uint8),
        feedback=rng.choice([int(f) for f in Feedback], length).astype(np.uint8),
        stages=rng.random((length, stages)) < 0.5,
        stage_names=tuple(draw(st.lists(st.text(max_size=10), min_size=stages, max_size=stages))),
        success=draw(st.booleans()),
        info=draw(st.dictionaries(st.text(max_size=6), json_values, max_size=3)),
    )


@settings(FAST, max_examples=40)
@given(episodes())
def test_a_valid_episode_round_trips(episode):
    back = read_episode_bytes(episode_bytes(episode))
    for name in ("frames", "scene_frames", "proprio", "actions", "source", "feedback", "stages"):
        np.testing.assert_array_equal(getattr(back, name), getattr(episode, name), err_msg=name)
    assert (back.task, back.seed, back.stage_names, back.success, back.info) == (
        episode.task, episode.seed, episode.stage_names, episode.success, episode.info)


def read_journal_bytes(data: bytes):
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "journal.jsonl"
        path.write_bytes(data)
        try:
            return read_journal(path)
        except JournalError as exc:
            assert str(path) in str(exc)
            return exc


LINES = st.lists(st.one_of(
    st.binary(max_size=40),
    st.text(max_size=40).map(str.encode),
    st.builds(lambda e, r, i: json.dumps({"event": e, "round": r, "index": i}).encode(),
              st.sampled_from(["demo_saved", "episode_saved", "trained", "evaluated", "finished", "other"]),
              st.one_of(st.integers(-2, 3), st.text(max_size=2), st.none(), st.booleans()),
              st.one_of(st.integers(-2, 3), st.floats(allow_nan=True), st.lists(st.integers(), max_size=2))),
    st.just(b"[" * 3000), st.just(b"1" * 5000),
), max_size=8)


@FAST
@given(LINES, st.binary(max_size=30).filter(lambda b: b"\n" not in b))
def test_any_journal_reads_as_events_or_raises_journal_error(lines, tail):
    result = read_journal_bytes(b"\n".join(lines) + (b"\n" if lines else b"") + tail)
    if isinstance(result, JournalError):
        return
    assert result.torn_tail == tail and all(isinstance(e["event"], str) for e in result.events)


FIELD_VALUES = st.one_of(st.text(max_size=20), st.integers(), st.lists(st.booleans(), max_size=3))
events = st.lists(st.tuples(st.sampled_from(["created", "note", "finished"]),
                            st.dictionaries(st.sampled_from(["text", "value", "list"]), FIELD_VALUES, max_size=3)),
                  max_size=6)


@FAST
@given(events, st.binary(max_size=40).filter(lambda b: b"\n" not in b))
def test_appended_events_read_back_and_a_torn_tail_hides_nothing_committed(appended, torn):
    with tempfile.TemporaryDirectory() as directory:
        journal = Journal(Path(directory) / "journal.jsonl")
        written = [journal.append(kind, **fields) for kind, fields in appended]
        with open(journal.path, "ab") as f:
            f.write(torn)
        read = read_journal(journal.path)
        assert read.events == written and read.torn_tail == torn
        assert journal.repair() == bool(torn)
        assert read_journal(journal.path).events == written


@settings(FAST, max_examples=40)
@given(LINES, st.binary(max_size=30).filter(lambda b: b"\n" not in b))
def test_doctor_reports_on_any_journal_without_failing(lines, tail):
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory)
        (path / "journal.jsonl").write_bytes(b"\n".join(lines) + (b"\n" if lines else b"") + tail)
        exam = examine(path)
        assert any(f.file == "session.json" for f in exam.findings)  # there is none: reported, not raised
