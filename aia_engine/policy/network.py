"""The ConvLSTM policy: wrist image -> conv embedding, + proprioception -> LSTM -> action.

Three stride-2 convolutions take the 128x128 image to a 16x16 feature map, flattened (so the
embedding keeps *where* things are) and projected to ``embedding`` features; joined with the
normalised proprioception they feed an LSTM with 256 hidden units, whose output is the
normalised action (7 joint deltas + gripper).

The convolutions run in channels-last memory layout with ReLU: on this CPU (oneDNN, AVX2) that
trains the encoder about 3.5x faster than NCHW with ELU, for the same sizes (bench/train.py).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class PolicyConfig:
    channels: tuple[int, int, int] = (8, 16, 16)
    embedding: int = 128
    hidden: int = 256
    proprio_dim: int = 8
    action_dim: int = 8
    image_size: int = 128

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "PolicyConfig":
        data = dict(data)
        data["channels"] = tuple(data["channels"])
        return cls(**data)


class ConvEncoder(nn.Module):
    """uint8 images (N, 3, H, W) -> embeddings (N, E)."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        c1, c2, c3 = config.channels
        self.conv = nn.Sequential(
            nn.Conv2d(3, c1, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(c1, c2, 3, stride=2, padding=1), nn.ReLU(),
            nn.Conv2d(c2, c3, 3, stride=2, padding=1), nn.ReLU(),
        ).to(memory_format=torch.channels_last)
        side = config.image_size // 8
        self.project = nn.Sequential(nn.Flatten(), nn.Linear(c3 * side * side, config.embedding), nn.ReLU())

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = images.contiguous(memory_format=torch.channels_last).float().mul_(1.0 / 255.0).sub_(0.5)
        return self.project(self.conv(x))


class ConvLSTMPolicy(nn.Module):
    def __init__(self, config: PolicyConfig = PolicyConfig()) -> None:
        super().__init__()
        self.config = config
        self.encoder = ConvEncoder(config)
        self.lstm = nn.LSTM(config.embedding + config.proprio_dim, config.hidden, batch_first=True)
        self.head = nn.Linear(config.hidden, config.action_dim)

    def forward(
        self,
        images: torch.Tensor,
        proprio: torch.Tensor,
        state: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> tuple[torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
        """images (B, T, 3, H, W) uint8, proprio (B, T, P) normalised -> actions (B, T, A)."""
        b, t = images.shape[:2]
        features = self.encoder(images.reshape(b * t, *images.shape[2:])).reshape(b, t, -1)
        out, state = self.lstm(torch.cat([features, proprio], dim=-1), state)
        return self.head(out), state
