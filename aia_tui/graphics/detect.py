"""What the terminal can show: kitty graphics, sixel, and the size of a cell in pixels.

Asked once before the app takes the terminal over: a kitty graphics query, a cell-size query
and, last, the primary device attributes (DA1), which every terminal answers, so the reply to
DA1 ends the wait. A terminal that answers nothing in time gets half-blocks.
"""

from __future__ import annotations

import os
import re
import select
import struct
import sys
import time
from dataclasses import dataclass

from aia_tui.graphics.picture import check_mode

KITTY_QUERY = "\x1b_Gi=31,s=1,v=1,a=q,t=d,f=24;AAAA\x1b\\"
CELL_SIZE_QUERY = "\x1b[16t"
DEVICE_ATTRIBUTES = "\x1b[c"
_DA1 = re.compile(rb"\x1b\[\?([\d;]*)c")
_CELL = re.compile(rb"\x1b\[6;(\d+);(\d+)t")
DEFAULT_CELL_PX = (10, 20)


@dataclass(frozen=True)
class Capabilities:
    sixel: bool = False
    kitty: bool = False
    cell_px: tuple[int, int] = DEFAULT_CELL_PX  # width, height of one cell in pixels

    @property
    def modes(self) -> tuple[str, ...]:
        """The modes worth offering, best first; half-blocks always work."""
        return (*(m for m in ("kitty", "sixel") if getattr(self, m)), "halfblock")


def parse_replies(reply: bytes) -> Capabilities:
    da1 = _DA1.search(reply)
    attributes = da1.group(1).split(b";") if da1 else []
    cell = _CELL.search(reply)
    cell_px = (int(cell.group(2)), int(cell.group(1))) if cell and int(cell.group(1)) > 0 else DEFAULT_CELL_PX
    return Capabilities(sixel=b"4" in attributes, kitty=b"\x1b_Gi=31;OK" in reply, cell_px=cell_px)


def _window_cell_px(fd: int) -> tuple[int, int] | None:
    import fcntl
    import termios

    try:
        rows, cols, width, height = struct.unpack("HHHH", fcntl.ioctl(fd, termios.TIOCGWINSZ, b"\0" * 8))
    except OSError:
        return None
    return (width // cols, height // rows) if width and height and rows and cols else None


def query_terminal(timeout: float = 0.3) -> Capabilities:
    """Ask the controlling terminal; without one (pipes, tests), report half-blocks only."""
    if not (sys.stdin.isatty() and sys.stdout.isatty()) or os.name != "posix":
        return Capabilities()
    import termios
    import tty

    fd_in, fd_out = sys.stdin.fileno(), sys.stdout.fileno()
    saved = termios.tcgetattr(fd_in)
    reply = b""
    try:
        tty.setcbreak(fd_in)
        os.write(fd_out, (KITTY_QUERY + CELL_SIZE_QUERY + DEVICE_ATTRIBUTES).encode())
        deadline = time.monotonic() + timeout
        while not _DA1.search(reply):
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([fd_in], [], [], left)[0]:
                break
            reply += os.read(fd_in, 4096)
    finally:
        termios.tcsetattr(fd_in, termios.TCSADRAIN, saved)
    found = parse_replies(reply)
    window = _window_cell_px(fd_out)
    if window and found.cell_px == DEFAULT_CELL_PX:
        found = Capabilities(found.sixel, found.kitty, window)
    return found


def choose_mode(requested: str, capabilities: Capabilities) -> str:
    """``auto`` picks the best the terminal offers; an explicit mode is taken as asked."""
    check_mode(requested)
    if requested != "auto":
        return requested
    return capabilities.modes[0]


def next_mode(current: str, capabilities: Capabilities) -> str:
    """The mode the switch key goes to: through what the terminal offers, then back."""
    modes = capabilities.modes if current in capabilities.modes else (*capabilities.modes, current)
    return modes[(modes.index(current) + 1) % len(modes)]

