"""Image geometry shared by the encoders: fitting a picture into cells, and resampling."""

from __future__ import annotations

import numpy as np


def fit_cells(width: int, height: int, cols: int, rows: int, cell_aspect: float = 2.0) -> tuple[int, int]:
    """The largest (cols, rows) box of cells showing a ``width`` x ``height`` image undistorted.

    ``cell_aspect`` is a cell's height over its width (about 2 in most terminal fonts).
    """
    if cols < 1 or rows < 1:
        return 0, 0
    image_ratio = width / height  # columns per row at square pixels is image_ratio * cell_aspect
    fit_cols = min(cols, max(1, round(rows * image_ratio * cell_aspect)))
    fit_rows = min(rows, max(1, round(fit_cols / (image_ratio * cell_aspect))))
    return fit_cols, fit_rows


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
