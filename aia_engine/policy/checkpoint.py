"""Checkpoints: weights in safetensors (no pickle, nothing executable), config in its header.

One file, ``*.safetensors``. Its metadata holds ``aia_checkpoint``: JSON with the format
version, the network config, the normalisation statistics, free-form info (task, training
seeds, losses), so a checkpoint is self-describing and evaluation can keep its seeds disjoint
from the training seeds, and the SHA-256 of the tensor data (``tensors_sha256``), so a flipped
bit in the weights is found on load rather than run. Loading checks every size, depth and type
in the header against ``aia_engine.limits`` before it allocates more than the file's own bytes.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors

from aia_engine import limits
from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.errors import AiaError
from aia_engine.policy.network import ConvLSTMPolicy, PolicyConfig
from aia_engine.policy.normalise import Normaliser

FORMAT_VERSION = 1
METADATA_KEY = "aia_checkpoint"


class CheckpointError(AiaError):
    def __init__(self, path: Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path, self.problem = Path(path), problem


@dataclass
class Checkpoint:
    policy: ConvLSTMPolicy
    proprio_norm: Normaliser
    action_norm: Normaliser
    info: dict = field(default_factory=dict)

    @property
    def training_seeds(self) -> set[int]:
        return {int(s) for s in self.info.get("training_seeds", [])}


def save_checkpoint(checkpoint: Checkpoint, path: Path) -> None:
    header = {
        "format": FORMAT_VERSION,
        "config": checkpoint.policy.config.as_dict(),
        "proprio_norm": checkpoint.proprio_norm.as_dict(),
        "action_norm": checkpoint.action_norm.as_dict(),
        "info": checkpoint.info,
    }
    tensors = {k: v.detach().contiguous() for k, v in checkpoint.policy.state_dict().items()}
    write_bytes_atomic(Path(path), signed_safetensors(tensors, header))


def signed_safetensors(tensors: dict, header: dict) -> bytes:
    """A safetensors file of ``tensors`` with ``header`` as its aia metadata, and in it the
    SHA-256 of the tensor bytes (``tensors_sha256``), so a flipped bit is found on load."""
    unsigned = save_tensors(tensors, metadata={METADATA_KEY: json.dumps(header)})
    signed = {**header, "tensors_sha256": tensors_digest(unsigned)}
    return save_tensors(tensors, metadata={METADATA_KEY: json.dumps(signed)})  # same tensor bytes


def tensors_digest(raw: bytes) -> str:
    """The SHA-256 of a safetensors file's tensor bytes (everything after its header)."""
    return hashlib.sha256(_tensor_data(raw)).hexdigest()


def load_checkpoint(path: Path) -> Checkpoint:
    """Load a checkpoint; anything else (a pickle, a damaged or crafted file) raises
    ``CheckpointError`` naming the file, before more memory than the file's own is allocated."""
    path = Path(path)
    raw = _read_file(path)
    try:
        header = _read_header(raw)
        tensors = load_tensors(raw)
    except (SafetensorError, ValueError) as exc:  # JSON and UTF-8 errors are ValueErrors
        raise CheckpointError(
            path, f"not an aia checkpoint (expected a .safetensors file written by aia: {exc})"
        ) from None
    digest = header.get("tensors_sha256")
    if digest is not None and digest != tensors_digest(raw):
        raise CheckpointError(
            path, "damaged checkpoint (its weights do not match the checksum written with them)"
        )
    if header.get("format") != FORMAT_VERSION:
        raise CheckpointError(
            path, f"checkpoint format {repr(header.get('format'))[:40]} is not supported (this version reads "
            f"{FORMAT_VERSION})"
        )
    try:
        config = _policy_config(header.get("config"))
        _check_shapes(config, tensors)
        policy = ConvLSTMPolicy(config)
        policy.load_state_dict(tensors, strict=True)
        proprio_norm = _normaliser(header.get("proprio_norm"), config.proprio_dim, "proprio_norm")
        action_norm = _normaliser(header.get("action_norm"), config.action_dim, "action_norm")
        info = _info(header.get("info", {}))
    except (TypeError, RuntimeError, ValueError) as exc:
        raise CheckpointError(path, f"damaged checkpoint ({exc})") from None
    policy.eval()
    return Checkpoint(policy, proprio_norm, action_norm, info)


def _read_file(path: Path) -> bytes:
    """The whole file, refused unread when it is larger than any checkpoint."""
    try:
        with open(path, "rb") as f:
            too_large = os.fstat(f.fileno()).st_size > limits.MAX_CHECKPOINT_BYTES
            raw = b"" if too_large else f.read(limits.MAX_CHECKPOINT_BYTES + 1)
    except FileNotFoundError:
        raise CheckpointError(path, "no such checkpoint file") from None
    except IsADirectoryError:
        raise CheckpointError(path, "is a directory, not a checkpoint file") from None
    except OSError as exc:
        raise CheckpointError(path, f"cannot be read ({exc.strerror or exc})") from None
    if too_large or len(raw) > limits.MAX_CHECKPOINT_BYTES:
        raise CheckpointError(
            path, f"not an aia checkpoint (larger than any: at most {limits.MAX_CHECKPOINT_BYTES >> 20} MiB)"
        )
    return raw


