"""Work a session can reuse: BC pre-training, the demonstrations it trains on and the
evaluation of its checkpoint (with the evaluation episodes it keeps for review), done before on
the same inputs.

Sessions that agree in everything that determines a piece of work get the same result, bit for
bit: demonstrations are seeded, training is seeded. So that work is kept once, under the user
cache directory (``platformdirs.user_cache_dir("aia-studio")``, or ``$AIA_CACHE_DIR``), keyed
by a hash of everything that determines it, and copied into each session that needs it (a
session never refers to the cache: it stays self-contained).

An entry is two files in ``CACHE/KIND/``: ``KEY.SHA.EXT`` (the content, named by its own
SHA-256) and ``KEY.json`` (what the key was made of, the content's file name and SHA-256). A
read checks the content against that hash; a missing, damaged or mismatching entry is a miss
(the caller does the work again and puts the result back, replacing it). Both files are
written atomically (a unique temporary file, fsynced, renamed), content first: a reader sees a
whole old entry or a whole new one, and two sessions putting the same key at once each leave a
complete entry. Writing the cache never fails a session: a full or read-only cache is a miss.
Deleting the cache directory is always safe.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
import torch

from aia_engine import __version__
from aia_engine.data.episode import ARRAYS
from aia_engine.data.locations import cache_dir
from aia_engine.policy.network import PolicyConfig

SCHEMA = 1
KEY_LENGTH = 32  # hex digits of the SHA-256 of the determinants: 128 bits
_KEY = re.compile(r"[0-9a-f]{%d}" % KEY_LENGTH)

# The source of the code that turns demonstrations into a round-0 checkpoint: a change in any
# of it changes the key, so an edited training routine never gets an old policy back.
PRETRAINING_CODE = ("policy/*.py", "aia/*.py", "teach/processing.py", "teach/methods.py", "data/episode.py")
# ... and of the code that records a demonstration (the task, its oracle, the simulator).
DEMONSTRATION_CODE = ("tasks/**/*.py", "sim/**/*.py", "teach/demos.py", "teach/recorder.py", "data/episode.py")
# ... and of the code that runs a policy on held-out scenes and sums up the outcomes.
EVALUATION_CODE = ("policy/*.py", "tasks/**/*.py", "sim/**/*.py", "data/seeds.py", "stats.py")
# ... and of the file an evaluation episode kept for review is written in.
KEPT_EPISODE_CODE = ("data/episode.py", "data/labels.py")


def digest(value: object) -> str:
    """A key: the SHA-256 of ``value`` as canonical JSON."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_LENGTH]


