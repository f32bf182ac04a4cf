"""Sixel colour: the frame's own palette, checked by decoding the sixel stream back to RGB and
comparing it with the source frame, against the fixed 6x6x6 cube the encoder used before."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from aia_engine.render.pixels import resample
from aia_tui.graphics import encode
from aia_tui.graphics.sixel import MAX_REGISTERS, adaptive_palette, encode_sixel, median_cut, run_length

IMAGES = Path(__file__).resolve().parents[1] / "docs" / "images"
TASKS = sorted(path.name[: -len("_wrist.png")] for path in IMAGES.glob("*_wrist.png"))
# The pixel sizes the teach screen gives the views at 100x30 cells of 10x20 px (graphics/bench.py),
# and smaller ones, where area averaging makes colours the frame did not have.
VIEW_PX = {"wrist": (260, 260), "scene": (380, 280)}
SMALL_VIEW_PX = {"wrist": (80, 80), "scene": (120, 90)}
TABLE = (148, 124, 95)  # the scene's wooden table


def percent_to_byte(percent: np.ndarray) -> np.ndarray:
    """A sixel colour component (0-100) as the nearest 0-255 value, as a terminal shows it."""
    return ((np.asarray(percent, np.int64) * 255 + 50) // 100).astype(np.uint8)


def decode_sixel(data: str) -> tuple[np.ndarray, np.ndarray, dict[int, tuple[int, int, int]]]:
    """A sixel reader: the image as RGB (0-255), which pixels were drawn, and the palette
    definitions ``#n;2;r;g;b`` (percent)."""
    assert data.startswith("\x1bP") and data.endswith("\x1b\\")
    body = data[data.index("q") + 1 : -2]
    size = re.match(r'"1;1;(\d+);(\d+)', body)
    width, height = int(size.group(1)), int(size.group(2))
    registers = np.full((-(-height // 6) * 6 + 6, width), -1)
    palette: dict[int, tuple[int, int, int]] = {}
    colour, x, band = 0, 0, 0
    for token in re.finditer(r"#(\d+)(?:;2;(\d+);(\d+);(\d+))?|((?:![0-9]+[?-~]|[?-~])+)|(\$)|(-)", body[size.end():]):
        if token.group(1) is not None:
            colour = int(token.group(1))
            if token.group(2) is not None:
                palette[colour] = tuple(int(token.group(i)) for i in (2, 3, 4))
        elif token.group(5):
            run = "".join(char * int(count or 1) for count, char in re.findall(r"(?:!(\d+))?([?-~])", token.group(5)))
            bits = np.frombuffer(run.encode(), np.uint8) - 63
            for k in range(6):
                rows_set = (bits & (1 << k)) != 0
                registers[band * 6 + k, x : x + len(run)][rows_set] = colour
            x += len(run)
        elif token.group(6):
            x = 0
        else:
            x, band = 0, band + 1
    registers = registers[:height]
    drawn = registers >= 0
    table = np.zeros((max(palette, default=0) + 1, 3), np.int64)
    for register, rgb in palette.items():
        table[register] = rgb
    assert set(np.unique(registers[drawn]).tolist()) <= set(palette), "a pixel uses an undefined register"
    return percent_to_byte(table[np.maximum(registers, 0)]), drawn, palette


def fixed_cube_colours(rgb: np.ndarray) -> np.ndarray:
    """What the encoder showed before this palette: each channel floored to 6 levels of a
    216-colour cube, sent as whole percents (the former ``palette_index`` and ``_PALETTE``)."""
    level = (rgb.astype(np.uint16) * 6) >> 8
    return percent_to_byte(np.rint(level * 100 / 5))


def mean_colour_error(shown: np.ndarray, source: np.ndarray) -> float:
    """Mean Euclidean RGB distance per pixel, 0-255 scale."""
    return float(np.linalg.norm(shown.astype(np.float64) - source.astype(np.float64), axis=-1).mean())


def view(task: str, camera: str) -> np.ndarray:
    return np.ascontiguousarray(cv2.imread(str(IMAGES / f"{task}_{camera}.png"))[:, :, ::-1])


def test_the_task_frames_are_in_the_checkout():
    assert len(TASKS) == 6


@pytest.mark.parametrize("sizes", [VIEW_PX, SMALL_VIEW_PX], ids=["teach", "small"])
@pytest.mark.parametrize("camera", ["wrist", "scene"])
@pytest.mark.parametrize("task", TASKS)
def test_frame_palette_cuts_the_colour_error_at_least_threefold(task, camera, sizes):
    rgb = view(task, camera)
    width, height = sizes[camera]
    source = resample(rgb, height, width)  # the pixels the encoder is asked to show
    shown, drawn, palette = decode_sixel(encode_sixel(rgb, width, height))
    assert drawn.all() and len(palette) <= MAX_REGISTERS
    before = mean_colour_error(fixed_cube_colours(source), source)
    after = mean_colour_error(shown, source)
    assert before > 15  # the cube's error on these views (16.3-24.4)
    assert after * 3 <= before, (before, after)
    assert after <= 1.5  # what is left is sixel's whole-percent precision


def test_the_table_keeps_its_colour():
    table = np.full((12, 12, 3), TABLE, np.uint8)
    shown, _, _ = decode_sixel(encode(table, "sixel", 2, 1, cell_px=(6, 12)).escape)
    assert tuple(fixed_cube_colours(table)[0, 0]) == (153, 102, 102)  # the dusty pink of before
    assert np.abs(shown.astype(int) - TABLE).max() <= 1


def test_a_frame_of_at_most_256_colours_decodes_exactly():
    rng = np.random.default_rng(7)
    # 256 distinct colours a sixel can carry exactly (whole percents), on an odd-sized frame
    # whose last band of six rows is partly below the image.
    percents = rng.choice(101**3, 256, replace=False)
    colours = percent_to_byte(np.stack(np.unravel_index(percents, (101,) * 3), -1))
    frame = colours[rng.integers(0, 256, (41, 37))]
    frame[0, :] = colours[0]  # a long run
    shown, drawn, palette = decode_sixel(encode_sixel(frame, 37, 41))
    assert drawn.all()
    assert np.array_equal(shown, frame)
    used = {tuple(c) for c in frame.reshape(-1, 3).tolist()}
    assert {tuple(percent_to_byte(p).tolist()) for p in palette.values()} == used
    assert len(palette) == len(used)


def test_a_frame_of_more_colours_gets_256_registers_from_median_cut():
    rng = np.random.default_rng(3)
    # A scene with sensor-like noise: thousands of colours.
    frame = np.clip(view("pick_and_lift", "scene").astype(int) + rng.integers(-6, 7, (144, 192, 3)), 0, 255).astype(np.uint8)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 4 * MAX_REGISTERS
    shown, drawn, palette = decode_sixel(encode_sixel(frame, 192, 144))
    assert drawn.all() and len(palette) == MAX_REGISTERS
    assert mean_colour_error(shown, frame) * 3 <= mean_colour_error(fixed_cube_colours(frame), frame)


def test_encoding_is_deterministic():
    frame = np.random.default_rng(5).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    assert encode_sixel(frame, 100, 90) == encode_sixel(frame.copy(), 100, 90)


def test_median_cut_splits_at_the_weighted_median_of_the_widest_channel():
    reds = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [10, 0, 0]])
    assert median_cut(reds, np.array([1, 1, 1, 1]), 2).tolist() == [0, 0, 1, 1]
    assert median_cut(reds, np.array([3, 1, 1, 1]), 2).tolist() == [0, 1, 1, 1]
    # the third box cuts {2, 10} (squared error 32), not {0, 1} (0.5)
    assert median_cut(reds, np.array([1, 1, 1, 1]), 3).tolist() == [0, 0, 1, 2]
    blues = np.array([[5, 5, 0], [5, 5, 30], [5, 5, 31]])
    assert median_cut(blues, np.array([1, 1, 1]), 8).tolist() == [0, 1, 2]  # never more boxes than colours


def test_adaptive_palette_of_a_tiny_frame():
    frame = np.array([[[255, 0, 0], [0, 0, 0]], [[255, 0, 0], [148, 124, 95]]], np.uint8)
    palette, registers = adaptive_palette(frame)
    assert palette.tolist() == [[0, 0, 0], [58, 49, 37], [100, 0, 0]]  # percent, in colour order
    assert registers.tolist() == [[2, 0], [2, 1]]
    palette, registers = adaptive_palette(frame, size=2)
    assert registers.tolist() == [[1, 0], [1, 0]]  # black and the table share a register
    assert palette.tolist() == [[29, 24, 18], [100, 0, 0]]  # their pixel-weighted mean, rounded


def test_run_length_codes_runs_of_four_or_more_and_drops_trailing_blanks():
    rows = np.frombuffer(b"@@@@@??A??" b"?????????~" b"~~~@@@@@@@", np.uint8).reshape(3, 10)
    assert run_length(rows) == [b"!5@??A", b"!9?~", b"~~~!7@"]
    assert run_length(np.full((1, 1234), ord("~"), np.uint8)) == [b"!1234~"]
