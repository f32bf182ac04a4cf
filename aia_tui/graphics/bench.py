"""What each graphics mode costs: encode time per frame and bytes written to the terminal.

``measure_encoders()`` encodes a moving wrist view (128x128) and scene view (192x144) at the
sizes the teach screen gives them at 100x30 cells, ``frames`` times per mode, and reports the
median encode time and the bytes one frame writes (half-blocks: the escape codes and glyphs
Textual emits, plus a cursor move per line; sixel and kitty: the graphics sequence).
"""

from __future__ import annotations

import io
import statistics
import time
from pathlib import Path

import numpy as np
from rich.console import Console

from aia_tui.graphics.picture import FrameEncoder, Picture

# The canvas boxes (columns x rows) of the two views on the teach screen at 100x30 cells;
# tests/test_tui.py checks these against the real layout.
WRIST_BOX = (26, 15)
SCENE_BOX = (38, 15)
CELL_PX = (10, 20)
GOAL_HALFBLOCK_MS = 5.0
_IMAGES = Path(__file__).resolve().parents[2] / "docs" / "images"


def _views() -> tuple[np.ndarray, np.ndarray]:
    """Rendered task views when the checkout has them (docs/images), else a synthetic scene."""
    try:
        import cv2

        wrist = cv2.imread(str(_IMAGES / "pick_and_lift_wrist.png"))
        scene = cv2.imread(str(_IMAGES / "pick_and_lift_scene.png"))
        if wrist is not None and scene is not None:
            return np.ascontiguousarray(wrist[:, :, ::-1]), np.ascontiguousarray(scene[:, :, ::-1])
    except ImportError:
        pass
    rng = np.random.default_rng(0)
    y, x = np.indices((144, 192))
    scene = np.stack([x, y, (x + y) // 2], -1).astype(np.uint8) + rng.integers(0, 8, (144, 192, 3), dtype=np.uint8)
    return scene[8:136, 32:160].copy(), scene


def _moving(image: np.ndarray, frames: int) -> list[np.ndarray]:
    """The view panning a pixel per frame, as the wrist camera does when the arm moves."""
    return [np.roll(image, (t % 16, t % 24), axis=(0, 1)) for t in range(frames)]


def terminal_bytes(picture: Picture, color_system: str) -> int:
    """Bytes the terminal receives to paint ``picture`` once."""
    if picture.escape:
        return len(picture.escape.encode())
    console = Console(file=io.StringIO(), color_system=color_system, force_terminal=True, width=200)
    cursor_move = len(b"\x1b[30;100H")
    return sum(len(strip.render(console).encode()) + cursor_move for strip in picture.strips)


def _measure(images: list[np.ndarray], box: tuple[int, int], mode: str, palette: str) -> dict:
    encoder = FrameEncoder(mode, palette, CELL_PX)
    times, sizes = [], []
    for rgb in images:
        start = time.perf_counter()
        picture = encoder.encode(rgb, *box)
        times.append(time.perf_counter() - start)
        sizes.append(terminal_bytes(picture, "truecolor" if palette == "truecolor" else "256"))
    return {
        "cells": [picture.cols, picture.rows],
        "encode_ms_median": round(1000 * statistics.median(times), 3),
        "encode_ms_p95": round(1000 * float(np.percentile(times, 95)), 3),
        "bytes_per_frame_median": int(statistics.median(sizes)),
    }


def measure_encoders(frames: int = 200) -> dict:
    wrist, scene = _views()
    wrist_frames, scene_frames = _moving(wrist, frames), _moving(scene, frames)
    modes = {"halfblock": ("halfblock", "truecolor"), "halfblock-256": ("halfblock", "256"),
             "sixel": ("sixel", "truecolor"), "kitty": ("kitty", "truecolor")}
    results = {}
    for name, (mode, palette) in modes.items():
        count = frames if mode != "sixel" else max(20, frames // 10)  # sixel is the slow one
        w = _measure(wrist_frames[:count], WRIST_BOX, mode, palette)
        s = _measure(scene_frames[:count], SCENE_BOX, mode, palette)
        results[name] = {"wrist": w, "scene": s, "frames": count,
                         "bytes_per_teach_frame": w["bytes_per_frame_median"] + s["bytes_per_frame_median"]}
    wrist_ms = results["halfblock"]["wrist"]["encode_ms_median"]
    return {
        "frames": frames,
        "cell_px": list(CELL_PX),
        "modes": results,
        "halfblock_wrist_goal_ms": GOAL_HALFBLOCK_MS,
        "halfblock_wrist_within_goal": wrist_ms <= GOAL_HALFBLOCK_MS,
    }


if __name__ == "__main__":
    import json

    print(json.dumps(measure_encoders(), indent=2))
