"""Training-data exports: robomimic HDF5 and LeRobot v3.0, read back and compared exactly with
the session's episode files; the output-path rules; the missing-writer message."""

import importlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aia_engine.cli import main
from aia_engine.data import dataset_export
from aia_engine.data.dataset_export import dataset_export_command
from aia_engine.data.episode import Episode, load_episode, save_episode
from aia_engine.data.export import ExportError
from aia_engine.data.labels import Feedback, Source
from aia_engine.data.session import Session, SessionSpec
from conftest import make_episode

A, T = Source.AGENT, Source.TEACHER
G, B, C, I = Feedback.GOOD, Feedback.BAD, Feedback.CORRECTION, Feedback.IDLE
TEACHING_SOURCE = [A, A, T, T, A, A]
TEACHING_FEEDBACK = [G, B, C, I, G, G]


def teaching_episode(seed: int, success: bool) -> Episode:
    """A synthetic teaching episode: agent, a take-over (one correction, one idle step), agent."""
    episode = make_episode(seed=seed, scene=True)
    episode.source = np.array(TEACHING_SOURCE, np.uint8)
    episode.feedback = np.array(TEACHING_FEEDBACK, np.uint8)
    episode.success = success
    return episode


@pytest.fixture
def session(tmp_path) -> Path:
    """Two demonstrations (no scene camera, as the loop records them), then two rounds of
    teaching episodes with scene frames, the second round's one a failure. No simulator."""
    spec = SessionSpec(task="push_button", method="aia", rounds=2, episodes_per_round=1,
                       initial_demos=2, name="synthetic")
    s = Session.create(tmp_path / "session", spec, {"name": "aia"}, {"name": "typical"})
    for i in range(2):
        demo = make_episode(seed=i, scene=False)
        save_episode(demo, s.demo_path(i))
        s.journal.append("demo_saved", index=i, file=f"episodes/demo_{i:05d}.npz", seed=i, length=6)
    for r in (1, 2):
        episode = teaching_episode(seed=10 + r, success=r == 1)
        save_episode(episode, s.episode_path(r, 0))
        s.journal.append("episode_saved", round=r, index=0, file=f"episodes/r{r:02d}_e00000.npz",
                         seed=10 + r, success=r == 1, length=6, stages=[1, 1, 1], interventions=1,
                         n_pos=3, n_neg=1, n_cor=1, f_cor=0.25)
    return s.path


FILES = ["episodes/demo_00000.npz", "episodes/demo_00001.npz", "episodes/r01_e00000.npz",
         "episodes/r02_e00000.npz"]


# -- robomimic -----------------------------------------------------------------------------


def test_robomimic_reads_back_with_the_documented_layout_frames_and_actions_exact(session, tmp_path):
    h5py = pytest.importorskip("h5py", reason="the robomimic export's test needs h5py (.[test])")
    out = tmp_path / "teaching.hdf5"
    message = dataset_export_command(session, "robomimic", out)
    assert message.startswith(f"wrote {out} (robomimic: 4 demos, 24 steps, wrist and scene cameras")
    with h5py.File(out, "r") as f:
        data = f["data"]
        assert sorted(data) == ["demo_0", "demo_1", "demo_2", "demo_3"]
        assert data.attrs["total"] == 24
        env_args = json.loads(data.attrs["env_args"])
        assert env_args["env_name"] == "push_button" and env_args["env_type"] == 2
        assert env_args["env_kwargs"]["scene_camera"] == [36, 48]
        for n, file in enumerate(FILES):
            episode = load_episode(session / file)
            demo = data[f"demo_{n}"]
            assert demo.attrs["num_samples"] == 6 and demo.attrs["file"] == file
            assert np.array_equal(demo["obs/robot0_eye_in_hand_image"][()], episode.frames)
            scene = demo["obs/agentview_image"][()]
            if episode.scene_frames is None:  # a demonstration: black frames, and said so
                assert scene.shape == (6, 36, 48, 3) and not scene.any()
                assert not demo.attrs["scene_recorded"]
            else:
                assert np.array_equal(scene, episode.scene_frames) and demo.attrs["scene_recorded"]
            assert np.array_equal(demo["obs/robot0_joint_pos"][()], episode.proprio[:, :7])
            assert np.array_equal(demo["obs/robot0_gripper_opening"][()], episode.proprio[:, 7:])
            assert demo["actions"].dtype == np.float32
            assert np.array_equal(demo["actions"][()], episode.actions)
            assert np.array_equal(demo["source"][()], episode.source)
            assert np.array_equal(demo["feedback"][()], episode.feedback)
            assert demo["dones"][()].tolist() == [0, 0, 0, 0, 0, 1]
            assert demo["rewards"][()].tolist() == [0, 0, 0, 0, 0, float(n != 3)]
        assert list(data["demo_2/source"][()]) == TEACHING_SOURCE
        masks = {name: [d.decode() for d in f[f"mask/{name}"][()]] for name in f["mask"]}
    assert masks == {
        "demonstrations": ["demo_0", "demo_1"],
        "teaching": ["demo_2", "demo_3"],
        "round_1": ["demo_2"],
        "round_2": ["demo_3"],
        "successful": ["demo_0", "demo_1", "demo_2"],
        "scene_camera": ["demo_2", "demo_3"],
    }


