"""A training stopped part-way, kept so that it goes on where it stopped.

Pre-training at the protocol's budget takes the better part of an hour on 2 cores; a session
or sweep stopped in the middle of it would otherwise lose all of it. So every ``every_s``
seconds of training, and when a stop is asked for between epochs, the state is written: one
safetensors file (no pickle, nothing executable) with the policy's weights, Adam's moments and
step counts and the states of the three random generators (torch's, the augmentation's, the
batch order's), and in its header the epoch reached, the report so far and the key of the
training it belongs to. Resuming from it goes on bit for bit as the stopped training would have
(tests/test_resume.py). A state with another key (other data or settings), or one that cannot be
read, is not used: the training starts again, and says why.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load as load_tensors

from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.policy.checkpoint import CheckpointError, _read_file, _read_header, signed_safetensors, tensors_digest
from aia_engine.policy.network import ConvLSTMPolicy

FORMAT = "aia-training-state-1"
SAVE_EVERY_S = 120.0  # a stop loses at most this much training, for a write of a few MB
_ADAM_FIELDS = ("step", "exp_avg", "exp_avg_sq")


@dataclass
class Resume:
    """Where a training keeps its state, and the key it is kept under (the digest of what
    determines the training: its data, settings and code)."""

    path: Path
    key: str
    every_s: float = SAVE_EVERY_S


@dataclass
class Restored:
    epoch: int
    train_loss: list[float]
    val_loss: list[float]
    seconds: float
    frames: int


def save_state(
    resume: Resume, epoch: int, policy: ConvLSTMPolicy, optimiser: torch.optim.Adam,
    order: np.random.Generator, shifts: torch.Generator, report,
) -> None:
    """Write the state after ``epoch`` epochs (atomically: a reader sees the old state or the new)."""
    tensors = {f"policy.{name}": value.detach().contiguous() for name, value in policy.state_dict().items()}
    for index, state in optimiser.state_dict()["state"].items():
        for name in _ADAM_FIELDS:
            tensors[f"adam.{index}.{name}"] = state[name].detach().contiguous()
    tensors["rng.torch"] = torch.get_rng_state()
    tensors["rng.shifts"] = shifts.get_state()
    header = {
        "format": FORMAT, "key": resume.key, "epoch": epoch, "order": order.bit_generator.state,
        "train_loss": report.train_loss, "val_loss": report.val_loss,
        "seconds": report.seconds, "frames": report.frames,
    }
    write_bytes_atomic(Path(resume.path), signed_safetensors(tensors, header))


def restore_state(
    resume: Resume, policy: ConvLSTMPolicy, optimiser: torch.optim.Adam,
    order: np.random.Generator, shifts: torch.Generator,
) -> Restored | None:
    """Load the kept state into the training's objects; None when there is none. A state that
    is damaged or belongs to another training raises ``CheckpointError`` saying so, before
    anything is changed."""
    path = Path(resume.path)
    if not path.is_file():
        return None
    raw = _read_file(path)
    try:
        header = _read_header(raw)
        tensors = load_tensors(raw)
    except (SafetensorError, ValueError) as exc:
        raise CheckpointError(path, f"not a training state written by aia ({exc})") from None
    if header.get("format") != FORMAT:
        raise CheckpointError(path, f"not a training state of this version (format {str(header.get('format'))[:40]})")
    if header.get("key") != resume.key:
        raise CheckpointError(path, "the state of another training (other data, settings or code)")
    if header.get("tensors_sha256") != tensors_digest(raw):
        raise CheckpointError(path, "damaged training state (its tensors do not match their checksum)")
    try:
        weights = {name[len("policy."):]: value for name, value in tensors.items() if name.startswith("policy.")}
        ConvLSTMPolicy(policy.config).load_state_dict(weights, strict=True)  # every name and shape
        adam = optimiser.state_dict()
        parameters = dict(enumerate(policy.parameters()))
        adam["state"] = {
            index: {name: tensors[f"adam.{index}.{name}"] for name in _ADAM_FIELDS}
            for index in adam["param_groups"][0]["params"] if f"adam.{index}.step" in tensors
        }
        for index, state in adam["state"].items():
            for name in ("exp_avg", "exp_avg_sq"):
                if state[name].shape != parameters[index].shape:
                    raise ValueError(f"Adam's {name} of parameter {index} has the shape {tuple(state[name].shape)}")
        np.random.default_rng().bit_generator.state = header["order"]  # refused here if malformed
        for name in ("rng.torch", "rng.shifts"):
            if tensors[name].dtype != torch.uint8 or tensors[name].shape != torch.get_rng_state().shape:
                raise ValueError(f"{name} is not a generator's state")
        restored = Restored(
            epoch=int(header["epoch"]), train_loss=[float(x) for x in header["train_loss"]],
            val_loss=[float(x) for x in header["val_loss"]], seconds=float(header["seconds"]),
            frames=int(header["frames"]),
        )
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise CheckpointError(path, f"damaged training state ({str(exc)[:200]})") from None
    policy.load_state_dict(weights, strict=True)
    optimiser.load_state_dict(adam)
    order.bit_generator.state = header["order"]
    torch.set_rng_state(tensors["rng.torch"])
    shifts.set_state(tensors["rng.shifts"])
    return restored
