"""Episode files: round trip, and clear errors naming the file on every kind of damage."""

import json
import zipfile

import numpy as np
import pytest

from aia_engine.data.episode import (
    SCHEMA_VERSION,
    EpisodeFileError,
    episode_files,
    episode_path,
    load_episode,
    save_episode,
)
from conftest import make_episode


def assert_same(a, b):
    for name in ("frames", "scene_frames", "proprio", "actions", "source", "feedback", "stages"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.task, a.seed, a.stage_names, a.success, a.info) == (
        b.task, b.seed, b.stage_names, b.success, b.info,
    )


def test_round_trip(tmp_path, episode):
    path = episode_path(tmp_path, 3)
    save_episode(episode, path)
    assert path.name == "episode_00003.npz"
    assert_same(load_episode(path), episode)


def test_round_trip_without_scene_frames(tmp_path):
    ep = make_episode(scene=False)
    save_episode(ep, tmp_path / "episode_00000.npz")
    assert load_episode(tmp_path / "episode_00000.npz").scene_frames is None


def test_load_without_frames_keeps_labels(tmp_path, episode):
    save_episode(episode, tmp_path / "episode_00000.npz")
    light = load_episode(tmp_path / "episode_00000.npz", frames=False)
    np.testing.assert_array_equal(light.actions, episode.actions)
    assert light.scene_frames is None and not light.frames.any()


def test_save_leaves_no_temporary_files(tmp_path, episode):
    save_episode(episode, tmp_path / "episode_00000.npz")
    assert [p.name for p in tmp_path.iterdir()] == ["episode_00000.npz"]


def test_episode_files_sorted_and_ignores_temporaries(tmp_path, episode):
    for i in (2, 0, 1):
        save_episode(episode, episode_path(tmp_path, i))
    (tmp_path / "episode_00003.npz.tmp-123").write_bytes(b"partial")
    assert [p.name for p in episode_files(tmp_path)] == [
        "episode_00000.npz", "episode_00001.npz", "episode_00002.npz",
    ]


@pytest.mark.parametrize("keep", [0.0, 0.3, 0.9, 0.999])
def test_truncated_file_names_the_file(tmp_path, episode, keep):
    path = tmp_path / "episode_00000.npz"
    save_episode(episode, path)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(EpisodeFileError) as info:
        load_episode(path)
    assert str(path) in str(info.value)


def test_bit_flip_is_detected(tmp_path, episode):
    path = tmp_path / "episode_00000.npz"
    save_episode(episode, path)
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        member = zf.getinfo("frames.npy")
    # Flip a bit inside the compressed frames member (past its local header).
    data[member.header_offset + 200] ^= 0x10
    path.write_bytes(bytes(data))
    with pytest.raises(EpisodeFileError, match="episode_00000.npz"):
        load_episode(path)


def test_missing_file(tmp_path):
    with pytest.raises(EpisodeFileError, match="no such file"):
        load_episode(tmp_path / "episode_00009.npz")


def _rewrite(path, **replace):
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(replace)
    np.savez(path, **arrays)


def test_wrong_schema_version_is_refused(tmp_path, episode):
    path = tmp_path / "episode_00000.npz"
    save_episode(episode, path)
    header = episode.header() | {"schema": SCHEMA_VERSION + 1}
    _rewrite(path, header=np.frombuffer(json.dumps(header).encode(), np.uint8))
    with pytest.raises(EpisodeFileError, match="schema 2 is not supported"):
        load_episode(path)


def test_inconsistent_lengths_are_refused(tmp_path, episode):
    path = tmp_path / "episode_00000.npz"
    save_episode(episode, path)
    _rewrite(path, actions=episode.actions[:-1])
    with pytest.raises(EpisodeFileError, match="inconsistent episode: frames has shape"):
        load_episode(path)


def test_pickled_object_array_is_refused_without_running_it(tmp_path, episode):
    path = tmp_path / "episode_00000.npz"
    save_episode(episode, path)
    marker = tmp_path / "ran"

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["actions"] = np.array([Payload()], dtype=object)
    np.savez(path, **arrays)
    with pytest.raises(EpisodeFileError, match="episode_00000.npz"):
        load_episode(path)
    assert not marker.exists()


def test_not_a_zip(tmp_path):
    path = tmp_path / "episode_00000.npz"
    path.write_text("hello")
    with pytest.raises(EpisodeFileError, match="damaged or not an episode file"):
        load_episode(path)