# -- LeRobot -------------------------------------------------------------------------------


def test_lerobot_reads_back_with_pyarrow_frames_and_actions_exact(session, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet", reason="the LeRobot export's test needs pyarrow (.[test])")
    import cv2

    out = tmp_path / "lerobot"
    message = dataset_export_command(session, "lerobot", out)
    assert message.startswith(f"wrote {out} (LeRobot dataset v3.0: 4 episodes, 24 frames at 20 fps")
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 20
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (4, 24, 1)
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    features = info["features"]
    assert features["observation.images.wrist"] == {
        "dtype": "image", "shape": [128, 128, 3], "names": ["height", "width", "channels"]}
    assert features["observation.images.scene"]["shape"] == [36, 48, 3]
    assert features["observation.state"]["shape"] == [8] and features["action"]["shape"] == [8]
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index",
                "complementary_info.is_intervention", "complementary_info.source",
                "complementary_info.feedback", "next.reward", "next.done"):
        assert features[key]["shape"] == [1], key

    data = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    assert data.column_names == list(features)  # every feature a column, in the table's order
    rows = data.to_pylist()
    episodes = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [e["session_file"] for e in episodes] == FILES
    for n, (file, meta) in enumerate(zip(FILES, episodes)):
        episode = load_episode(session / file)
        assert (meta["episode_index"], meta["length"], meta["tasks"]) == (n, 6, ["push button"])
        assert (meta["dataset_from_index"], meta["dataset_to_index"]) == (6 * n, 6 * n + 6)
        assert (meta["data/chunk_index"], meta["data/file_index"]) == (0, 0)
        assert meta["scene_recorded"] == (episode.scene_frames is not None)
        steps = rows[meta["dataset_from_index"]: meta["dataset_to_index"]]
        for t, step in enumerate(steps):
            wrist = cv2.imdecode(np.frombuffer(step["observation.images.wrist"]["bytes"], np.uint8),
                                 cv2.IMREAD_COLOR)[:, :, ::-1]
            assert np.array_equal(wrist, episode.frames[t])
            scene = cv2.imdecode(np.frombuffer(step["observation.images.scene"]["bytes"], np.uint8),
                                 cv2.IMREAD_COLOR)[:, :, ::-1]
            expected = episode.scene_frames[t] if episode.scene_frames is not None else 0
            assert np.array_equal(scene, np.broadcast_to(expected, (36, 48, 3)))
            assert np.array_equal(np.array(step["action"], np.float32), episode.actions[t])
            assert np.array_equal(np.array(step["observation.state"], np.float32), episode.proprio[t])
            assert step["complementary_info.source"] == episode.source[t]
            assert step["complementary_info.feedback"] == episode.feedback[t]
            assert step["complementary_info.is_intervention"] == float(episode.source[t] == T)
            assert (step["episode_index"], step["frame_index"], step["index"]) == (n, t, 6 * n + t)
            assert step["timestamp"] == np.float32(t / 20) and step["task_index"] == 0
            assert step["next.done"] == (t == 5)
            assert step["next.reward"] == float(t == 5 and episode.success)
    assert [r["complementary_info.is_intervention"] for r in rows[12:18]] == [0, 0, 1, 1, 0, 0]

    tasks = pq.read_table(out / "meta" / "tasks.parquet")
    assert tasks.to_pylist() == [{"task_index": 0, "task": "push button"}]
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    stats = json.loads((out / "meta" / "stats.json").read_text())
    actions = np.concatenate([load_episode(session / f).actions for f in FILES]).astype(np.float64)
    assert np.allclose(stats["action"]["mean"], actions.mean(axis=0))
    assert stats["action"]["count"] == [24]
    assert np.array(stats["observation.images.wrist"]["mean"]).shape == (3, 1, 1)


