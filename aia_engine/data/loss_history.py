"""Each round's training loss per epoch, read from its checkpoint's header without torch.

Training records the loss of every epoch in the checkpoint it writes (``info.report.train_loss``
and ``val_loss`` in the ``aia_checkpoint`` metadata, aia_engine.policy.checkpoint); the journal's
``trained`` event keeps only the last. A safetensors file starts with an 8-byte little-endian
header length and that many bytes of JSON, so the history is read from those bytes alone: the
tensors are neither loaded nor checked here.
"""

from __future__ import annotations

import json
import math
import struct

from aia_engine.data.safe_paths import open_regular_file
from aia_engine.data.session import Session

METADATA_KEY = "aia_checkpoint"  # aia_engine.policy.checkpoint.METADATA_KEY (that module imports torch)
MAX_HEADER_BYTES = 100_000_000  # safetensors' own limit


def loss_history(session: Session, rounds: list[int]) -> list[dict]:
    """``[{"round", "train_loss": [...], "val_loss": [...]}]`` for each round whose checkpoint
    is readable; a loss that is not a finite number (a diverged epoch) is None."""
    history = []
    for round_ in rounds:
        report = _report(session, round_)
        if report is None:
            continue
        history.append(
            {
                "round": round_,
                "train_loss": _losses(report.get("train_loss")),
                "val_loss": _losses(report.get("val_loss")),
            }
        )
    return [h for h in history if h["train_loss"]]


def _report(session: Session, round_: int) -> dict | None:
    try:
        with open_regular_file(session.checkpoint_path(round_)) as f:  # a FIFO would hang open()
            size = struct.unpack("<Q", f.read(8))[0]
            if size > MAX_HEADER_BYTES:
                return None
            header = json.loads(f.read(size))
        info = json.loads(header["__metadata__"][METADATA_KEY])["info"]
        report = info["report"]
    except (OSError, struct.error, ValueError, KeyError, TypeError, RecursionError):
        return None
    return report if isinstance(report, dict) else None


def _losses(values) -> list[float | None]:
    if not isinstance(values, list):
        return []
    return [
        float(v)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        else None
        for v in values
    ]
