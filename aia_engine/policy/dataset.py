"""Training data in one compact layout: all frames of all episodes in one uint8 tensor.

Frames stay uint8 (a quarter of float32's memory and bandwidth) and become float only inside
the network, for the frames of the batch at hand. Steps with weight 0 stay in the sequences
(the LSTM still sees them) but add nothing to the loss.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from aia_engine.data.episode import Episode
from aia_engine.policy.normalise import Normaliser


@dataclass
class Batch:
    images: torch.Tensor  # (B, T, 3, H, W) uint8, channels last in memory (a view of (B, T, H, W, 3))
    proprio: torch.Tensor  # (B, T, 8) normalised
    actions: torch.Tensor  # (B, T, 8) normalised targets
    weights: torch.Tensor  # (B, T); 0 on padding
    mask: torch.Tensor  # (B, T) bool: a real step, not padding

    @property
    def frames(self) -> int:
        return int(self.mask.sum())


class SequenceDataset:
    """Episodes with per-step training weights, padded into batches of whole sequences."""

    def __init__(
        self,
        episodes: Sequence[Episode],
        weights: Sequence[np.ndarray] | None = None,
        proprio_norm: Normaliser | None = None,
        action_norm: Normaliser | None = None,
    ) -> None:
        if not episodes:
            raise ValueError("no episodes to train on")
        if weights is None:
            weights = [np.ones(ep.length, np.float32) for ep in episodes]
        self.lengths = np.array([ep.length for ep in episodes])
        self.starts = np.concatenate([[0], np.cumsum(self.lengths)[:-1]])
        # (N, H, W, 3), as recorded: channels last is the layout the convolutions run in, so a
        # batch is one row copy per frame and never a transpose.
        self.frames = torch.from_numpy(np.concatenate([ep.frames for ep in episodes]))
        proprio = np.concatenate([ep.proprio for ep in episodes])
        actions = np.concatenate([ep.actions for ep in episodes])
        w = np.concatenate([np.asarray(x, np.float32) for x in weights])
        self.proprio_norm = proprio_norm or Normaliser.fit(proprio)
        self.action_norm = action_norm or Normaliser.fit(actions, keep_last=True, weights=w)
        self.proprio = torch.from_numpy(self.proprio_norm.apply(proprio))
        self.actions = torch.from_numpy(self.action_norm.apply(actions))
        self.weights = torch.from_numpy(w)

    def __len__(self) -> int:
        return len(self.lengths)

    @property
    def total_frames(self) -> int:
        return int(self.lengths.sum())

    def batch(self, indices: Sequence[int]) -> Batch:
        """Episodes ``indices`` padded to the longest of them."""
        t = int(self.lengths[list(indices)].max())
        steps = np.arange(t)
        rows = self.starts[list(indices), None] + np.minimum(steps, self.lengths[list(indices), None] - 1)
        valid = torch.from_numpy(steps[None, :] < self.lengths[list(indices), None])
        idx = torch.from_numpy(rows)
        # index_select copies whole frames (several times faster than indexing with idx).
        images = self.frames.index_select(0, idx.reshape(-1)).view(*rows.shape, *self.frames.shape[1:])
        return Batch(
            images=images.permute(0, 1, 4, 2, 3),
            proprio=self.proprio[idx],
            actions=self.actions[idx],
            weights=self.weights[idx] * valid,
            mask=valid,
        )

    def batches(self, batch_size: int, rng: np.random.Generator) -> Iterator[Batch]:
        """One epoch: episodes shuffled, grouped by similar length to limit padding."""
        order = rng.permutation(len(self))
        # Sort within windows of a few batches: similar lengths, still random.
        window = batch_size * 4
        for w0 in range(0, len(order), window):
            part = order[w0 : w0 + window]
            order[w0 : w0 + window] = part[np.argsort(self.lengths[part], kind="stable")]
        groups = [order[i : i + batch_size] for i in range(0, len(order), batch_size)]
        for g in rng.permutation(len(groups)):
            yield self.batch(groups[g])