def _read_header(raw: bytes) -> dict:
    """The aia metadata from a safetensors header (8-byte length, then JSON), type-checked."""
    if len(raw) < 8:
        raise ValueError("file too short")
    n = int.from_bytes(raw[:8], "little")
    if n <= 0 or n > len(raw) - 8:
        raise ValueError("no safetensors header")
    if n > limits.MAX_CHECKPOINT_HEADER_BYTES:
        raise ValueError(
            f"its header declares {n} bytes, more than the {limits.MAX_CHECKPOINT_HEADER_BYTES} of any checkpoint"
        )
    header = _bounded_json(raw[8 : 8 + n].decode(), "header")
    if not isinstance(header, dict):
        raise ValueError("its header is not a JSON object")
    meta = header.get("__metadata__") or {}
    if not isinstance(meta, dict):
        raise ValueError("its __metadata__ is not a JSON object")
    if METADATA_KEY not in meta:
        raise ValueError("a safetensors file without aia metadata")
    if not isinstance(meta[METADATA_KEY], str):
        raise ValueError(f"its {METADATA_KEY} metadata is not text")
    value = _bounded_json(meta[METADATA_KEY], f"{METADATA_KEY} metadata")
    if not isinstance(value, dict):
        raise ValueError(f"its {METADATA_KEY} metadata is not a JSON object")
    return value


def _bounded_json(text: str, what: str):
    """JSON that nests at most ``limits.MAX_JSON_DEPTH`` deep and holds finite numbers only.

    The decoder recurses once per level, so a deeper document is refused as soon as the
    interpreter's own depth runs out (its RecursionError is caught) or, below that, by the
    walk after parsing; nothing later recurses into what was loaded.
    """
    try:
        value = json.loads(text, parse_float=_finite_float, parse_constant=_refuse_constant)
    except RecursionError:
        value = None
        depth = f"more than {sys.getrecursionlimit()}"
    else:
        depth = _depth(value)
    if value is None or depth > limits.MAX_JSON_DEPTH:
        raise ValueError(
            f"its {what} nests {depth} levels deep, more than the {limits.MAX_JSON_DEPTH} of any checkpoint"
        )
    return value


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text[:20]} is not a finite number")
    return value


def _refuse_constant(text: str):
    raise ValueError(f"{text} is not a number JSON allows")


def _depth(value) -> int:
    """How deep lists and objects nest in ``value`` (an iterative walk: no recursion limit)."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (dict, list)):
            deepest = max(deepest, depth)
            if deepest > limits.MAX_JSON_DEPTH:
                break
            stack.extend((child, depth + 1) for child in (item.values() if isinstance(item, dict) else item))
    return deepest


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _policy_config(data) -> PolicyConfig:
    """The network config, every size a whole number within ``limits.MAX_NETWORK_WIDTH``."""
    if not isinstance(data, dict):
        raise ValueError("its config is not a JSON object")
    fields = set(PolicyConfig.__dataclass_fields__)
    if set(data) != fields:
        raise ValueError(f"its config has the fields {sorted(data)[:10]}, expected {sorted(fields)}")
    sizes = dict(data)
    channels = sizes.pop("channels")
    if not (isinstance(channels, list) and len(channels) == 3):
        raise ValueError("its config's channels are not 3 numbers")
    for name, value in [*(("channels", c) for c in channels), *sizes.items()]:
        if not (_is_int(value) and 1 <= value <= limits.MAX_NETWORK_WIDTH):
            raise ValueError(
                f"its config's {name} is {str(value)[:20]}, not a whole number from 1 to {limits.MAX_NETWORK_WIDTH}"
            )
    return PolicyConfig.from_dict(data)


def _check_shapes(config: PolicyConfig, tensors: dict) -> None:
    """The file's tensors are the ones ``config`` builds: compared on the meta device, so a config
    that would allocate more than the file holds is refused before anything is allocated."""
    with torch.device("meta"):
        expected = {k: tuple(v.shape) for k, v in ConvLSTMPolicy(config).state_dict().items()}
    found = {k: tuple(v.shape) for k, v in tensors.items()}
    if found != expected:
        wrong = sorted(k for k in expected.keys() | found.keys() if expected.get(k) != found.get(k))
        raise ValueError(f"its weights do not fit its config: {', '.join(wrong[:5])}")


def _normaliser(data, dim: int, what: str) -> Normaliser:
    if not (isinstance(data, dict) and all(isinstance(data.get(k), list) for k in ("mean", "std"))):
        raise ValueError(f"its {what} is not an object of mean and std lists")
    norm = Normaliser.from_dict(data)
    if norm.mean.shape != (dim,) or norm.std.shape != (dim,):
        raise ValueError(f"its {what} does not have {dim} dimensions")
    if not (np.isfinite(norm.mean).all() and np.isfinite(norm.std).all() and (norm.std > 0).all()):
        raise ValueError(f"its {what} holds a non-finite mean or a std that is not positive")
    return norm


def _info(info) -> dict:
    """Free-form info, but for what the studio reads from it: the task and the training seeds."""
    if not isinstance(info, dict):
        raise ValueError("its info is not a JSON object")
    if not isinstance(info.get("task", ""), str):
        raise ValueError("its info's task is not a name")
    seeds = info.get("training_seeds", [])
    if not (isinstance(seeds, list) and all(_is_int(s) and 0 <= s <= limits.MAX_SEED for s in seeds)):
        raise ValueError(f"its info's training_seeds are not a list of seeds from 0 to {limits.MAX_SEED}")
    return info


def _tensor_data(raw: bytes) -> bytes:
    """The tensor bytes of a safetensors file: everything after its header."""
    return raw[8 + int.from_bytes(raw[:8], "little") :]


def clone_policy(policy: ConvLSTMPolicy) -> ConvLSTMPolicy:
    """A copy of ``policy`` (for fine-tuning without touching the original)."""
    copy = ConvLSTMPolicy(policy.config)
    copy.load_state_dict({k: v.clone() for k, v in policy.state_dict().items()})
    return copy


