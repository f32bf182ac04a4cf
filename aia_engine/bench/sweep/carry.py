"""A sweep's unfinished part as one file, to resume it where its directory is gone.

An archive (``SweepStore.archive``) keeps what finished; a pack keeps the rest that a resumed
sweep needs: the directory of every cell of the sweep's manifests that has no result yet
(its session, resumable mid-round), and of every base such a cell still needs. Pre-training a
base takes hours; its resume checkpoint, in the pack, keeps them. Unpacked into a copy of the
archive, the sweep resumes where it stopped.

    PACK.tar.gz
      carried.json                    the commit the sweep ran at, when and what was packed
      cells/TASK/METHOD/sS[-HASH]/    as in the sweep, less lock files
      shared/TASK/sS-dN-HASH/

Unpacking reads the tar with Python's ``data`` filter (no absolute paths, no ``..``, no links
out of the directory, no devices) and refuses any member that is not under cells/ or shared/
or that would overwrite a file: it only adds what is not there.
"""

from __future__ import annotations

import io
import json
import os
import tarfile
import time
from pathlib import Path

from aia_engine.bench.sweep.config import Cell
from aia_engine.bench.sweep.store import SweepStore
from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.data.lock import LOCK_NAME
from aia_engine.errors import AiaError

CARRIED = "carried.json"
PLACES = ("cells", "shared")


class CarryError(AiaError):
    pass


def unfinished_dirs(store: SweepStore) -> list[Path]:
    """The directories a resumed sweep needs and an archive leaves out, relative to the sweep:
    each started cell without a result, and the base of each cell without a result that has
    no session yet (a cell with a session holds its round 0 itself)."""
    cells = {
        Cell(c["task"], c["method"], c["seed"], tuple(sorted(c["settings"].items())))
        for m in store.manifests()
        for c in m["cells"]
    }
    dirs = set()
    for cell in cells:
        if store.result(cell.id) is not None:
            continue
        if store.cell_dir(cell.id).is_dir():
            dirs.add(store.cell_dir(cell.id))
        if not store.session_path(cell.id).exists() and store.base_dir(cell.base).is_dir():
            dirs.add(store.base_dir(cell.base))
    return sorted(d.relative_to(store.path) for d in dirs)


def pack(store: SweepStore, out: Path, commit: str | None = None) -> list[Path]:
    """Write the unfinished directories of ``store`` to ``out`` (a gzipped tar), with a
    ``carried.json`` naming ``commit``; returns the directories. Refused while a sweep writes
    to ``store``: a session mid-write is not one to resume."""
    with store.lock():
        dirs = unfinished_dirs(store)
        carried = {"commit": commit, "packed_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                   "dirs": [str(d) for d in dirs]}
        buffer = io.BytesIO()
        with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
            data = (json.dumps(carried, indent=2) + "\n").encode()
            info = tarfile.TarInfo(CARRIED)
            info.size, info.mtime = len(data), int(time.time())
            tar.addfile(info, io.BytesIO(data))
            for d in dirs:
                tar.add(store.path / d, arcname=str(d), filter=_without_locks)
    write_bytes_atomic(Path(out), buffer.getvalue())
    return dirs


def _without_locks(info: tarfile.TarInfo) -> tarfile.TarInfo | None:
    return None if os.path.basename(info.name) == LOCK_NAME else info


def unpack(file: Path, store: SweepStore, commit: str | None = None) -> dict:
    """Add the pack at ``file`` to the sweep directory of ``store``; returns its carried.json.
    With ``commit``, a pack made at another commit is refused: a sweep resumes at the code it
    started with. Nothing is written when anything is refused."""
    try:
        tar = tarfile.open(file, mode="r:gz")
    except FileNotFoundError:
        raise CarryError(f"{file}: no such file") from None
    except (tarfile.TarError, OSError, EOFError):
        raise CarryError(f"{file}: not a pack (a gzipped tar by `aia bench pack`); make it again") from None
    with tar:
        try:
            members = tar.getmembers()
            carried = json.loads(tar.extractfile(CARRIED).read())
        except (KeyError, AttributeError, ValueError, tarfile.TarError, OSError, EOFError):
            raise CarryError(f"{file}: damaged or not a pack (no readable {CARRIED}); make it again") from None
        if commit and carried.get("commit") != commit:
            raise CarryError(
                f"{file} was packed by a sweep at {carried.get('commit') or 'no named commit'}, "
                f"not {commit}: resume it from a worktree at that commit"
            )
        files = [m for m in members if m.name != CARRIED]
        for m in files:
            if Path(m.name).parts[0] not in PLACES or not (m.isfile() or m.isdir() or m.islnk()):
                raise CarryError(f"{file}: {m.name} is not a file of a sweep's cells/ or shared/; make the pack again")
            target = store.path / m.name
            if not m.isdir() and (target.exists() or target.is_symlink()):
                raise CarryError(
                    f"{target} exists: this sweep directory has that part already; unpack into "
                    "a fresh copy of the archive"
                )
        store.path.mkdir(parents=True, exist_ok=True)
        with store.lock():
            try:
                tar.extractall(store.path, members=files, filter="data")
            except (tarfile.TarError, OSError, EOFError) as error:
                raise CarryError(f"{file}: cannot be unpacked ({error}); make the pack again") from None
    return carried