# -- pure parts ----------------------------------------------------------------------------


def test_image_stats_from_a_histogram_are_exact():
    from aia_engine.data.export_lerobot import image_histogram, image_stats

    frames = np.zeros((2, 1, 2, 3), np.uint8)
    frames[..., 0] = [[[0, 255]], [[51, 51]]]  # red channel: 0, 255, 51, 51
    frames[..., 1] = 102
    stats = image_stats(image_histogram(frames), frames=2)
    assert stats["min"].ravel().tolist() == [0.0, 0.4, 0.0]
    assert stats["max"].ravel().tolist() == [1.0, 0.4, 0.0]
    assert np.allclose(stats["mean"].ravel(), [(0 + 255 + 51 + 51) / 4 / 255, 0.4, 0.0])
    assert np.allclose(stats["std"].ravel()[1:], [0.0, 0.0])
    assert stats["q50"].ravel().tolist() == [0.2, 0.4, 0.0]  # inverted CDF: the 2nd of 4 values
    assert stats["count"].tolist() == [2] and stats["mean"].shape == (3, 1, 1)


def test_rewards_and_dones_mark_the_last_step():
    episode = make_episode(length=3)
    rewards, dones = dataset_export.rewards_and_dones(episode)
    assert rewards.tolist() == [0, 0, 1] and dones.tolist() == [False, False, True]
    episode.success = False
    assert dataset_export.rewards_and_dones(episode)[0].tolist() == [0, 0, 0]


# -- output paths, failures and the missing writer -----------------------------------------


@pytest.mark.parametrize("fmt, name", [("robomimic", "x.hdf5"), ("lerobot", "x")])
def test_an_existing_output_is_kept_unless_forced(session, tmp_path, capsys, fmt, name):
    pytest.importorskip(dataset_export.WRITER_LIBRARY[fmt], reason="needs the format's writer (.[test])")
    out = tmp_path / name
    assert main(["export", str(session), "--format", fmt, str(out)]) == 0
    before = sorted((p.relative_to(out), p.read_bytes()) for p in out.rglob("*") if p.is_file()) \
        if out.is_dir() else out.read_bytes()
    capsys.readouterr()
    assert main(["export", str(session), "--format", fmt, str(out)]) == 1
    err = capsys.readouterr().err
    assert "exists" in err and "--force" in err and "Traceback" not in err
    after = sorted((p.relative_to(out), p.read_bytes()) for p in out.rglob("*") if p.is_file()) \
        if out.is_dir() else out.read_bytes()
    assert after == before  # nothing overwritten
    assert main(["export", str(session), "--format", fmt, str(out), "--force"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["session", name])  # no temporaries


def test_force_never_replaces_a_directory_that_is_not_an_earlier_export(session, tmp_path, capsys):
    pytest.importorskip("pyarrow", reason="the LeRobot export needs pyarrow (.[test])")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    assert main(["export", str(session), "--format", "lerobot", str(mine), "--force"]) == 1
    assert "holds no earlier export" in capsys.readouterr().err
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["export", str(session), "--format", "lerobot", str(empty)]) == 0
    assert (empty / "meta" / "info.json").is_file()


@pytest.mark.parametrize("fmt, name", [("robomimic", "x.hdf5"), ("lerobot", "x")])
def test_a_failure_midway_leaves_no_output_and_no_temporary(session, tmp_path, monkeypatch, fmt, name):
    pytest.importorskip(dataset_export.WRITER_LIBRARY[fmt], reason="needs the format's writer (.[test])")
    writer = importlib.import_module(f"aia_engine.data.export_{fmt}")
    real = writer.load_session_episode

    def fail_on_the_last(session_, item):
        if item.file == FILES[-1]:  # three episodes are written by now
            raise ExportError(f"{item.file}: damaged")
        return real(session_, item)

    monkeypatch.setattr(writer, "load_session_episode", fail_on_the_last)
    with pytest.raises(ExportError, match="r02_e00000.npz: damaged"):
        dataset_export_command(session, fmt, tmp_path / name)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["session"]


def test_a_damaged_episode_file_is_named_with_the_remedy(session, tmp_path):
    pytest.importorskip("h5py", reason="the robomimic export needs h5py (.[test])")
    (session / FILES[2]).write_bytes(b"not a zip file")
    with pytest.raises(ExportError, match=r"r01_e00000.npz: damaged .* check the session with `aia doctor"):
        dataset_export_command(session, "robomimic", tmp_path / "x.hdf5")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["session"]


