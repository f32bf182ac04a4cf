"""Half-block pictures: each terminal cell shows two stacked pixels, "▀" in the upper colour on
the lower, as lines of Rich segments. The app's camera views (as Textual strips,
aia_tui.graphics.halfblock) and `aia tasks show` (as a Rich renderable) draw with this one
encoder; it needs only numpy and rich.

Works in every terminal over SSH. Truecolor is quantised to 6 bits per channel, which the eye
does not see at this size but which lets consecutive cells share a style (fewer bytes) and
lets styles be reused across frames (no per-frame style building). The 256-colour palette is
the xterm cube and grey ramp, for terminals without truecolor.
"""

from __future__ import annotations

import numpy as np
from rich.color import Color
from rich.console import Console, ConsoleOptions, RenderResult
from rich.measure import Measurement
from rich.segment import Segment
from rich.style import Style

from aia_engine.render.pixels import resample

UPPER_HALF = "\u2580"
PALETTES = ("truecolor", "256")
_CUBE_LEVELS = np.array([0, 95, 135, 175, 215, 255])
_NEAREST_LEVEL = np.abs(np.arange(256)[:, None] - _CUBE_LEVELS[None, :]).argmin(axis=1)
_MAX_STYLES = 1 << 16


def xterm256(rgb: np.ndarray) -> np.ndarray:
    """The nearest xterm-256 colour index (cube 16-231 or grey 232-255) of each pixel."""
    levels = _NEAREST_LEVEL[rgb]
    cube = _CUBE_LEVELS[levels]
    cube_index = 16 + 36 * levels[..., 0] + 6 * levels[..., 1] + levels[..., 2]
    grey_step = np.clip(np.rint((rgb.mean(axis=-1) - 8) / 10), 0, 23).astype(int)
    grey = (8 + 10 * grey_step)[..., None]
    rgb_i = rgb.astype(int)
    cube_error = ((cube - rgb_i) ** 2).sum(axis=-1)
    grey_error = ((grey - rgb_i) ** 2).sum(axis=-1)
    return np.where(grey_error < cube_error, 232 + grey_step, cube_index)


class HalfBlockEncoder:
    """Encodes frames to lines of segments, keeping the styles it made for the next frames.

    One encoder per camera thread: the caches are not shared between threads.
    """

    def __init__(self, palette: str = "truecolor") -> None:
        if palette not in PALETTES:
            raise ValueError(f"unknown palette {palette!r}; valid: {', '.join(PALETTES)}")
        self.palette = palette
        self._colors: dict[int, Color] = {}
        self._styles: dict[int, Style] = {}

    def _pixel_codes(self, image: np.ndarray) -> tuple[np.ndarray, int]:
        """One integer per pixel naming its colour, and how many bits a code takes."""
        if self.palette == "256":
            return xterm256(image).astype(np.int64), 8
        q = (image >> 2).astype(np.int64)
        return (q[..., 0] << 12) | (q[..., 1] << 6) | q[..., 2], 18

    def _color(self, code: int) -> Color:
        color = self._colors.get(code)
        if color is None:
            if self.palette == "256":
                color = Color.from_ansi(code)
            else:
                r, g, b = (code >> 12) & 63, (code >> 6) & 63, code & 63
                color = Color.from_rgb((r << 2) | (r >> 4), (g << 2) | (g >> 4), (b << 2) | (b >> 4))
            self._colors[code] = color
        return color

    def _style(self, pair: int, bits: int) -> Style:
        style = self._styles.get(pair)
        if style is None:
            if len(self._styles) >= _MAX_STYLES:
                self._styles.clear()
            mask = (1 << bits) - 1
            style = self._styles[pair] = Style.from_color(self._color(pair >> bits), self._color(pair & mask))
        return style

    def lines(self, rgb: np.ndarray, cols: int, rows: int) -> list[list[Segment]]:
        """``rgb`` (H, W, 3) uint8 as ``rows`` lines of ``cols`` cells."""
        image = resample(rgb, rows * 2, cols)
        codes, bits = self._pixel_codes(image)
        pairs = ((codes[0::2] << bits) | codes[1::2]).tolist()
        lines = []
        for line in pairs:
            segments = []
            start, current = 0, line[0]
            for x in range(1, cols):
                if line[x] != current:
                    segments.append(Segment(UPPER_HALF * (x - start), self._style(current, bits)))
                    start, current = x, line[x]
            segments.append(Segment(UPPER_HALF * (cols - start), self._style(current, bits)))
            lines.append(segments)
        return lines

    def picture(self, rgb: np.ndarray, cols: int) -> HalfBlockPicture:
        """``rgb`` ``cols`` cells wide, as many rows as keep its aspect (a cell: two pixels)."""
        height, width = rgb.shape[:2]
        rows = max(1, round(height * cols / width / 2))
        return HalfBlockPicture(self.lines(rgb, cols, rows), cols)


class HalfBlockPicture:
    """Encoded lines as a Rich renderable, exactly as wide as they are (for a table cell)."""

    def __init__(self, lines: list[list[Segment]], cols: int) -> None:
        self.lines, self.cols = lines, cols

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        for i, line in enumerate(self.lines):
            if i:
                yield Segment.line()
            yield from line

    def __rich_measure__(self, console: Console, options: ConsoleOptions) -> Measurement:
        return Measurement(self.cols, self.cols)
