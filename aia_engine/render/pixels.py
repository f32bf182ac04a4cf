"""Resampling an RGB frame to the pixels a terminal picture shows (half-block cells, sixel)."""

from __future__ import annotations

import numpy as np


def _resize_axis(image: np.ndarray, size: int, axis: int) -> np.ndarray:
    """Area-average down, or repeat pixels up, along one axis (no BLAS: it shares the CPU badly)."""
    n = image.shape[axis]
    if size == n:
        return image
    if size > n:
        return np.take(image, (np.arange(size) * n) // size, axis=axis)
    edges = (np.arange(size + 1) * n) // size
    shape = [1] * image.ndim
    shape[axis] = size
    return np.add.reduceat(image, edges[:-1], axis=axis) / np.diff(edges).reshape(shape)


def resample(rgb: np.ndarray, height: int, width: int) -> np.ndarray:
    """``rgb`` (H, W, 3) uint8 resized to (height, width, 3): area average down, nearest up."""
    if rgb.shape[:2] == (height, width):
        return rgb
    image = _resize_axis(_resize_axis(rgb.astype(np.float32), height, 0), width, 1)
    return np.clip(image + 0.5, 0, 255).astype(np.uint8)
