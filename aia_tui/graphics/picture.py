"""A frame encoded for one graphics mode, and the per-camera encoder with its cache."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable
from dataclasses import dataclass
from itertools import count

import numpy as np
from textual.strip import Strip

from aia_engine.errors import AiaError
from aia_tui.graphics.halfblock import HalfBlockEncoder
from aia_tui.graphics.image import fit_cells
from aia_tui.graphics.kitty import encode_kitty
from aia_tui.graphics.sixel import encode_sixel

MODES = ("auto", "halfblock", "sixel", "kitty")
PIXEL_MODES = ("sixel", "kitty")
_image_ids = count(0x5A1A0001)


class UnknownGraphicsError(AiaError):
    def __init__(self, name: str) -> None:
        super().__init__(f"unknown graphics mode {name!r}; valid modes: {', '.join(MODES)}")


def check_mode(name: str) -> str:
    if name not in MODES:
        raise UnknownGraphicsError(name)
    return name


@dataclass(frozen=True)
class Picture:
    """What a camera widget paints: half-block strips, or a pixel-graphics escape sequence
    drawn at the picture's top-left cell over ``cols`` x ``rows`` blank cells."""

    mode: str
    cols: int
    rows: int
    strips: tuple[Strip, ...] = ()
    escape: str = ""


class FrameEncoder:
    """Encodes one camera's frames in one mode; remembers recent results by key.

    The cache serves a repeated frame (pause, scrubbing back and forth in review, a resize
    back) without encoding it again.
    """

    def __init__(
        self, mode: str = "halfblock", palette: str = "truecolor", cell_px: tuple[int, int] = (10, 20),
        cache_size: int = 128,
    ) -> None:
        if mode not in MODES or mode == "auto":
            raise UnknownGraphicsError(mode)
        self.mode, self.cell_px = mode, cell_px
        self.halfblock = HalfBlockEncoder(palette)
        self.image_id = next(_image_ids)
        self._cache: OrderedDict[Hashable, Picture] = OrderedDict()
        self._cache_size = cache_size

    @property
    def cell_aspect(self) -> float:
        width, height = self.cell_px
        return height / width if self.mode in PIXEL_MODES else 2.0

    def fit(self, width: int, height: int, cols: int, rows: int) -> tuple[int, int]:
        return fit_cells(width, height, cols, rows, self.cell_aspect)

    def encode(self, rgb: np.ndarray, cols: int, rows: int, key: Hashable | None = None) -> Picture:
        """``rgb`` fitted into a ``cols`` x ``rows`` box of cells (aspect kept)."""
        height, width, _ = rgb.shape
        fit_cols, fit_rows = self.fit(width, height, cols, rows)
        cache_key = None if key is None else (key, fit_cols, fit_rows)
        if cache_key is not None and cache_key in self._cache:
            self._cache.move_to_end(cache_key)
            return self._cache[cache_key]
        if fit_cols == 0:
            picture = Picture(self.mode, 0, 0)
        elif self.mode == "halfblock":
            picture = Picture(self.mode, fit_cols, fit_rows, tuple(self.halfblock.encode(rgb, fit_cols, fit_rows)))
        elif self.mode == "sixel":
            cell_w, cell_h = self.cell_px
            picture = Picture(self.mode, fit_cols, fit_rows, escape=encode_sixel(rgb, fit_cols * cell_w, fit_rows * cell_h))
        else:
            picture = Picture(self.mode, fit_cols, fit_rows, escape=encode_kitty(rgb, fit_cols, fit_rows, self.image_id))
        if cache_key is not None:
            self._cache[cache_key] = picture
            if len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
        return picture


def encode(rgb: np.ndarray, mode: str, cols: int, rows: int, **options) -> Picture:
    """One-off encoding (tests, benchmarks); widgets keep a ``FrameEncoder``."""
    return FrameEncoder(mode, **options).encode(rgb, cols, rows)