def code_digest(patterns: Sequence[str]) -> str:
    """The SHA-256 of the package's source files matching ``patterns`` (names and bytes)."""
    root = Path(__file__).resolve().parent.parent
    files = sorted({p for pattern in patterns for p in root.glob(pattern) if p.is_file()})
    h = hashlib.sha256()
    for path in files:
        h.update(path.relative_to(root).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


def versions(code: Sequence[str]) -> dict:
    return {"aia": __version__, "torch": torch.__version__, "numpy": np.__version__, "code": code_digest(code)}


def episodes_digest(episodes) -> str:
    """The SHA-256 of episodes' content: each one's header and every array's dtype, shape and
    bytes (not their files' bytes: a zip archive holds its write time)."""
    h = hashlib.sha256()
    for episode in episodes:
        h.update(json.dumps(episode.header(), sort_keys=True).encode())
        for name in (*ARRAYS, "scene_frames"):
            array = getattr(episode, name)
            if array is None:
                h.update(f"{name}:none".encode())
                continue
            array = np.ascontiguousarray(array)
            h.update(f"{name}:{array.dtype.str}:{array.shape}".encode())
            h.update(array.tobytes())
    return h.hexdigest()


def pretraining_determinants(demos, task: str, standardisation: dict, train: dict, updates: int) -> dict:
    """Everything a round-0 checkpoint depends on: the demonstrations' content, the task, the
    method's standardisation of them (AIA's differs from the baselines'), the training settings
    (seed and torch threads among them), the network and the versions of the code."""
    return {
        "schema": SCHEMA, "kind": "pretraining", "task": task, "demos": episodes_digest(demos),
        "standardisation": standardisation, "train": train, "pretrain_updates": updates,
        "network": PolicyConfig().as_dict(), "versions": versions(PRETRAINING_CODE),
    }


def demonstration_determinants(task: str, session_seed: int, index: int, count: int) -> dict:
    """Everything demonstration ``index`` of a session depends on: the task, the session's seed
    and number of demonstrations (a scene the oracle fails on is replaced by a later one, at a
    stride of ``count``), and the versions of the task, oracle and simulator code."""
    return {
        "schema": SCHEMA, "kind": "demonstration", "task": task, "seed": session_seed,
        "index": index, "count": count,
        "versions": {**versions(DEMONSTRATION_CODE), "pybullet": version("pybullet")},
    }


def evaluation_determinants(checkpoint, task: str, episodes: int, seed: int) -> dict:
    """Everything an evaluation depends on: the policy (its weights, normalisation and network,
    and the training seeds it keeps clear of), the task, the number of episodes and the seed
    of their scenes, and the code's versions (not the number of workers: the outcomes are the
    same with any)."""
    weights = hashlib.sha256()
    for name, tensor in sorted(checkpoint.policy.state_dict().items()):
        array = tensor.detach().contiguous().cpu().numpy()
        weights.update(f"{name}:{array.dtype.str}:{array.shape}".encode() + array.tobytes())
    return {
        "schema": SCHEMA, "kind": "evaluation", "task": task, "episodes": episodes, "seed": seed,
        "weights": weights.hexdigest(), "network": checkpoint.policy.config.as_dict(),
        "norms": [checkpoint.proprio_norm.as_dict(), checkpoint.action_norm.as_dict()],
        "training_seeds": sorted(checkpoint.training_seeds), "versions": versions(EVALUATION_CODE),
    }


def kept_episode_determinants(evaluation: dict, index: int, every: int) -> dict:
    """Everything kept evaluation episode ``index`` depends on: its evaluation's determinants
    (``evaluation_determinants``), the stride of the steps it keeps and the code of its file."""
    return {**evaluation, "kind": "kept_evaluation_episode", "index": index, "every": every,
            "file_code": code_digest(KEPT_EPISODE_CODE)}


@dataclass(frozen=True)
class Entry:
    key: str
    data: bytes
    meta: dict


@dataclass(frozen=True)
class Lookup:
    """What a read found: the entry, or why there is none usable (``problem`` is None for a
    plain miss, else what was wrong with the entry, which is then ignored)."""

    entry: Entry | None = None
    problem: str | None = None


class WorkCache:
    """Entries of one kind of work (``pretraining``, ``demonstrations``, ``evaluations``,
    ``evaluation_episodes``) under ``root``."""

    def __init__(self, kind: str, root: Path | None = None) -> None:
        self.directory = Path(root if root is not None else cache_dir()) / kind

    def _sidecar(self, key: str) -> Path:
        return self.directory / f"{key}.json"

    def get(self, key: str) -> Lookup:
        """The entry for ``key``, its content checked against the SHA-256 recorded with it."""
        if not _KEY.fullmatch(key):
            raise ValueError(f"not a cache key: {key!r}")
        try:
            text = self._sidecar(key).read_bytes()
        except FileNotFoundError:
            return Lookup()
        except OSError as exc:
            return Lookup(problem=f"cannot read it ({exc.strerror})")
        try:
            record = json.loads(text)
            name, expected, meta = record["file"], record["sha256"], record["meta"]
            if record["schema"] != SCHEMA or record["key"] != key or not isinstance(meta, dict):
                raise ValueError("another schema or key")
        except (ValueError, KeyError, TypeError):
            return Lookup(problem="its record is damaged")
        if not isinstance(name, str) or not re.fullmatch(rf"{key}\.[0-9a-f]{{16}}\.[a-z]+", name):
            return Lookup(problem="its record names a file outside the entry")
        try:
            data = (self.directory / name).read_bytes()
        except OSError:
            return Lookup(problem="its content file is missing or unreadable")
        if hashlib.sha256(data).hexdigest() != expected:
            return Lookup(problem="its content does not match the SHA-256 recorded beside it")
        return Lookup(Entry(key, data, meta))

    def put(self, key: str, data: bytes, suffix: str, meta: dict, determinants: dict) -> bool:
        """Keep ``data`` under ``key`` (replacing any entry); False where the cache cannot be
        written (the work is only not reused then)."""
        if not _KEY.fullmatch(key):
            raise ValueError(f"not a cache key: {key!r}")
        sha = hashlib.sha256(data).hexdigest()
        name = f"{key}.{sha[:16]}.{suffix}"
        record = {"schema": SCHEMA, "key": key, "file": name, "sha256": sha, "size": len(data),
                  "meta": meta, "determinants": determinants}
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            _write_atomic(self.directory / name, data)
            _write_atomic(self._sidecar(key), (json.dumps(record, indent=1) + "\n").encode())
        except OSError:
            return False
        return True


def _write_atomic(path: Path, data: bytes) -> None:
    """Write through a temporary file unique to this writer (process and thread), then rename."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
