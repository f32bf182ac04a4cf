"""The session journal: an append-only file of JSON lines, the source of truth on resume.

Each event is one line, written and fsynced before the call returns; an event is committed
once its newline is on disk. A crash can leave at most one torn last line, which readers skip
and ``repair`` cuts off. An append that fails (a full disk) takes back what it wrote, so the
journal stays as it was. The journal is opened only as a regular file, never through a link.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from aia_engine.data.atomic import DiskFullError, is_disk_full
from aia_engine.data.safe_paths import NotRegularFileError, open_regular, read_regular
from aia_engine.errors import AiaError

# The fields that place an event's work in the session: readers index by them, so an event
# without them (whole numbers) is damaged.
LOCATORS = {
    "demo_saved": ("index",),
    "episode_saved": ("round", "index"),
    "trained": ("round",),
    "evaluated": ("round",),
}


class JournalError(AiaError):
    pass


@dataclass
class JournalRead:
    events: list[dict]
    torn_tail: bytes  # bytes after the last complete line (empty when the journal is whole)
    valid_bytes: int  # length of the committed part


def parse_event(line: bytes) -> dict:
    """One journal line as an event; ``ValueError`` says what is wrong with it."""
    try:
        event = json.loads(line)
    except RecursionError:
        raise ValueError("is nested too deeply to be an event") from None
    except ValueError:  # invalid JSON or UTF-8, or a number too long to read
        raise ValueError("is not valid JSON") from None
    if not isinstance(event, dict) or not isinstance(event.get("event"), str):
        raise ValueError("is not a journal event")
    for name in LOCATORS.get(event["event"], ()):
        value = event.get(name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise ValueError(f"is a {event['event']} event without a whole-number {name!r}")
    return event


def split_lines(raw: bytes) -> tuple[list[bytes], bytes]:
    """The complete lines of a journal (without their newlines), and the torn bytes after the last."""
    end = raw.rfind(b"\n") + 1
    return raw[:end].split(b"\n")[:-1], raw[end:]


def read_journal(path: Path) -> JournalRead:
    """All committed events; a damaged line before the last raises, naming the line."""
    path = Path(path)
    try:
        raw = read_regular(path)
    except FileNotFoundError:
        raise JournalError(f"{path}: no journal (is this a session directory?)") from None
    except NotRegularFileError as exc:
        raise JournalError(f"{path}: is {exc.kind}, not a journal; run `aia doctor` on the session") from None
    lines, torn = split_lines(raw)
    events = []
    for number, line in enumerate(lines, start=1):
        try:
            events.append(parse_event(line))
        except ValueError as exc:
            raise JournalError(f"{path}: line {number} {exc}; run `aia doctor` on the session") from None
    return JournalRead(events, torn, len(raw) - len(torn))


class Journal:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def append(self, event: str, **fields) -> dict:
        record = {"event": event, "time": round(time.time(), 3), **fields}
        line = (json.dumps(record, sort_keys=True) + "\n").encode()
        try:
            fd = open_regular(self.path, os.O_WRONLY | os.O_APPEND)
        except FileNotFoundError:
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
        except NotRegularFileError as exc:
            raise JournalError(f"{self.path} is {exc.kind}, not a journal: the studio never writes through "
                               "a link or into a special file; run `aia doctor` on the session") from None
        try:
            before = os.fstat(fd).st_size
            try:
                written = 0
                while written < len(line):  # a short write goes on; a full disk raises ENOSPC
                    written += os.write(fd, line[written:])
                os.fsync(fd)
            except OSError as exc:
                os.ftruncate(fd, before)  # no torn line left behind
                if is_disk_full(exc):
                    raise DiskFullError(self.path) from None
                raise
        finally:
            os.close(fd)
        return record

    def repair(self) -> bool:
        """Cut a torn last line off; returns whether there was one."""
        read = read_journal(self.path)
        if not read.torn_tail:
            return False
        fd = open_regular(self.path, os.O_RDWR)
        try:
            os.ftruncate(fd, read.valid_bytes)
            os.fsync(fd)
        finally:
            os.close(fd)
        return True
