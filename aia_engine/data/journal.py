"""The session journal: an append-only file of JSON lines, the source of truth on resume.

Each event is one line, written and fsynced before the call returns; an event is committed
once its newline is on disk. A crash can leave at most one torn last line, which readers skip
and ``repair`` cuts off.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from aia_engine.errors import AiaError


class JournalError(AiaError):
    pass


@dataclass
class JournalRead:
    events: list[dict]
    torn_tail: bytes  # bytes after the last complete line (empty when the journal is whole)
    valid_bytes: int  # length of the committed part


def read_journal(path: Path) -> JournalRead:
    """All committed events; a damaged line before the last raises, naming the line."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise JournalError(f"{path}: no journal (is this a session directory?)") from None
    end = raw.rfind(b"\n") + 1
    events = []
    for number, line in enumerate(raw[:end].splitlines(), start=1):
        try:
            event = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise JournalError(
                f"{path}: line {number} is not valid JSON; run `aia doctor` on the session"
            ) from None
        if not isinstance(event, dict) or "event" not in event:
            raise JournalError(f"{path}: line {number} is not a journal event")
        events.append(event)
    return JournalRead(events, raw[end:], end)


class Journal:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def append(self, event: str, **fields) -> dict:
        record = {"event": event, "time": round(time.time(), 3), **fields}
        line = (json.dumps(record, sort_keys=True) + "\n").encode()
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            written = os.write(fd, line)
            if written != len(line):
                raise OSError(f"short write to {self.path} ({written} of {len(line)} bytes)")
            os.fsync(fd)
        finally:
            os.close(fd)
        return record

    def repair(self) -> bool:
        """Cut a torn last line off; returns whether there was one."""
        read = read_journal(self.path)
        if not read.torn_tail:
            return False
        with open(self.path, "r+b") as f:
            f.truncate(read.valid_bytes)
            f.flush()
            os.fsync(f.fileno())
        return True
