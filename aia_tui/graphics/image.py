"""Image geometry of the camera views: fitting a picture into cells (resampling it is
aia_engine.render.pixels, which `aia tasks show` shares)."""

from __future__ import annotations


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
