"""One writer per session: a lock file holding the writer's pid, host and start time.

The file is created with O_EXCL, so two processes cannot both take it. A lock whose process
is gone (same host, pid not running) is stale and is taken over.
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

from aia_engine.errors import AiaError

LOCK_NAME = "lock"


class SessionLockedError(AiaError):
    def __init__(self, session: Path, holder: dict) -> None:
        started = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(holder.get("started", 0)))
        super().__init__(
            f"{session} is being written by process {holder.get('pid')} on {holder.get('host')} "
            f"(since {started}); wait for it to finish or stop it"
        )
        self.holder = holder


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class SessionLock:
    def __init__(self, session: Path) -> None:
        self.session = Path(session)
        self.path = self.session / LOCK_NAME
        self.held = False

    def holder(self) -> dict | None:
        try:
            return json.loads(self.path.read_text())
        except FileNotFoundError:
            return None
        except (json.JSONDecodeError, UnicodeDecodeError):
            return {}  # a torn lock file: its writer died while writing it

    def acquire(self) -> "SessionLock":
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                holder = self.holder()
                if holder is None:
                    continue  # released meanwhile
                if self._stale(holder):
                    self.path.unlink(missing_ok=True)
                    continue
                raise SessionLockedError(self.session, holder) from None
            with os.fdopen(fd, "w") as f:
                json.dump(me, f)
                f.flush()
                os.fsync(f.fileno())
            self.held = True
            return self
        raise SessionLockedError(self.session, self.holder() or {})

    def _stale(self, holder: dict) -> bool:
        if not holder:
            return True
        same_host = holder.get("host") == socket.gethostname()
        return same_host and not _alive(int(holder.get("pid", -1)))

    def release(self) -> None:
        if self.held:
            self.path.unlink(missing_ok=True)
            self.held = False

    def __enter__(self) -> "SessionLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
