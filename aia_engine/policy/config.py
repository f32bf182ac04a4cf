"""Training settings (kept free of torch so the command line parses quickly)."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 40
    batch_size: int = 8
    lr: float = 3e-4
    weight_decay: float = 3e-6
    grad_clip: float = 1.0
    augment_shift: int = 4  # pixels; 0 turns the augmentation off
    seed: int = 0
    threads: int = 2

    def as_dict(self) -> dict:
        return asdict(self)
