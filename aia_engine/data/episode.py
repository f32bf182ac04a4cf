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

Each zip member carries a CRC, so truncation and bit flips are detected on load. T is at most
``limits.MAX_EPISODE_STEPS`` (and S, H, W within their bounds there): the reader checks the zip's
directory and each array's .npy header before it inflates anything.
"""

from __future__ import annotations

import io
import json
import os
import struct
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aia_engine import limits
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
    """The header, the label arrays and the scene frames of an episode file, read without pickle.

    Nothing is inflated before the zip's directory and every array's .npy header were checked
    against the bounds in ``aia_engine.limits``: a small file that declares 40,000 steps of frames,
    or a zip bomb, is refused having cost a few kilobytes.
    """
    with open_regular_file(path) as f:  # a link, FIFO or device is refused before anything is read
        if f.read(len(ZIP_MAGIC)) != ZIP_MAGIC:
            raise EpisodeFileError(path, "damaged or not an episode file (not a zip archive of arrays)")
        _check_directory(path, f)
        with zipfile.ZipFile(f) as archive:
            members = {info.filename.removesuffix(".npy"): info for info in archive.infolist()
                       if info.filename.endswith(".npy")}
            if "header" not in members:
                raise EpisodeFileError(path, "damaged or not an episode file (it has no header array)")
            _check_layout(path, archive, members["header"], "header")
            header = _parse_header(path, _inflate(archive, members["header"]))
            missing = [name for name in ARRAYS if name not in members]
            if missing:
                raise EpisodeFileError(path, f"missing arrays: {', '.join(missing)}")
            for name in (*ARRAYS, "scene_frames"):
                if name in members:
                    _check_layout(path, archive, members[name], name)
            arrays = {name: _inflate(archive, members[name])
                      for name in ARRAYS if frames or name != "frames"}
            scene = None
            if frames and "scene_frames" in members:
                scene = _inflate(archive, members["scene_frames"])
    if not frames:
        arrays["frames"] = np.zeros((len(arrays["actions"]), 128, 128, 3), np.uint8)
    return header, arrays, scene


# The zip's end-of-central-directory record: signature, two disk numbers, the members on this disk
# and in all, the directory's size and offset, the comment's length.
END_RECORD = struct.Struct("<4s4H2LH")
END_SIGNATURE, ZIP64_LOCATOR = b"PK\x05\x06", b"PK\x06\x07"
DIRECTORY_ENTRY_BYTES = 256  # one member's entry in the central directory, name and extras included


def _check_directory(path: Path, f) -> None:
    """Refuse an archive whose directory declares more members than an episode has, before the zip
    reader builds a record for each: the end record is found as the zip reader finds it."""
    size = f.seek(0, os.SEEK_END)
    f.seek(max(0, size - (END_RECORD.size + 0xFFFF + 20)))
    tail = f.read()
    at = len(tail) - END_RECORD.size
    if not (tail[at : at + 4] == END_SIGNATURE and tail[-2:] == b"\0\0"):
        at = tail.rfind(END_SIGNATURE)
    if at < 0 or at + END_RECORD.size > len(tail):
        return  # no end record: the zip reader refuses the file
    members, directory_bytes = END_RECORD.unpack_from(tail, at)[4:6]
    zip64 = at >= 20 and tail[at - 20 : at - 16] == ZIP64_LOCATOR
    if zip64 or members > limits.MAX_EPISODE_MEMBERS \
            or directory_bytes > limits.MAX_EPISODE_MEMBERS * DIRECTORY_ENTRY_BYTES:
        raise EpisodeFileError(
            path, f"damaged or not an episode file (its zip directory declares {members} members in "
            f"{directory_bytes} bytes{', as ZIP64' if zip64 else ''}; an episode has at most "
            f"{limits.MAX_EPISODE_MEMBERS})",
        )


NPY_PREFIX_BYTES = 8  # magic and version
NPY_HEADER_BYTES = 4096  # the array header's text (np.save writes 128 bytes)


def _one(size: int) -> range:
    return range(size, size + 1)


def _up_to(bound: int) -> range:
    return range(bound + 1)


# The sizes each array may have, dimension by dimension: T steps, S stages, H x W scene pixels free
# up to their bounds, the rest fixed.
SHAPES = {
    "header": (_up_to(limits.MAX_EPISODE_HEADER_BYTES),),
    "frames": (_up_to(limits.MAX_EPISODE_STEPS), _one(128), _one(128), _one(3)),
    "scene_frames": (_up_to(limits.MAX_EPISODE_STEPS), _up_to(limits.MAX_SCENE_SIDE),
                     _up_to(limits.MAX_SCENE_SIDE), _one(3)),
    "proprio": (_up_to(limits.MAX_EPISODE_STEPS), _one(8)),
    "actions": (_up_to(limits.MAX_EPISODE_STEPS), _one(8)),
    "source": (_up_to(limits.MAX_EPISODE_STEPS),),
    "feedback": (_up_to(limits.MAX_EPISODE_STEPS),),
    "stages": (_up_to(limits.MAX_EPISODE_STEPS), _up_to(limits.MAX_STAGES)),
}


def _check_layout(path: Path, archive: zipfile.ZipFile, info: zipfile.ZipInfo, name: str) -> None:
    """Check one member's .npy header (dtype, shape) against the bounds, and the size the zip
    declares for it against its shape, inflating no more than the header."""
    dtype = np.dtype(np.uint8 if name == "header" else DTYPES[name])
    allowed = SHAPES[name]
    npy = np.lib.format
    with archive.open(info) as member:
        major, _ = npy.read_magic(member)
        if major not in (1, 2):
            raise EpisodeFileError(path, f"damaged or not an episode file ({name} is .npy version {major})")
        length_bytes = member.read(2 if major == 1 else 4)
        length = int.from_bytes(length_bytes, "little")
        if length > NPY_HEADER_BYTES:
            raise EpisodeFileError(
                path, f"damaged or not an episode file ({name}'s array header is {length} bytes)"
            )
        read_header = npy.read_array_header_1_0 if major == 1 else npy.read_array_header_2_0
        text = io.BytesIO(length_bytes + member.read(length))
        shape, _, found = read_header(text, max_header_size=NPY_HEADER_BYTES)
    if found.hasobject:
        raise EpisodeFileError(path, f"damaged or not an episode file ({name} is an array of objects, which "
                               "only unpickling reads)")
    if found != dtype:
        raise EpisodeFileError(path, f"{name} has dtype {found}, expected {dtype}")
    if len(shape) != len(allowed) or any(n not in r for n, r in zip(shape, allowed)):
        expected = ", ".join(str(r.start) if len(r) == 1 else f"at most {r[-1]}" for r in allowed)
        raise EpisodeFileError(
            path, f"{name} has shape {shape}, expected ({expected}): no task runs more than "
            f"{limits.MAX_EPISODE_STEPS} steps",
        )
    needed = NPY_PREFIX_BYTES + len(length_bytes) + length + int(np.prod(shape)) * dtype.itemsize
    if info.file_size != needed:
        raise EpisodeFileError(
            path, f"damaged or not an episode file ({name} declares {info.file_size} bytes, its "
            f"shape {shape} needs {needed})",
        )


def _inflate(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> np.ndarray:
    """One array whose layout was checked (the zip reader checks its CRC as it inflates it)."""
    with archive.open(info) as member:
        return np.lib.format.read_array(member, allow_pickle=False, max_header_size=NPY_HEADER_BYTES)


def _parse_header(path: Path, raw: np.ndarray) -> dict:
    """The JSON header (its layout, 1-D uint8, was checked before it was read)."""
    try:
        header = json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise EpisodeFileError(path, f"header is not valid JSON ({exc})") from None
    except RecursionError:
        raise EpisodeFileError(path, "header is not valid JSON (it nests deeper than any header)") from None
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
