"""`aia export SESSION --format lerobot DIR`: the session's episodes as a LeRobot dataset
(codebase v3.0, the layout LeRobotDataset reads), written with pyarrow (the optional extra
``lerobot``).

    DIR/meta/info.json                        codebase_version, fps, features, totals, paths
    DIR/meta/stats.json                       per-feature min/max/mean/std/count/q01..q99
    DIR/meta/tasks.parquet                    the task's text, index 0
    DIR/meta/episodes/chunk-000/file-000.parquet   one row per episode: its frame range, data
                                              file, stats/..., and the session's figures
    DIR/data/chunk-000/file-NNN.parquet       one row per step (a new file past ~100 MB)

Per step: ``observation.images.wrist`` (and ``observation.images.scene`` when the session
recorded it, black in episodes that did not) as PNG images in the parquet (lossless: a frame
reads back exactly), ``observation.state`` (7 joint angles + gripper opening), ``action``,
``next.reward`` (1 on the last step of a success), ``next.done``, and the human-in-the-loop
labels under LeRobot's ``complementary_info.`` prefix: ``is_intervention`` (1.0 while the teacher
held control, the flag of LeRobot's human-in-the-loop recording), ``source`` (0 demo, 1 agent,
2 teacher) and ``feedback`` (0 good, 1 bad, 2 correction, 3 idle).

Field names follow LeRobot's dataset code (lerobot.datasets: utils.DatasetInfo, the writer's
episode metadata, constants.DEFAULT_FEATURES); images use the Hugging Face ``Image`` storage
(struct of bytes and path), as LeRobot's own writer embeds them.
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import cv2
import numpy as np

from aia_engine.data.dataset_export import (
    atomic_dir,
    load_session_episode,
    output_dir,
    require_writer,
    rewards_and_dones,
    scene_or_black,
    scene_shape,
    session_episodes,
)
from aia_engine.data.episode import Episode
from aia_engine.data.labels import Source
from aia_engine.data.session import Session
from aia_engine.text import visible

CODEBASE_VERSION = "v3.0"
FPS = 20  # the control rate, aia_engine.sim.world.CONTROL_HZ (that module imports pybullet)
ROBOT_TYPE = "panda"
CHUNKS_SIZE = 1000  # files per chunk directory
DATA_FILE_MB = 100  # a data file closes past this size
VIDEO_FILE_MB = 200  # LeRobot's default; no videos are written
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
WRIST, SCENE = "observation.images.wrist", "observation.images.scene"
JOINT_NAMES = [f"panda_joint{i}" for i in range(1, 8)]
INDEX_FEATURES = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def features(scene: tuple[int, int, int] | None) -> dict:
    """LeRobot's feature table: dtype, shape, names of every column."""
    image_names = ["height", "width", "channels"]
    table = {WRIST: {"dtype": "image", "shape": [128, 128, 3], "names": image_names}}
    if scene is not None:
        table[SCENE] = {"dtype": "image", "shape": list(scene), "names": image_names}
    table |= {
        "observation.state": {
            "dtype": "float32", "shape": [8], "names": [*JOINT_NAMES, "gripper_opening"],
        },
        "action": {
            "dtype": "float32", "shape": [8],
            "names": [f"delta_{j}" for j in JOINT_NAMES] + ["gripper"],
        },
        "next.reward": {"dtype": "float32", "shape": [1], "names": None},
        "next.done": {"dtype": "bool", "shape": [1], "names": None},
        "complementary_info.is_intervention": {
            "dtype": "float32", "shape": [1], "names": ["is_intervention"],
        },
        "complementary_info.source": {"dtype": "int64", "shape": [1], "names": ["source"]},
        "complementary_info.feedback": {"dtype": "int64", "shape": [1], "names": ["feedback"]},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }
    return table


def step_columns(episode: Episode, episode_index: int, first_index: int) -> dict[str, np.ndarray]:
    """Every non-image column of one episode, as arrays of the features' dtypes."""
    t = episode.length
    rewards, dones = rewards_and_dones(episode)
    return {
        "observation.state": episode.proprio,
        "action": episode.actions,
        "next.reward": rewards,
        "next.done": dones,
        "complementary_info.is_intervention": (episode.source == Source.TEACHER).astype(np.float32),
        "complementary_info.source": episode.source.astype(np.int64),
        "complementary_info.feedback": episode.feedback.astype(np.int64),
        "timestamp": (np.arange(t) / FPS).astype(np.float32),
        "frame_index": np.arange(t, dtype=np.int64),
        "episode_index": np.full(t, episode_index, np.int64),
        "index": np.arange(first_index, first_index + t, dtype=np.int64),
        "task_index": np.zeros(t, np.int64),
    }


