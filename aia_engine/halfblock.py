"""Truecolor half-block rendering of an RGB image as Rich text (dependency-light).

Each terminal cell shows two vertically stacked pixels: "▀" with the upper pixel as the
foreground colour and the lower one as the background.
"""

from __future__ import annotations

import numpy as np
from rich.style import Style
from rich.text import Text

UPPER_HALF = "\u2580"


def downsample(rgb: np.ndarray, width: int) -> np.ndarray:
    """Area-average ``rgb`` to ``width`` columns and an even number of rows (aspect kept)."""
    h, w, _ = rgb.shape
    height = max(2, int(round(h * width / w / 2)) * 2)
    rows = np.linspace(0, h, height + 1).astype(int)
    cols = np.linspace(0, w, width + 1).astype(int)
    out = np.empty((height, width, 3), np.uint8)
    for i in range(height):
        band = rgb[rows[i] : rows[i + 1]].astype(np.float32).mean(axis=0)
        out[i] = np.add.reduceat(band, cols[:-1], axis=0) / np.diff(cols)[:, None]
    return out


def halfblock_text(rgb: np.ndarray, width: int) -> Text:
    img = downsample(rgb, width)
    text = Text(no_wrap=True, overflow="crop")
    styles: dict[tuple, Style] = {}
    for top, bottom in zip(img[0::2], img[1::2]):
        for (r1, g1, b1), (r2, g2, b2) in zip(top.tolist(), bottom.tolist()):
            key = (r1, g1, b1, r2, g2, b2)
            style = styles.get(key)
            if style is None:
                style = styles[key] = Style.parse(f"#{r1:02x}{g1:02x}{b1:02x} on #{r2:02x}{g2:02x}{b2:02x}")
            text.append(UPPER_HALF, style)
        text.append("\n")
    text.rstrip()
    return text
