"""Atomic file writes: temporary file in the same directory, fsync, rename, fsync the directory.

A reader sees either the old file or the complete new one, never a torn write. A failed write
removes its temporary file; a crash leaves at most a ``*.tmp-PID`` file behind, which readers
ignore and the next write of the same file removes (its process is gone). A full disk raises
``DiskFullError`` naming the file, with nothing half-written left. The temporary is created new
(``O_EXCL | O_NOFOLLOW``), so a link planted under its name is never written through; the rename
replaces a link at ``path`` itself, never its target. Given ``inside`` (the session), the
directories from there down to ``path`` are checked not to be links.
"""

from __future__ import annotations

import errno
import glob
import os
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from aia_engine.data.safe_paths import (
    create_exclusive, make_directories_inside, real_directories, remove_empty_directories,
)
from aia_engine.errors import AiaError

TMP_MARK = ".tmp-"
NO_SPACE = frozenset({errno.ENOSPC, errno.EDQUOT})


class DiskFullError(AiaError):
    """No space (or no quota) left on the device while writing ``path``."""

    def __init__(self, path: Path) -> None:
        super().__init__(f"the disk is full: no space left on the device to write {path}")
        self.path = Path(path)


def is_disk_full(exc: OSError) -> bool:
    return exc.errno in NO_SPACE


def write_atomic(path: Path, write: Callable[[BinaryIO], None], inside: Path | None = None) -> None:
    path = Path(path)
    if inside is not None:
        real_directories(inside, path.parent)
    remove_dead_temporaries(path)
    tmp = path.with_name(f"{path.name}{TMP_MARK}{os.getpid()}")
    try:
        try:
            fd = create_exclusive(tmp)
        except FileExistsError:  # left by a dead process that had this pid, or planted: never reused
            tmp.unlink()
            fd = create_exclusive(tmp)
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and is_disk_full(exc):
            raise DiskFullError(path) from None
        raise
    fsync_dir(path.parent)


def write_bytes_atomic(path: Path, data: bytes, inside: Path | None = None) -> None:
    write_atomic(path, lambda f: f.write(data), inside)


def write_bytes_inside(root: Path, relative: str | Path, data: bytes) -> Path:
    """Write ``root/relative`` atomically, making its missing directories (never through a link);
    a write that fails removes the directories it made, so nothing is left half-made."""
    path = Path(root) / relative
    made = make_directories_inside(root, path.parent)
    try:
        write_bytes_atomic(path, data, inside=root)
    except BaseException:
        remove_empty_directories(made)
        raise
    return path


def temporary_owner(path: Path) -> int | None:
    """The pid in a temporary file's name (``x.npz.tmp-123`` -> 123), else None."""
    _, mark, pid = path.name.rpartition(TMP_MARK)
    return int(pid) if mark and pid.isdigit() else None


def remove_dead_temporaries(path: Path) -> None:
    """Remove what crashed writes of ``path`` left: temporaries whose process is gone."""
    for tmp in path.parent.glob(f"{glob.escape(path.name)}{TMP_MARK}*"):
        owner = temporary_owner(tmp)
        if owner is not None and owner != os.getpid() and not process_alive(owner):
            tmp.unlink(missing_ok=True)


def process_alive(pid: int) -> bool:
    """Whether a process with ``pid`` runs on this host (one we may not signal counts)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def fsync_dir(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
