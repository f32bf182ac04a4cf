"""Kitty graphics protocol encoding (kitty, WezTerm, Ghostty, Konsole).

The frame goes at its native resolution, zlib-compressed RGB, and the terminal scales it to the
cell box: the cheapest of the three modes in CPU and usually in bytes. Re-sending with the same
image and placement ids replaces the previous frame in place.
"""

from __future__ import annotations

import base64
import zlib

import numpy as np

CHUNK = 4096  # the protocol's maximum base64 payload per escape sequence


def encode_kitty(rgb: np.ndarray, cols: int, rows: int, image_id: int) -> str:
    """``rgb`` shown over ``cols`` x ``rows`` cells at the cursor, the cursor left in place."""
    height, width, _ = rgb.shape
    payload = base64.standard_b64encode(zlib.compress(np.ascontiguousarray(rgb).tobytes(), 1)).decode()
    chunks = [payload[i : i + CHUNK] for i in range(0, len(payload), CHUNK)] or [""]
    first = f"a=T,f=24,o=z,s={width},v={height},i={image_id},p=1,c={cols},r={rows},C=1,q=2"
    out = []
    for n, chunk in enumerate(chunks):
        more = int(n < len(chunks) - 1)
        control = f"{first},m={more}" if n == 0 else f"m={more}"
        out.append(f"\x1b_G{control};{chunk}\x1b\\")
    return "".join(out)


def delete_kitty(image_id: int) -> str:
    """Removes the image and its placements (when its widget goes away)."""
    return f"\x1b_Ga=d,d=I,i={image_id},q=2\x1b\\"
