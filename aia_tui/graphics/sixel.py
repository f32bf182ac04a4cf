"""Sixel encoding (DEC graphics, supported by xterm -ti vt340, foot, WezTerm, mlterm, Windows
Terminal, and tmux built with sixel support).

Each frame gets its own palette of at most 256 registers. Sixel colours are whole percents, so
pixels are first rounded to percent RGB; a frame with at most 256 such colours (the simulator's
flat-shaded views have a few hundred at most) is shown with exactly those, and a frame with more
is reduced by median cut. Each band of six pixel rows is then written colour by colour, with
run-length compression.
"""

from __future__ import annotations

import heapq

import numpy as np

from aia_engine.render.pixels import resample

MAX_REGISTERS = 256
_PERCENT_LEVELS = 101
_BLANK = ord("?")  # the sixel with no pixel set


def to_percent(rgb: np.ndarray) -> np.ndarray:
    """Each 0-255 channel as the nearest whole percent (0-100), the precision sixel colours have."""
    return ((rgb.astype(np.uint16) * 100 + 127) // 255).astype(np.uint8)


def _distinct(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct values of a 1-d array in order, and how often each occurs (a sort: faster
    here than ``np.unique``)."""
    ordered = np.sort(values)
    first = np.empty(ordered.size, bool)
    first[0] = True
    np.not_equal(ordered[1:], ordered[:-1], out=first[1:])
    starts = np.flatnonzero(first)
    return ordered[starts], np.diff(starts, append=ordered.size)


def _box(moments: np.ndarray, members: np.ndarray, order: int) -> tuple:
    """A median-cut box as a heap entry: largest weighted squared error first, ties by creation.

    ``moments`` holds each colour's weight w, w*c and w*c*c per channel c."""
    if len(members) == 1:
        return 0.0, order, 0, members
    total = moments[members].sum(0)
    spread = total[4:] - total[1:4] ** 2 / total[0]
    return -float(spread.sum()), order, int(np.argmax(spread)), members


def median_cut(colours: np.ndarray, weights: np.ndarray, size: int) -> np.ndarray:
    """The box (0..size-1) of each colour: the box with the largest weighted squared error is cut
    at the weighted median of its widest channel until there are ``size`` boxes.

    ``colours`` is (n, 3), ``weights`` its pixel counts; deterministic for given inputs.
    """
    colours = colours.astype(np.float64)
    weights = weights.astype(np.float64)[:, None]
    moments = np.concatenate([weights, weights * colours, weights * colours**2], axis=1)
    heap = [_box(moments, np.arange(len(colours)), 0)]
    made = 1
    while len(heap) < size and heap[0][0] < 0:  # stop when every box is a single colour
        _, _, channel, members = heapq.heappop(heap)
        members = members[np.argsort(colours[members, channel], kind="stable")]
        weight_so_far = np.cumsum(weights[members, 0])
        cut = int(np.searchsorted(weight_so_far, weight_so_far[-1] / 2, side="right"))
        cut = min(max(cut, 1), len(members) - 1)
        for part in (members[:cut], members[cut:]):
            heapq.heappush(heap, _box(moments, part, made))
            made += 1
    labels = np.empty(len(colours), np.int64)
    for label, (_, _, _, members) in enumerate(sorted(heap, key=lambda entry: entry[1])):
        labels[members] = label
    return labels


def adaptive_palette(rgb: np.ndarray, size: int = MAX_REGISTERS) -> tuple[np.ndarray, np.ndarray]:
    """A palette made for ``rgb`` (k <= size registers, percent RGB, uint8 (k, 3)) and each
    pixel's register (H, W)."""
    percent = to_percent(rgb).astype(np.int32)
    code = ((percent[..., 0] * _PERCENT_LEVELS + percent[..., 1]) * _PERCENT_LEVELS + percent[..., 2]).ravel()
    present, counts = _distinct(code)
    colours = np.stack(np.unravel_index(present, (_PERCENT_LEVELS,) * 3), -1)
    pixel_colour = np.searchsorted(present, code).reshape(rgb.shape[:2])
    if len(present) <= size:
        return colours.astype(np.uint8), pixel_colour
    labels = median_cut(colours, counts, size)
    weights = counts.astype(np.float64)
    totals = np.bincount(labels, weights)
    palette = np.stack([np.bincount(labels, weights * colours[:, c]) / totals for c in range(3)], -1)
    return np.rint(palette).astype(np.uint8), labels[pixel_colour]


def run_length(rows: np.ndarray) -> list[bytes]:
    """Each row of sixel characters (m, W) with runs of four or more as ``!count char`` and the
    trailing blank sixels (``?``) left out, all rows at once."""
    count, width = rows.shape
    flat = rows.ravel()
    run_start = np.empty(flat.size, bool)
    np.not_equal(flat[1:], flat[:-1], out=run_start[1:])
    run_start[::width] = True
    starts = np.flatnonzero(run_start)
    lengths = np.diff(starts, append=flat.size)
    values, row_of = flat[starts], starts // width
    last_in_row = np.append(row_of[1:] != row_of[:-1], True)
    kept = ~(last_in_row & (values == _BLANK))
    starts, lengths, values, row_of = starts[kept], lengths[kept], values[kept], row_of[kept]
    # One token per run, as up to `slots` characters: the run itself, or '!', the count, the character.
    digits = len(str(width))
    slots = digits + 2
    long_run = lengths >= 4
    tokens = np.repeat(values[:, None], slots, axis=1)
    used = np.arange(slots) < lengths[:, None]
    tokens[long_run, 0] = ord("!")
    powers = 10 ** np.arange(digits - 1, -1, -1)
    tokens[long_run, 1:-1] = ord("0") + (lengths[long_run, None] // powers) % 10
    used[long_run, 0] = used[long_run, -1] = True
    used[long_run, 1:-1] = lengths[long_run, None] >= powers  # no leading zeros
    data = tokens[used].tobytes()
    row_ends = np.cumsum(np.bincount(row_of, used.sum(1), minlength=count).astype(np.int64))
    row_starts = np.concatenate(([0], row_ends[:-1]))
    return [data[a:b] for a, b in zip(row_starts.tolist(), row_ends.tolist())]


def encode_sixel(rgb: np.ndarray, width_px: int, height_px: int) -> str:
    """``rgb`` scaled to ``width_px`` x ``height_px`` as one sixel sequence (DCS ... ST)."""
    palette, pixel_register = adaptive_palette(resample(rgb, height_px, width_px))
    registers = len(palette)
    bands = -(-height_px // 6)
    index = np.full((bands * 6, width_px), registers, np.int64)  # register `registers`: below the image
    index[:height_px] = pixel_register
    band_register = (np.arange(bands * 6)[:, None] // 6) * (registers + 1) + index
    # One sixel row per (band, register) that appears, in band then register order.
    present, _ = _distinct(band_register.ravel())
    row = np.searchsorted(present, band_register)
    bits = np.zeros((len(present), width_px), np.uint8)
    columns = np.arange(width_px)
    for k in range(6):
        bits[row[k::6], columns] |= np.uint8(1 << k)
    band_of, register_of = np.divmod(present, registers + 1)
    drawn = register_of < registers
    definitions = b"".join(b"#%d;2;%d;%d;%d" % (i, r, g, b) for i, (r, g, b) in enumerate(palette.tolist()))
    out = [b'\x1bP0;1;0q"1;1;%d;%d' % (width_px, height_px), definitions]
    band_now = 0
    encoded = run_length(bits[drawn] + np.uint8(_BLANK))
    for band, register, data in zip(band_of[drawn].tolist(), register_of[drawn].tolist(), encoded):
        if band != band_now:
            out.append(b"-" * (band - band_now))
            band_now = band
        out.append(b"#%d%s$" % (register, data))
    out.append(b"\x1b\\")
    return b"".join(out).decode("ascii")
