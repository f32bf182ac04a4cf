"""A camera view: the newest frame, encoded in a thread of its own and painted when ready.

Frames are latest-wins here too: while one is being encoded, newer ones replace each other in
a one-slot mailbox, so a slow terminal or a busy CPU drops frames instead of falling behind.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Hashable

import numpy as np
from rich.control import Control
from rich.segment import ControlType, Segment
from rich.style import Style
from textual.containers import Container
from textual.geometry import Region
from textual.strip import Strip
from textual.widget import Widget

from aia_tui.graphics.kitty import delete_kitty
from aia_tui.graphics.picture import FrameEncoder, Picture
from aia_tui.messages import PictureReady

_NO_STYLE = Style()


def _invisible(text: str) -> Segment:
    """A segment the compositor passes through without counting cells (a graphics sequence)."""
    return Segment(text, _NO_STYLE, ((ControlType.CURSOR_FORWARD, 0),))


def place_strips(strips: tuple[Strip, ...], width: int, height: int, style: Style) -> list[Strip]:
    """``strips`` centred in ``width`` x ``height`` cells, cut to fit where they are larger.

    A picture is encoded for the size its widget had; after the terminal shrinks it can be
    larger than the widget until the re-encoded one arrives, and must still paint in bounds.
    """
    blank = Strip.blank(width, style)
    lines = [blank] * height
    if not strips:
        return lines
    cols = max(strip.cell_length for strip in strips)
    left, top = (width - cols) // 2, (height - len(strips)) // 2
    for y, strip in enumerate(strips):
        row = top + y
        if 0 <= row < height:
            shown = strip.crop(-left, -left + width) if left < 0 else strip
            padded = Strip.join([Strip.blank(max(left, 0), style), shown])
            lines[row] = padded.adjust_cell_length(width, style)
    return lines


class FrameCanvas(Widget):
    """Paints the current ``Picture`` centred in its area; encodes off the event loop."""

    def __init__(self, placeholder: str = "no frame yet", **kwargs) -> None:
        super().__init__(**kwargs)
        self.placeholder = placeholder
        self.picture: Picture | None = None
        self._source: tuple[np.ndarray, Hashable | None] | None = None
        self._pending: tuple | None = None
        self._slot = threading.Lock()
        self._wake = threading.Event()
        self._unmounted = threading.Event()
        self._encoder: FrameEncoder | None = None
        self._painted: Picture | None = None
        self._painted_at: deque[float] = deque(maxlen=64)
        self._kitty_shown: int | None = None

    def on_mount(self) -> None:
        # A thread of its own, not one of the app's worker pool (a few threads on a small
        # machine): a screen of many views would hold them all, and the workers that read
        # sessions and episodes would wait for ever.
        threading.Thread(target=self._encode_forever, name=f"encode {self.id}", daemon=True).start()

    def on_unmount(self) -> None:
        self._unmounted.set()
        self._wake.set()
        self.forget_graphics()

    # -- input -------------------------------------------------------------------------------

    def show(self, rgb: np.ndarray, key: Hashable | None = None) -> None:
        """Display ``rgb`` (H, W, 3) uint8; ``key`` names the frame for the encoder's cache."""
        self._source = (rgb, key)
        self._submit()

    def clear(self, placeholder: str | None = None) -> None:
        if placeholder is not None:
            self.placeholder = placeholder
        self._source = None
        self.picture = None
        self.refresh()

    def redraw(self) -> None:
        """Encode the current frame again (after a mode or size change)."""
        self._submit()

    def on_resize(self) -> None:
        self._submit()

    def _submit(self) -> None:
        if self._source is None or not self.size.area:
            return
        rgb, key = self._source
        mode, palette, cell_px = self.app.graphics_settings()
        with self._slot:
            self._pending = (rgb, key, self.size.width, self.size.height, mode, palette, cell_px)
        self._wake.set()

    # -- the encoding thread -------------------------------------------------------------------

    def _encode_forever(self) -> None:
        while not self._unmounted.is_set():
            if not self._wake.wait(0.5):
                continue
            self._wake.clear()
            with self._slot:
                job, self._pending = self._pending, None
            if job is None:
                continue
            rgb, key, cols, rows, mode, palette, cell_px = job
            encoder = self._encoder
            if encoder is None or (encoder.mode, encoder.halfblock.palette, encoder.cell_px) != (mode, palette, cell_px):
                encoder = self._encoder = FrameEncoder(mode, palette, cell_px)
            self.post_message(PictureReady(encoder.encode(rgb, cols, rows, key), key))

    def on_picture_ready(self, message: PictureReady) -> None:
        message.stop()
        if self._source is not None:
            self.picture = message.picture
            self.refresh()

    # -- painting ------------------------------------------------------------------------------

    @property
    def frames_per_second(self) -> float:
        """Frames actually painted per second, over the last few seconds."""
        times = [t for t in self._painted_at if t > time.monotonic() - 3.0]
        if len(times) < 2:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0]) if times[-1] > times[0] else 0.0

    def render_lines(self, crop: Region) -> list[Strip]:
        width, height = self.size
        background = self.rich_style
        blank = Strip.blank(width, background)
        picture = self.picture
        if picture is not None and picture.strips:
            lines = place_strips(picture.strips, width, height, background)
        elif picture is not None and 0 < picture.cols <= width and picture.rows <= height:
            lines = None
        else:
            # No frame yet, or a graphics picture encoded for a larger area than the widget
            # has now (the terminal shrank): blank until the re-encoded picture arrives.
            lines = [blank] * height
            if height and (picture is None or picture.cols == 0):
                text = self.placeholder[:width]
                lines[height // 2] = Strip([Segment(text.center(width), background)], width)
        if picture is not None and picture.cols and picture is not self._painted:
            self._painted = picture
            self._painted_at.append(time.monotonic())
        if lines is None:
            left, top = (width - picture.cols) // 2, (height - picture.rows) // 2
            return self._pixel_lines(crop, picture, left, top, blank)
        return [line.crop(crop.x, crop.right) for line in lines[crop.y : crop.bottom]]

    def _pixel_lines(self, crop: Region, picture: Picture, left: int, top: int, blank: Strip) -> list[Strip]:
        """Blank cells, then the graphics sequence drawn over them from the picture's corner
        (only while this screen is the active one: nothing is drawn over a dialog)."""
        lines = [blank.crop(crop.x, crop.right)] * crop.height
        if not lines or not self.screen.is_active:
            return lines
        origin = self.content_region.offset
        last = lines[-1]
        lines[-1] = Strip([
            *last,
            _invisible(Control.move_to(origin.x + left, origin.y + top).segment.text),
            _invisible(picture.escape),
            _invisible(Control.move_to(origin.x + crop.right - 1, origin.y + crop.bottom - 1).segment.text),
        ], last.cell_length)
        if picture.mode == "kitty" and self._encoder is not None:
            self._kitty_shown = self._encoder.image_id
        return lines

    def forget_graphics(self) -> None:
        """Take a kitty image off the terminal (kitty draws it above text until told)."""
        if self._kitty_shown is not None:
            self.app.write_terminal(delete_kitty(self._kitty_shown))
            self._kitty_shown = None


class CameraView(Container):
    """A camera view with its title on the border."""

    def __init__(self, title: str, placeholder: str = "waiting for the engine…", **kwargs) -> None:
        super().__init__(**kwargs)
        self.border_title = title
        self._placeholder = placeholder

    def compose(self):
        yield FrameCanvas(self._placeholder, id=f"{self.id}-canvas" if self.id else None)

    @property
    def canvas(self) -> FrameCanvas:
        return self.query_one(FrameCanvas)