def png(frame: np.ndarray) -> bytes:
    """An RGB frame as PNG bytes (OpenCV writes BGR)."""
    ok, encoded = cv2.imencode(".png", np.ascontiguousarray(frame[:, :, ::-1]))
    if not ok:
        raise ValueError("PNG encoding failed")
    return encoded.tobytes()


# -- statistics ----------------------------------------------------------------------------


def numeric_stats(values: np.ndarray) -> dict:
    """min, max, mean, std, count and quantiles per dimension, of (N, D) or (N,) values."""
    x = values.astype(np.float64).reshape(len(values), -1)
    stats = {
        "min": x.min(axis=0), "max": x.max(axis=0), "mean": x.mean(axis=0), "std": x.std(axis=0),
        "count": np.array([len(x)]),
    }
    for q in QUANTILES:
        stats[f"q{round(q * 100):02d}"] = np.quantile(x, q, axis=0, method="inverted_cdf")
    return stats


def image_histogram(frames: np.ndarray) -> np.ndarray:
    """Per-channel counts of each 0..255 value, (3, 256): all an image feature's stats need."""
    return np.stack([np.bincount(frames[..., c].ravel(), minlength=256) for c in range(3)])


def image_stats(histogram: np.ndarray, frames: int) -> dict:
    """LeRobot's image stats from a histogram: per channel, on pixels scaled to [0, 1],
    shaped (3, 1, 1)."""
    values = np.arange(256) / 255.0
    n = histogram.sum(axis=1)
    mean = histogram @ values / n
    std = np.sqrt(np.maximum(histogram @ values**2 / n - mean**2, 0.0))
    cdf = np.cumsum(histogram, axis=1)

    def per_channel(row_values) -> np.ndarray:
        return np.asarray(row_values, dtype=np.float64).reshape(3, 1, 1)

    stats = {
        "min": per_channel([values[np.flatnonzero(h)[0]] for h in histogram]),
        "max": per_channel([values[np.flatnonzero(h)[-1]] for h in histogram]),
        "mean": per_channel(mean),
        "std": per_channel(std),
        "count": np.array([frames]),
    }
    for q in QUANTILES:
        stats[f"q{round(q * 100):02d}"] = per_channel(
            [values[np.searchsorted(c, q * c[-1])] for c in cdf]
        )
    return stats


def _lists(stats: dict) -> dict:
    return {k: np.asarray(v).tolist() for k, v in stats.items()}


# -- writing -------------------------------------------------------------------------------


