"""Reading and writing a session's files without following links or blocking on special files.

A session directory holds whatever a user, a crash or a crafted archive left there. Readers open
only regular files: ``lstat`` first, then ``O_NOFOLLOW | O_NONBLOCK`` and an ``fstat`` check, so
a FIFO, a device, a socket or a symbolic link is refused at once instead of hanging the reader or
reading elsewhere. Writers never follow a link out of the session: the directories they write
into are checked with ``lstat`` from the session down, new files are created with
``O_EXCL | O_NOFOLLOW``, and a refusal names the link and what to do about it.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
from pathlib import Path

from aia_engine.errors import AiaError

NO_FOLLOW = os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC


def kind_of(mode: int) -> str:
    """What a file is, for a message (``a FIFO (named pipe)``)."""
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISREG(mode):
        return "a regular file"
    return "not a regular file"


class NotRegularFileError(AiaError, OSError):
    """``path`` is not a regular file (a link, a FIFO, a device, a directory): it is not opened.

    An ``OSError`` too, so that every reader which handles an unreadable file handles this one."""

    def __init__(self, path: Path, kind: str) -> None:
        message = f"{path} is {kind}, not a regular file; the studio opens only regular files: replace it"
        super().__init__(message)
        self.path, self.kind = Path(path), kind
        self.strerror = f"{kind}, not a regular file"

    def __str__(self) -> str:
        return self.args[0]


class LinkRefusedError(AiaError):
    """A file or directory the studio would write through is a symbolic link (or, where a
    directory belongs, something else): nothing is written, and the message says what to do."""

    def __init__(self, path: Path, kind: str = "a symbolic link", fix: str | None = None) -> None:
        path = Path(path)
        shown = kind
        if kind == "a symbolic link":
            with contextlib.suppress(OSError):
                shown = f"a symbolic link to {os.readlink(path)}"
            fix = fix or ("the studio never writes through a link out of a session: replace the link "
                          "with a copy of what it points to, or remove it, and run again")
        else:
            fix = fix or "the studio needs a directory there: move it away and run again"
        super().__init__(f"{path} is {shown}; {fix}")
        self.path, self.kind = path, kind


def open_regular(path: Path, flags: int = os.O_RDONLY) -> int:
    """A descriptor for ``path`` if it is a regular file (not followed if it is a link); blocking
    mode, ready to use. Anything else raises ``NotRegularFileError`` without being opened (a FIFO
    or device is at most opened non-blocking, which never waits, and closed at once)."""
    path = Path(path)
    mode = os.lstat(path).st_mode  # FileNotFoundError as for open()
    if not stat.S_ISREG(mode):
        raise NotRegularFileError(path, kind_of(mode))
    try:
        fd = os.open(path, flags | NO_FOLLOW)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise NotRegularFileError(path, "a symbolic link") from None
        if exc.errno in (errno.ENXIO, errno.EISDIR):  # swapped for a FIFO or a directory meanwhile
            raise NotRegularFileError(path, "not a regular file") from None
        raise
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise NotRegularFileError(path, kind_of(mode))
        fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
    except BaseException:
        os.close(fd)
        raise
    return fd


def open_regular_file(path: Path):
    """``open_regular`` as a binary file object (``with open_regular_file(p) as f``)."""
    return os.fdopen(open_regular(path), "rb")


def read_regular(path: Path) -> bytes:
    """The bytes of a regular file; anything else raises ``NotRegularFileError``."""
    with open_regular_file(path) as f:
        return f.read()


def create_exclusive(path: Path, mode: int = 0o666) -> int:
    """A new regular file at ``path`` for writing: never an existing file, never through a link."""
    return os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, mode)


def real_directories(root: Path, directory: Path) -> list[Path]:
    """The directories from below ``root`` down to ``directory`` (which lies inside ``root``),
    each checked with ``lstat``: a link or a file among them raises ``LinkRefusedError``. The
    ones that do not exist yet are returned (missing ones below them are not checked)."""
    root, directory = Path(root), Path(directory)
    missing = []
    current = root
    for part in directory.relative_to(root).parts:
        current = current / part
        try:
            mode = os.lstat(current).st_mode
        except FileNotFoundError:
            missing.append(current)
            continue
        if missing:
            continue
        if not stat.S_ISDIR(mode):
            raise LinkRefusedError(current, kind_of(mode))
    return missing


def refuse_links(root: Path, names: tuple[str, ...]) -> None:
    """Raise ``LinkRefusedError`` for the first of ``names`` (relative to ``root``) that is a link."""
    for name in names:
        path = Path(root) / name
        try:
            if stat.S_ISLNK(os.lstat(path).st_mode):
                raise LinkRefusedError(path)
        except FileNotFoundError:
            continue


def make_directories_inside(root: Path, directory: Path) -> list[Path]:
    """Make ``directory`` and the missing directories above it, up to ``root``, refusing links
    (an existing link is never followed, and one made meanwhile fails the ``mkdir``); returns the
    directories it made, top first."""
    made = []
    try:
        for path in real_directories(root, directory):
            os.mkdir(path)
            made.append(path)
    except BaseException:
        remove_empty_directories(made)
        raise
    for path in made:  # a link put in place of one of them after the mkdir would show here
        real_directories(root, path)
    return made


def remove_empty_directories(made: list[Path]) -> None:
    """Undo ``make_directories_inside``: remove what it made, deepest first, if still empty."""
    for path in reversed(made):
        try:
            os.rmdir(path)
        except OSError:
            return
