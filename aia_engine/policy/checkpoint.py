"""Checkpoints: weights in safetensors (no pickle, nothing executable), config in its header.

One file, ``*.safetensors``. Its metadata holds ``aia_checkpoint``: JSON with the format
version, the network config, the normalisation statistics, free-form info (task, training
seeds, losses), so a checkpoint is self-describing and evaluation can keep its seeds disjoint
from the training seeds, and the SHA-256 of the tensor data (``tensors_sha256``), so a flipped
bit in the weights is found on load rather than run.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from safetensors import SafetensorError
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors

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
    unsigned = save_tensors(tensors, metadata={METADATA_KEY: json.dumps(header)})
    header["tensors_sha256"] = hashlib.sha256(_tensor_data(unsigned)).hexdigest()
    data = save_tensors(tensors, metadata={METADATA_KEY: json.dumps(header)})  # same tensor bytes
    write_bytes_atomic(Path(path), data)


def load_checkpoint(path: Path) -> Checkpoint:
    """Load a checkpoint; anything else (a pickle, a damaged file) raises ``CheckpointError``."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise CheckpointError(path, "no such checkpoint file") from None
    except IsADirectoryError:
        raise CheckpointError(path, "is a directory, not a checkpoint file") from None
    try:
        header = _read_header(raw)
        tensors = load_tensors(raw)
    except (SafetensorError, ValueError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(
            path, f"not an aia checkpoint (expected a .safetensors file written by aia: {exc})"
        ) from None
    digest = header.get("tensors_sha256")
    if digest is not None and digest != hashlib.sha256(_tensor_data(raw)).hexdigest():
        raise CheckpointError(
            path, "damaged checkpoint (its weights do not match the checksum written with them)"
        )
    if header.get("format") != FORMAT_VERSION:
        raise CheckpointError(
            path, f"checkpoint format {header.get('format')!r} is not supported (this version reads {FORMAT_VERSION})"
        )
    try:
        policy = ConvLSTMPolicy(PolicyConfig.from_dict(header["config"]))
        policy.load_state_dict(tensors, strict=True)
        proprio_norm = Normaliser.from_dict(header["proprio_norm"])
        action_norm = Normaliser.from_dict(header["action_norm"])
    except (KeyError, TypeError, RuntimeError, ValueError) as exc:
        raise CheckpointError(path, f"damaged checkpoint ({exc})") from None
    policy.eval()
    return Checkpoint(policy, proprio_norm, action_norm, header.get("info", {}))


def _read_header(raw: bytes) -> dict:
    """The aia metadata from a safetensors header (8-byte length, then JSON)."""
    if len(raw) < 8:
        raise ValueError("file too short")
    n = int.from_bytes(raw[:8], "little")
    if n <= 0 or n > len(raw) - 8 or n > 100_000_000:
        raise ValueError("no safetensors header")
    meta = json.loads(raw[8 : 8 + n].decode()).get("__metadata__") or {}
    if METADATA_KEY not in meta:
        raise ValueError("a safetensors file without aia metadata")
    return json.loads(meta[METADATA_KEY])


def _tensor_data(raw: bytes) -> bytes:
    """The tensor bytes of a safetensors file: everything after its header."""
    return raw[8 + int.from_bytes(raw[:8], "little") :]


def clone_policy(policy: ConvLSTMPolicy) -> ConvLSTMPolicy:
    """A copy of ``policy`` (for fine-tuning without touching the original)."""
    copy = ConvLSTMPolicy(policy.config)
    copy.load_state_dict({k: v.clone() for k, v in policy.state_dict().items()})
    return copy