class DataFiles:
    """The data/ parquet files: episodes appended, one row group each, a new file past the
    size limit."""

    def __init__(self, root: Path, pq, schema) -> None:
        self.root, self.pq, self.schema = root, pq, schema
        self.chunk = self.file = 0
        self.writer = None
        self.bytes = 0

    def write(self, table, size: int) -> tuple[int, int]:
        if self.writer is not None and self.bytes + size > DATA_FILE_MB * 1024 * 1024:
            self.close()
            self.file += 1
            if self.file == CHUNKS_SIZE:
                self.chunk, self.file = self.chunk + 1, 0
        if self.writer is None:
            path = self.root / DATA_PATH.format(chunk_index=self.chunk, file_index=self.file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = self.pq.ParquetWriter(path, self.schema, compression="snappy")
            self.bytes = 0
        self.writer.write_table(table, row_group_size=max(1, table.num_rows))
        self.bytes += size
        return self.chunk, self.file

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None


def export_lerobot(session_path: Path, out: Path | None, force: bool) -> str:
    pa = require_writer("lerobot")
    pq = importlib.import_module("pyarrow.parquet")
    session = Session.open(session_path)
    episodes = session_episodes(session)
    scene = scene_shape(session, episodes)
    target = output_dir(session, out, "lerobot", force, marker="meta/info.json")
    table_features = features(scene)
    image_type = pa.struct([("bytes", pa.binary()), ("path", pa.string())])
    schema = pa.schema([(key, _arrow_type(pa, ft, image_type)) for key, ft in table_features.items()])
    task = session.spec.task.replace("_", " ")
    rows, histograms, numeric = [], {WRIST: 0, SCENE: 0}, {}
    frames = 0
    with atomic_dir(target) as root:
        files = DataFiles(root, pq, schema)
        try:
            for episode_index, item in enumerate(episodes):
                episode = load_session_episode(session, item)
                images = {WRIST: episode.frames}
                if scene is not None:
                    images[SCENE] = scene_or_black(episode, scene)
                columns = step_columns(episode, episode_index, frames)
                encoded = {key: [png(f) for f in images[key]] for key in images}
                table = _episode_table(pa, schema, table_features, columns, encoded)
                size = sum(len(b) for values in encoded.values() for b in values)
                chunk, file = files.write(table, size)
                episode_stats = {}
                for key, value in images.items():
                    histogram = image_histogram(value)
                    histograms[key] = histograms[key] + histogram
                    episode_stats[key] = image_stats(histogram, len(value))
                for key, value in columns.items():
                    numeric.setdefault(key, []).append(value)
                    episode_stats[key] = numeric_stats(value)
                rows.append(
                    _episode_row(item, episode, episode_index, frames, chunk, file, task, episode_stats)
                )
                frames += episode.length
        finally:
            files.close()
        stats = {key: image_stats(histograms[key], frames) for key in table_features if key in (WRIST, SCENE)}
        stats |= {key: numeric_stats(np.concatenate(v)) for key, v in numeric.items()}
        _write_episodes(pa, pq, root, rows)
        _write_tasks(pa, pq, root, task)
        _write_json(root / "meta" / "stats.json", {k: _lists(v) for k, v in stats.items()})
        _write_json(root / "meta" / "info.json", _info(table_features, len(episodes), frames))
    cameras = "wrist and scene cameras" if scene else "wrist camera"
    return visible(
        f"wrote {target} (LeRobot dataset {CODEBASE_VERSION}: {len(episodes)} episodes, "
        f"{frames} frames at {FPS} fps, {cameras}, task {task!r})"
    )


def _arrow_type(pa, feature: dict, image_type):
    kinds = {"float32": pa.float32(), "int64": pa.int64(), "bool": pa.bool_()}
    if feature["dtype"] == "image":
        return image_type
    if feature["shape"] == [1]:
        return kinds[feature["dtype"]]
    return pa.list_(kinds[feature["dtype"]], feature["shape"][0])  # a fixed-size list


def _episode_table(pa, schema, table_features: dict, columns: dict, encoded: dict):
    arrays = []
    for key, field in zip(table_features, schema):
        if key in encoded:
            names = [f"frame-{i:06d}.png" for i in range(len(encoded[key]))]
            arrays.append(
                pa.StructArray.from_arrays(
                    [pa.array(encoded[key], pa.binary()), pa.array(names, pa.string())],
                    fields=list(field.type),
                )
            )
        elif pa.types.is_fixed_size_list(field.type):
            flat = pa.array(columns[key].reshape(-1), field.type.value_type)
            arrays.append(pa.FixedSizeListArray.from_arrays(flat, field.type.list_size))
        else:
            arrays.append(pa.array(columns[key], field.type))
    return pa.Table.from_arrays(arrays, schema=schema)


def _episode_row(item, episode, episode_index, first, chunk, file, task, episode_stats) -> dict:
    row = {
        "episode_index": episode_index,
        "tasks": [task],
        "length": episode.length,
        "data/chunk_index": chunk,
        "data/file_index": file,
        "dataset_from_index": first,
        "dataset_to_index": first + episode.length,
        "meta/episodes/chunk_index": 0,
        "meta/episodes/file_index": 0,
    }
    for key, stats in episode_stats.items():
        for name, value in stats.items():
            row[f"stats/{key}/{name}"] = np.asarray(value).tolist()
    row |= {
        "session_kind": item.kind,
        "session_round": item.round,
        "session_episode": item.index,
        "session_file": item.file,
        "seed": int(episode.seed),
        "success": item.success,
        "interventions": item.interventions,
        "scene_recorded": episode.scene_frames is not None,
    }
    return row


def _write_episodes(pa, pq, root: Path, rows: list[dict]) -> None:
    path = root / EPISODES_PATH.format(chunk_index=0, file_index=0)
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist(rows)
    pq.write_table(table, path, compression="snappy")


def _write_tasks(pa, pq, root: Path, task: str) -> None:
    """meta/tasks.parquet as pandas writes a frame indexed by task (LeRobot reads it with
    pandas.read_parquet): the pandas metadata names ``task`` as the index."""
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "task", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    schema = pa.schema(
        [("task_index", pa.int64()), ("task", pa.string())],
        metadata={b"pandas": json.dumps(pandas_meta).encode()},
    )
    table = pa.Table.from_arrays([pa.array([0], pa.int64()), pa.array([task])], schema=schema)
    pq.write_table(table, root / "meta" / "tasks.parquet")


def _info(table_features: dict, episodes: int, frames: int) -> dict:
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": ROBOT_TYPE,
        "total_episodes": episodes,
        "total_frames": frames,
        "total_tasks": 1,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILE_MB,
        "video_files_size_in_mb": VIDEO_FILE_MB,
        "fps": FPS,
        "splits": {"train": f"0:{episodes}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": table_features,
    }


def _write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=4, allow_nan=False) + "\n")
