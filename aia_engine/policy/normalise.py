"""Per-dimension affine normalisation of proprioception and actions.

The statistics are computed from the training data and travel with the checkpoint. The gripper
command (last action dimension, +-1) is left as it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIN_STD = 1e-3


@dataclass(frozen=True)
class Normaliser:
    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, data: np.ndarray, keep_last: bool = False, weights: np.ndarray | None = None) -> "Normaliser":
        data = np.asarray(data, dtype=np.float64)
        w = np.ones(len(data)) if weights is None else np.asarray(weights, dtype=np.float64)
        if w.sum() <= 0:
            w = np.ones(len(data))
        mean = (data * w[:, None]).sum(0) / w.sum()
        std = np.sqrt(((data - mean) ** 2 * w[:, None]).sum(0) / w.sum())
        std = np.maximum(std, MIN_STD)
        if keep_last:
            mean[-1], std[-1] = 0.0, 1.0
        return cls(mean.astype(np.float32), std.astype(np.float32))

    def apply(self, x: np.ndarray) -> np.ndarray:
        return ((np.asarray(x, dtype=np.float32) - self.mean) / self.std).astype(np.float32)

    def invert(self, z: np.ndarray) -> np.ndarray:
        return (np.asarray(z, dtype=np.float32) * self.std + self.mean).astype(np.float32)

    def as_dict(self) -> dict:
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> "Normaliser":
        return cls(np.asarray(data["mean"], np.float32), np.asarray(data["std"], np.float32))
