"""One writer per session: a lock file, flock()ed by the writer, holding its pid, host and start time.

The kernel holds the flock for as long as the writer's process lives, so a writer killed at any
moment leaves a stale lock that the next writer sees as free and takes over; two processes can
never both hold it, not even when both find the same stale lock (flock is atomic, and a lock
file released meanwhile is noticed by its inode and opened again). The pid, host and start time
in the file are there for the message that refuses a second writer.

Whoever holds the lock writes only inside the session: ``acquire`` refuses a lock file that is a
link or not a regular file, and a session whose journal or work directories are links, before
anything is written.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import stat
import time
from pathlib import Path

from aia_engine.data.atomic import DiskFullError, is_disk_full
from aia_engine.data.safe_paths import (
    NO_FOLLOW, LinkRefusedError, kind_of, open_regular, read_regular, refuse_links,
)
from aia_engine.data.session import WRITTEN_UNDER_LOCK
from aia_engine.errors import AiaError

LOCK_NAME = "lock"
ATTEMPTS = 5


def describe_holder(holder: dict) -> str:
    """``process 123 on host (since 2026-01-02 10:00:00)``, from a lock file's contents."""
    if not holder:
        return "another process (its lock file is not written yet)"
    started = holder.get("started")
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(started)) if isinstance(started, (int, float)) else "?"
    return f"process {holder.get('pid')} on {holder.get('host')} (since {since})"


class SessionLockedError(AiaError):
    def __init__(self, session: Path, holder: dict) -> None:
        super().__init__(
            f"{session} is being written by {describe_holder(holder)}; wait for it to finish or stop it"
        )
        self.holder = holder


class SessionLock:
    def __init__(self, session: Path) -> None:
        self.session = Path(session)
        self.path = self.session / LOCK_NAME
        self.fd: int | None = None

    @property
    def held(self) -> bool:
        return self.fd is not None

    def holder(self) -> dict | None:
        """The lock file's contents; None when there is none, {} when it is empty or torn."""
        try:
            holder = json.loads(read_regular(self.path))
        except FileNotFoundError:
            return None
        except (ValueError, OSError):
            return {}
        return holder if isinstance(holder, dict) else {}

    def in_use(self) -> bool:
        """Whether a live process holds the lock (probed with a shared flock, released at once)."""
        try:
            fd = open_regular(self.path)
        except OSError:  # none, or a link or special file that no writer could have locked
            return False
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        finally:
            os.close(fd)
        return False

    def acquire(self) -> "SessionLock":
        refuse_links(self.session, WRITTEN_UNDER_LOCK)
        for _ in range(ATTEMPTS):
            fd = _open_lock_file(self.path)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise SessionLockedError(self.session, self.holder() or {}) from None
            if not _is_current(fd, self.path):
                os.close(fd)  # its holder released it (removed the file) meanwhile: open the new one
                continue
            self.fd = fd
            try:
                _write_holder(fd, self.path)
            except BaseException:
                self.release()
                raise
            return self
        raise SessionLockedError(self.session, self.holder() or {})

    def release(self) -> None:
        if self.fd is not None:
            self.path.unlink(missing_ok=True)  # before unlocking, so no one locks a removed file
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> "SessionLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def _open_lock_file(path: Path) -> int:
    """The lock file, made if missing; never followed if it is a link, refused if not a regular file."""
    link_fix = f"the studio never writes through a link: remove it (`rm {path}`) and run again"
    other_fix = "move it away and run again: the lock file is made anew"
    with contextlib.suppress(FileNotFoundError):  # a device or FIFO is refused before it is opened
        mode = os.lstat(path).st_mode
        if stat.S_ISLNK(mode):
            raise LinkRefusedError(path, fix=link_fix)
        if not stat.S_ISREG(mode):
            raise LinkRefusedError(path, kind_of(mode), other_fix)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | NO_FOLLOW, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise LinkRefusedError(path, fix=link_fix) from None
        if exc.errno == errno.EISDIR:
            raise LinkRefusedError(path, "a directory", other_fix) from None
        if is_disk_full(exc):
            raise DiskFullError(path) from None
        raise
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):  # put there since the lstat
        os.close(fd)
        raise LinkRefusedError(path, kind_of(mode), other_fix)
    return fd


def _is_current(fd: int, path: Path) -> bool:
    """Whether ``fd`` is still the file at ``path``."""
    try:
        on_disk = os.lstat(path)
    except FileNotFoundError:
        return False
    mine = os.fstat(fd)
    return (mine.st_dev, mine.st_ino) == (on_disk.st_dev, on_disk.st_ino)


def _write_holder(fd: int, path: Path) -> None:
    me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}
    data = json.dumps(me).encode()
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, data, 0)
        os.fsync(fd)
    except OSError as exc:
        if is_disk_full(exc):
            raise DiskFullError(path) from None
        raise
