"""Sixel encoding (DEC graphics, supported by xterm -ti vt340, foot, WezTerm, mlterm, Windows
Terminal, and tmux built with sixel support).

The palette is fixed (a 6x6x6 cube, 216 registers) so no per-frame colour search is needed;
each band of six pixel rows is written colour by colour, with run-length compression.
"""

from __future__ import annotations

import re

import numpy as np

from aia_tui.graphics.image import resample

_LEVELS = 6
_COLOURS = list(np.ndindex(_LEVELS, _LEVELS, _LEVELS))
_PALETTE = "".join(
    f"#{i};2;{round(r * 100 / 5)};{round(g * 100 / 5)};{round(b * 100 / 5)}" for i, (r, g, b) in enumerate(_COLOURS)
).encode()
_RUN = re.compile(rb"(.)\1{3,}")


def _compress(row: bytes) -> bytes:
    return _RUN.sub(lambda m: b"!%d%c" % (len(m.group(0)), m.group(1)[0]), row)


def palette_index(rgb: np.ndarray) -> np.ndarray:
    """The cube register (0-215) of each pixel."""
    q = (rgb.astype(np.uint16) * _LEVELS) >> 8
    return (q[..., 0] * 36 + q[..., 1] * 6 + q[..., 2]).astype(np.int64)


def encode_sixel(rgb: np.ndarray, width_px: int, height_px: int) -> str:
    """``rgb`` scaled to ``width_px`` x ``height_px`` as one sixel sequence (DCS ... ST)."""
    bands = -(-height_px // 6)
    index = np.full((bands * 6, width_px), -1, np.int64)
    index[:height_px] = palette_index(resample(rgb, height_px, width_px))
    index = index.reshape(bands, 6, width_px)
    # bits[band, colour, x]: which of the band's six rows show that colour in column x.
    bits = np.zeros((bands, len(_COLOURS) + 1, width_px), np.uint8)
    band_ids, columns = np.ogrid[:bands, :width_px]
    for k in range(6):
        bits[band_ids, index[:, k], columns] |= np.uint8(1 << k)
    rows = (bits[:, :-1] + 63).reshape(-1, width_px)
    present = np.flatnonzero(bits[:, :-1].any(axis=2).ravel()).tolist()
    out = [b'\x1bP0;1;0q"1;1;%d;%d' % (width_px, height_px), _PALETTE]
    band_now = 0
    for flat in present:
        band, colour = divmod(flat, len(_COLOURS))
        if band != band_now:
            out.append(b"-" * (band - band_now))
            band_now = band
        out.append(b"#%d%s$" % (colour, _compress(rows[flat].tobytes())))
    out.append(b"\x1b\\")
    return b"".join(out).decode("ascii")
