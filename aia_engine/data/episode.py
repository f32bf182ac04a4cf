"""One episode per file: compressed NumPy arrays plus a JSON header, loaded without pickle.

Layout of ``episode_NNNNN.npz`` (schema 1), T = number of control steps:

    frames        (T, 128, 128, 3) uint8   wrist camera before each action
    scene_frames  (T, H, W, 3)     uint8   scene camera (optional, for review)
    proprio       (T, 8)           float32 7 joint angles + gripper opening
    actions       (T, 8)           float32 7 joint deltas + gripper command
    source        (T,)             uint8   labels.Source
    feedback      (T,)             uint8   labels.Feedback
    stages        (T, S)           bool    sub-stages reached so far, after each step
    header        (n,)             uint8   UTF-8 JSON: schema, task, seed, success, stage names,
                                           free-form ``info``

Each zip member carries a CRC, so truncation and bit flips are detected on load.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aia_engine.data.atomic import write_atomic
from aia_engine.data.safe_paths import NotRegularFileError, open_regular_file
from aia_engine.errors import AiaError

SCHEMA_VERSION = 1
ZIP_MAGIC = b"PK\x03\x04"
EPISODE_GLOB = "episode_*.npz"
ARRAYS = ("frames", "proprio", "actions", "source", "feedback", "stages")
DTYPES = {
    "frames": np.uint8,
    "scene_frames": np.uint8,
    "proprio": np.float32,
    "actions": np.float32,
    "source": np.uint8,
    "feedback": np.uint8,
    "stages": np.bool_,
}


class EpisodeFileError(AiaError):
    """An episode file that cannot be read; the message names the file and the problem."""

    def __init__(self, path: Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path, self.problem = Path(path), problem


@dataclass
class Episode:
    task: str
    seed: int
    frames: np.ndarray
    proprio: np.ndarray
    actions: np.ndarray
    source: np.ndarray
    feedback: np.ndarray
    stages: np.ndarray
    stage_names: tuple[str, ...]
    success: bool
    scene_frames: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in (*ARRAYS, "scene_frames"):
            value = getattr(self, name)
            if value is not None:
                setattr(self, name, np.ascontiguousarray(value, dtype=DTYPES[name]))
        problem = self.inconsistency()
        if problem:
            raise ValueError(problem)

    @property
    def length(self) -> int:
        return int(self.actions.shape[0])

    @property
    def stages_reached(self) -> np.ndarray:
        """Stages reached by the end of the episode."""
        if self.length == 0:
            return np.zeros(len(self.stage_names), dtype=bool)
        return self.stages[-1].copy()

    def inconsistency(self) -> str | None:
        t = self.length
        expected = {
            "frames": (t, 128, 128, 3),
            "proprio": (t, 8),
            "actions": (t, 8),
            "source": (t,),
            "feedback": (t,),
            "stages": (t, len(self.stage_names)),
        }
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                return f"{name} has shape {getattr(self, name).shape}, expected {shape}"
        if self.scene_frames is not None and (
            self.scene_frames.ndim != 4 or self.scene_frames.shape[0] != t
        ):
            return f"scene_frames has shape {self.scene_frames.shape}, expected ({t}, H, W, 3)"
        return None

    def header(self) -> dict:
        return {
            "schema": SCHEMA_VERSION,
            "task": self.task,
            "seed": int(self.seed),
            "success": bool(self.success),
            "length": self.length,
            "stage_names": list(self.stage_names),
            "info": self.info,
        }


def save_episode(episode: Episode, path: Path) -> None:
    """Write ``episode`` to ``path`` atomically."""
    arrays = {name: getattr(episode, name) for name in ARRAYS}
    if episode.scene_frames is not None:
        arrays["scene_frames"] = episode.scene_frames
    header = json.dumps(episode.header(), sort_keys=True).encode()
    arrays["header"] = np.frombuffer(header, dtype=np.uint8)
    write_atomic(Path(path), lambda f: np.savez_compressed(f, **arrays))


def load_episode(path: Path, frames: bool = True) -> Episode:
    """Read an episode; any damage raises ``EpisodeFileError`` naming the file.

    ``frames=False`` skips the images (much faster, for listings and metrics; their CRCs are
    not checked then).
    """
    path = Path(path)
    try:
        header, arrays, scene = _read_arrays(path, frames)
    except (EpisodeFileError, KeyboardInterrupt):
        raise
    except FileNotFoundError:
        raise EpisodeFileError(path, "no such file") from None
    except NotRegularFileError as exc:
        raise EpisodeFileError(path, f"is {exc.kind}, not an episode file") from None
    except Exception as exc:  # whatever a damaged or crafted file makes the zip and npy readers raise
        raise EpisodeFileError(path, f"damaged or not an episode file ({type(exc).__name__}: {exc})") from None
    for name, value in arrays.items():
        if value.dtype != DTYPES[name]:
            raise EpisodeFileError(path, f"{name} has dtype {value.dtype}, expected {np.dtype(DTYPES[name])}")
    try:
        episode = Episode(
            task=header["task"],
            seed=header["seed"],
            stage_names=tuple(header["stage_names"]),
            success=header["success"],
            scene_frames=scene,
            info=header.get("info", {}),
            **arrays,
        )
    except ValueError as exc:
        raise EpisodeFileError(path, f"inconsistent episode: {exc}") from None
    if header["length"] != episode.length:
        raise EpisodeFileError(
            path, f"inconsistent episode: its header says {header['length']} steps, its arrays hold {episode.length}"
        )
    return episode


def _read_arrays(path: Path, frames: bool) -> tuple[dict, dict, np.ndarray | None]:
    """The header, the label arrays and the scene frames of an episode file, read without pickle."""
    with open_regular_file(path) as f:  # a link, FIFO or device is refused before np.load opens it
        if f.read(len(ZIP_MAGIC)) != ZIP_MAGIC:
            raise EpisodeFileError(path, "damaged or not an episode file (not a zip archive of arrays)")
    with np.load(path, allow_pickle=False) as data:
        keys = set(data.files)
        if "header" not in keys:
            raise EpisodeFileError(path, "damaged or not an episode file (it has no header array)")
        header = _parse_header(path, data["header"])
        missing = [name for name in ARRAYS if name not in keys]
        if missing:
            raise EpisodeFileError(path, f"missing arrays: {', '.join(missing)}")
        arrays = {name: data[name] for name in ARRAYS if frames or name != "frames"}
        if not frames:
            arrays["frames"] = np.zeros((len(arrays["actions"]), 128, 128, 3), np.uint8)
        scene = data["scene_frames"] if frames and "scene_frames" in keys else None
    return header, arrays, scene


def _parse_header(path: Path, raw: np.ndarray) -> dict:
    if raw.dtype != np.uint8 or raw.ndim != 1:
        raise EpisodeFileError(path, "header is not UTF-8 JSON bytes")
    try:
        header = json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise EpisodeFileError(path, f"header is not valid JSON ({exc})") from None
    if not isinstance(header, dict):
        raise EpisodeFileError(path, "header is not a JSON object")
    schema = header.get("schema")
    if schema != SCHEMA_VERSION:
        raise EpisodeFileError(
            path,
            f"episode schema {schema!r} is not supported (this version reads schema "
            f"{SCHEMA_VERSION}); open it with the version of aia that wrote it",
        )
    required = {"task": str, "seed": int, "success": bool, "length": int, "stage_names": list}
    for key, kind in required.items():
        if not isinstance(header.get(key), kind):
            raise EpisodeFileError(path, f"header field {key!r} is missing or not a {kind.__name__}")
    return header


def episode_path(directory: Path, index: int) -> Path:
    return Path(directory) / f"episode_{index:05d}.npz"


def episode_files(directory: Path) -> list[Path]:
    """Episode files in ``directory`` in index order (unfinished ``.tmp-`` files don't match)."""
    return sorted(Path(directory).glob(EPISODE_GLOB))
