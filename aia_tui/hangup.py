"""A terminal that goes away (an SSH link dropped, a tmux server killed) ends the app.

The kernel sends SIGHUP to the terminal's session leader only. When the app is not that leader
(under `make run`, make is, and make waits for its child instead of passing the signal on),
nothing tells the app: reads from the hung-up terminal return nothing at once, so Textual's
input thread spins a core while the session runs on with nobody to steer it. The app therefore
looks for itself, and treats SIGHUP and a dead terminal alike.

Writes to a hung-up terminal fail (EIO). Textual writes from a thread of its own, which the
first failure would end; its queue then fills and the app's exit waits on it forever. So the
driver's stream takes such failures quietly, and the hang-up puts /dev/null in the terminal's
place before the app exits.
"""

from __future__ import annotations

import errno
import os
import signal
import termios

from textual.drivers.linux_driver import LinuxDriver

HANGUP_STATUS = 128 + signal.SIGHUP  # 129: how a shell reports a process that SIGHUP ended
CHECK_INTERVAL_S = 1.0


def hung_up(fd: int) -> bool:
    """Whether the terminal on ``fd`` is gone: every ioctl on a hung-up terminal fails (EIO)."""
    try:
        termios.tcgetattr(fd)
    except termios.error:
        return True
    return False


def detach_terminal(fds: list[int]) -> None:
    """Put /dev/null in place of the terminal on ``fds``, so that what is still written (the
    driver's last escape codes, the interpreter's final flush) goes nowhere instead of failing."""
    null = os.open(os.devnull, os.O_RDWR)
    try:
        for fd in fds:
            os.dup2(null, fd)
    finally:
        os.close(null)


class QuietStream:
    """The terminal's output stream, taking a write that fails with EIO, as every write to a
    hung-up terminal does, as the terminal gone (``failed``); other errors pass as before."""

    def __init__(self, stream) -> None:
        self._stream = stream
        self.failed = False

    def write(self, text: str) -> int:
        if not self.failed:
            try:
                return self._stream.write(text)
            except OSError as exc:
                self._fail(exc)
        return len(text)

    def flush(self) -> None:
        if not self.failed:
            try:
                self._stream.flush()
            except OSError as exc:
                self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        if exc.errno != errno.EIO:
            raise exc
        self.failed = True

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


class HangupSafeDriver(LinuxDriver):
    """Textual's terminal driver, writing through a QuietStream (``stream``)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._file = self.stream = QuietStream(self._file)