def test_an_episode_that_disagrees_with_its_journal_event_is_refused(session, tmp_path):
    pytest.importorskip("h5py", reason="the robomimic export needs h5py (.[test])")
    save_episode(make_episode(length=4, seed=1, scene=False), session / FILES[1])
    with pytest.raises(ExportError, match="demo_00001.npz: holds 4 steps, its journal event says 6"):
        dataset_export_command(session, "robomimic", tmp_path / "x.hdf5")
    assert not (tmp_path / "x.hdf5").exists()


def test_a_session_without_episodes_has_nothing_to_export(tmp_path):
    Session.create(tmp_path / "empty", SessionSpec(task="push_button", method="aia"), {}, {})
    with pytest.raises(ExportError, match="has no demonstrations or teaching episodes yet"):
        dataset_export_command(tmp_path / "empty", "robomimic", tmp_path / "x.hdf5")


@pytest.mark.parametrize("fmt, module", [("robomimic", "h5py"), ("lerobot", "pyarrow")])
def test_without_the_writer_the_command_says_what_to_install_and_exits_1(session, tmp_path, fmt, module):
    code = (
        f"import sys; sys.modules[{module!r}] = None  # as if not installed\n"
        "from aia_engine.cli import main\n"
        f"sys.exit(main(['export', {str(session)!r}, '--format', {fmt!r}, {str(tmp_path / 'out')!r}]))\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 1
    assert f"the {fmt} export needs {module}, which is not installed" in run.stderr
    assert f"pip install -e '.[{fmt}]'" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "out").exists()


def test_dest_may_follow_the_options_but_not_come_twice(session, tmp_path, capsys):
    pytest.importorskip("h5py", reason="the robomimic export needs h5py (.[test])")
    assert main(["export", str(session), "--format", "robomimic", str(tmp_path / "a.hdf5")]) == 0
    assert main(["export", str(session), str(tmp_path / "b.hdf5"), "--format", "robomimic"]) == 0
    assert (tmp_path / "a.hdf5").is_file() and (tmp_path / "b.hdf5").is_file()
    with pytest.raises(SystemExit) as exit_:
        main(["export", str(session), str(tmp_path / "c.hdf5"), "--out", str(tmp_path / "d.hdf5")])
    assert exit_.value.code == 2 and "not both" in capsys.readouterr().err


def test_an_unfinished_session_exports_its_journaled_episodes_only(session, tmp_path):
    h5py = pytest.importorskip("h5py", reason="the robomimic export needs h5py (.[test])")
    journal = session / "journal.jsonl"
    lines = journal.read_text().splitlines(keepends=True)
    journal.write_text("".join(lines[:-1]))  # round 2's episode is on disk, but not journaled
    assert (session / FILES[-1]).is_file()
    dataset_export_command(session, "robomimic", tmp_path / "x.hdf5")
    with h5py.File(tmp_path / "x.hdf5", "r") as f:
        assert [f[f"data/{d}"].attrs["file"] for d in sorted(f["data"])] == FILES[:3]
        assert "round_2" not in f["mask"]


def test_lerobot_dataset_loads_the_export(session, tmp_path):
    """LeRobot's own reader. lerobot is no extra of the studio: on Python 3.11 every release
    needs torch < 2.11 and the studio pins 2.13.0; lerobot[dataset] 0.7.1 accepts that torch on
    Python 3.12. The test runs wherever lerobot is installed."""
    reader = pytest.importorskip(
        "lerobot.datasets.lerobot_dataset",
        reason="lerobot is not installed (with torch 2.13 it needs Python >= 3.12)",
    )
    import torch

    dataset_export_command(session, "lerobot", tmp_path / "lerobot")
    loaded = reader.LeRobotDataset("aia/check", root=tmp_path / "lerobot")
    assert (loaded.num_episodes, loaded.num_frames, loaded.fps) == (4, 24, 20)
    for n, file in enumerate(FILES):
        episode = load_episode(session / file)
        for t in (0, 3, 5):
            item = loaded[6 * n + t]
            wrist = (item["observation.images.wrist"] * 255).round().to(torch.uint8).permute(1, 2, 0)
            assert np.array_equal(wrist.numpy(), episode.frames[t])
            assert np.array_equal(item["action"].numpy(), episode.actions[t])
            assert float(item["complementary_info.is_intervention"]) == float(episode.source[t] == T)
            assert item["task"] == "push button"
