"""Half-block pictures as Textual strips, for the camera views; the encoding itself is
aia_engine.render.halfblock, which `aia tasks show` shares."""

from __future__ import annotations

import numpy as np
from textual.strip import Strip

from aia_engine.render import halfblock


class HalfBlockEncoder(halfblock.HalfBlockEncoder):
    """The shared encoder, its lines as strips (one encoder per camera thread)."""

    def encode(self, rgb: np.ndarray, cols: int, rows: int) -> list[Strip]:
        """``rgb`` (H, W, 3) uint8 as ``rows`` strips of ``cols`` cells."""
        return [Strip(line, cols) for line in self.lines(rgb, cols, rows)]
