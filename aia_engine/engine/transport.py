"""The engine's end of the connection: a Unix socket in a directory only this user can enter,
and exactly one client on it."""

from __future__ import annotations

import os
import socket
import stat
import sys
from pathlib import Path

from aia_engine.errors import AiaError

ACCEPT_TIMEOUT_S = 60.0


class EngineSetupError(AiaError):
    pass


def listen(socket_path: Path) -> socket.socket:
    """Listen on ``socket_path``, which must lie in a directory only this user can enter."""
    directory = socket_path.parent
    try:
        info = directory.stat()
    except FileNotFoundError:
        raise EngineSetupError(f"socket directory {directory} does not exist") from None
    if info.st_uid != os.getuid() or stat.S_IMODE(info.st_mode) != 0o700:
        raise EngineSetupError(
            f"socket directory {directory} must be owned by you with mode 0700 "
            f"(it has mode {stat.S_IMODE(info.st_mode):o}); make one with tempfile.mkdtemp()"
        )
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        server.bind(str(socket_path))
    except OSError as exc:
        server.close()
        raise EngineSetupError(f"cannot listen on {socket_path}: {exc.strerror}") from None
    os.chmod(socket_path, 0o600)
    server.listen(1)
    return server


def accept_one(server: socket.socket, timeout: float) -> socket.socket:
    """The one client of ``server`` (which then takes no other), within ``timeout`` seconds."""
    server.settimeout(timeout)
    try:
        conn, _ = server.accept()
    except TimeoutError:
        raise EngineSetupError(f"no app connected within {timeout:.0f} s") from None
    server.close()
    conn.settimeout(None)
    return conn


def log_line(text: str) -> None:
    """A line of the engine's log (its stderr, which the app keeps to show when it dies)."""
    print(f"aia engine: {text}", file=sys.stderr, flush=True)
