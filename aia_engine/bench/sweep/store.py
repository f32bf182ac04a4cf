"""A sweep directory: every cell's session and result, the shared round-0 sessions, the sweeps
run into it.

    SWEEP/
      lock                      held by the one `aia bench sweep` writing here
      runs.jsonl                one line per run: sweep, executor, workers, cells, wall time
      sweeps/NAME.json          the cells of sweep NAME run so far (the report reads these)
      shared/TASK/sS-dN-HASH/
        session/                a base session: demonstrations, BC pre-training, evaluation
        log.txt                 what it said while it ran
      cells/TASK/METHOD/sS[-HASH]/
        session/                the cell's teaching session (its round 0 linked from shared/)
        result.json             written atomically when the cell is done: a cell with one is
                                finished, and a re-run skips it
        log.txt                 what the cell's session said while it ran

Cells are keyed by id, not by sweep, so presets run into one directory share every cell they
have in common (table2's cells are fig7's).

An archive (``SweepStore.archive``) is the same layout less the sessions: the manifests, the
runs, each cell's result.json (naming the commit that computed it) and log.txt, and the journal
of each finished cell and base as ``journal.jsonl`` beside where its session was (and, for a base
another sweep made again, that sweep's journal in ``made-again/HASH.jsonl`` beside it). It is small
enough to commit, `aia bench report` and `aia bench cost` read it as they read the sweep, and a
sweep re-run into a copy of it skips the cells it holds.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from aia_engine.bench.sweep.config import Base, Cell, Sweep, preset_size
from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.data.journal import Journal, read_journal
from aia_engine.data.lock import SessionLock
from aia_engine.data.session import JOURNAL, Session
from aia_engine.errors import AiaError

RESULT = "result.json"
MADE_AGAIN = "made-again"  # an archived base's folder of the journals of sweeps that made it again
RESULT_SCHEMA = 1


class StoreError(AiaError):
    pass


class SweepStore:
    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    # -- layout --------------------------------------------------------------------------

    def cell_dir(self, cell_id: str) -> Path:
        return self.path / "cells" / cell_id

    def session_path(self, cell_id: str) -> Path:
        return self.cell_dir(cell_id) / "session"

    def result_path(self, cell_id: str) -> Path:
        return self.cell_dir(cell_id) / RESULT

    def base_dir(self, base: Base) -> Path:
        return self.path / "shared" / base.id

    def base_session_path(self, base: Base) -> Path:
        return self.base_dir(base) / "session"

    def manifest_path(self, name: str) -> Path:
        return self.path / "sweeps" / f"{name}.json"

    # -- results -------------------------------------------------------------------------

    def result(self, cell_id: str) -> dict | None:
        """The finished cell's result, or None when it has not finished."""
        return read_result(self.result_path(cell_id))

    def write_result(self, cell: Cell, result: dict) -> None:
        path = self.result_path(cell.id)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(path, (json.dumps(result, indent=2) + "\n").encode())

    def finished_by_work(self) -> dict[str, dict]:
        """Finished results by what they computed (see ``Cell.work_key``), the first of each."""
        out: dict[str, dict] = {}
        for path in sorted((self.path / "cells").glob(f"**/{RESULT}")):
            result = read_result(path)
            if not result.get("same_configuration_as"):
                out.setdefault(result["work"], result)
        return out

    # -- sweeps --------------------------------------------------------------------------

    def lock(self) -> SessionLock:
        """One writer per sweep directory (the session lock, on the directory)."""
        self.path.mkdir(parents=True, exist_ok=True)
        return SessionLock(self.path)

    def write_manifest(self, sweep: Sweep) -> None:
        """Record ``sweep``'s cells, keeping those of earlier runs that this run left out with
        ``--tasks`` or ``--seeds``, so a sweep run a few tasks at a time reports as one. It
        keeps the whole preset's size as the running code defines it (``preset_cells``): a
        preset changed later must not change what an archived report says of its run."""
        path = self.manifest_path(sweep.name)
        path.parent.mkdir(parents=True, exist_ok=True)
        manifest = with_preset_cells(sweep.as_dict())
        if path.exists():
            manifest["cells"] = merged_cells(json.loads(path.read_text())["cells"], manifest["cells"])
        write_bytes_atomic(path, manifest_bytes(manifest))

    def manifests(self) -> list[dict]:
        return [json.loads(p.read_text()) for p in sorted((self.path / "sweeps").glob("*.json"))]

    def record_run(self, **fields) -> None:
        Journal(self.path / "runs.jsonl").append("run", **fields)

    def runs(self) -> list[dict]:
        path = self.path / "runs.jsonl"
        return read_journal(path).events if path.exists() else []

    def archive(self, to: Path, commit: str | None = None) -> list[Path]:
        """Copy what the reports, `aia bench cost` and a resumed sweep need, and no session, into
        ``to``: the manifests, runs.jsonl, each finished cell's result.json with its log.txt, and
        the journals of finished cells and bases beside them (``journal.jsonl``, next to where
        the session was: a resumed sweep never takes it for a session). A run that found every
        cell done is left out of the archived runs.jsonl: re-running a sweep to resume it adds
        nothing to commit.

        A manifest written by code that did not record its preset's size gets it as this
        checkout defines the preset (the sweep's own commit runs before it is archived).

        Each archived result names the commit of the code that computed it (``commit``): the one
        it already names, else the one the archive's copy names (a cell archived before keeps its
        commit), else ``commit``, the commit of the code this sweep ran (see ``stamped``).

        A base's journal already in the archive stays as it is: the cells archived before were
        trained from that base, and another sweep that made the base again at the same path
        (another host, another commit) must not rewrite their history or their cost. That
        sweep's own journal goes beside it, as ``made-again/HASH.jsonl`` (HASH of its bytes, so
        archiving it twice keeps one copy): the time spent making the base again is still time
        the sweep took, and `aia bench cost` counts it."""
        as_is = [self.path / "runs.jsonl", *sorted((self.path / "sweeps").glob("*.json"))]
        journals = []  # each session's journal, kept in the folder that held the session
        for result in sorted((self.path / "cells").glob(f"**/{RESULT}")):
            as_is += [result, result.with_name("log.txt")]
            journals.append(result.parent / "session" / JOURNAL)
        bases = set()
        for base in sorted((self.path / "shared").glob("*/*/session")):
            if (base / JOURNAL).is_file() and Session.open(base).state().finished:
                bases.add(base / JOURNAL)
        journals += sorted(bases)
        places = [(source, source) for source in as_is] + [(j, j.parent.parent / JOURNAL) for j in journals]
        copied = []
        for source, place in places:
            if source.is_file():
                target = Path(to) / place.relative_to(self.path)
                if source in bases and target.is_file():
                    data = source.read_bytes()
                    if data == target.read_bytes():
                        continue
                    target = target.parent / MADE_AGAIN / f"{hashlib.sha256(data).hexdigest()[:12]}.jsonl"
                    if target.is_file():
                        continue
                target.parent.mkdir(parents=True, exist_ok=True)
                if source.name == RESULT:
                    data = stamped(source, target, commit)
                elif source == self.path / "runs.jsonl":
                    data = runs_that_did_work(source.read_bytes())
                elif source.parent == self.path / "sweeps":
                    data = manifest_with_preset_cells(source.read_bytes())
                else:
                    data = source.read_bytes()
                write_bytes_atomic(target, data)
                copied.append(target)
        return copied

    @staticmethod
    def log(directory: Path, text: str) -> None:
        """A line in ``directory``/log.txt: where a long cell stands (`tail -f` it)."""
        directory.mkdir(parents=True, exist_ok=True)
        with open(directory / "log.txt", "a") as f:
            f.write(f"{time.strftime('%H:%M:%S')} {text}\n")


def runs_that_did_work(runs: bytes) -> bytes:
    """The lines of a runs.jsonl less the runs that ran, copied and failed no cell."""
    kept = []
    for line in runs.splitlines(keepends=True):
        try:
            run = json.loads(line)
        except ValueError:  # a torn last line is kept as it is
            run = {}
        idle = isinstance(run, dict) and run.get("event") == "run" and run.get("ran") == 0 \
            and run.get("copied") == 0 and not run.get("failed")
        if not idle:
            kept.append(line)
    return b"".join(kept)


def read_result(path: Path) -> dict | None:
    """The result.json at ``path``, or None when there is none; a damaged one is refused with
    the fix rather than taken for an unfinished cell."""
    try:
        return parsed_result(path.read_bytes(), path)
    except FileNotFoundError:
        return None


def parsed_result(data: bytes, path: Path) -> dict:
    try:
        return json.loads(data)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise StoreError(f"{path} is damaged (not valid JSON); delete it to run the cell again") from None


def stamped(source: Path, archived: Path, commit: str | None) -> bytes:
    """The result at ``source`` naming the commit that computed it: its own; else that of the
    copy already at ``archived`` when that copy is the same result (a cell computed again is
    not); else ``commit``. Unchanged when none of them names one."""
    result = source.read_bytes()
    data = parsed_result(result, source)
    if data.get("commit"):
        return result
    try:
        earlier = json.loads(archived.read_text())
    except (FileNotFoundError, json.JSONDecodeError, UnicodeDecodeError):
        earlier = {}
    earlier_commit = earlier.pop("commit", None)
    if earlier_commit and earlier == data:
        commit = earlier_commit
    if not commit:
        return result
    return (json.dumps({**data, "commit": commit}, indent=2) + "\n").encode()


def merged_cells(earlier: list[dict], now: list[dict]) -> list[dict]:
    """The cells of a sweep's earlier runs, then this run's new ones: a run filtered with
    ``--tasks``, ``--seeds`` or ``--methods`` extends the sweep. An earlier cell of a method
    that this run has with other settings only is dropped: the sweep was changed, not extended."""

    def settings(c: dict) -> str:
        return json.dumps(c["settings"], sort_keys=True)

    now_settings: dict[str, set[str]] = {}
    for c in now:
        now_settings.setdefault(c["method"], set()).add(settings(c))
    by_id = {c["id"]: c for c in now}
    kept = [
        by_id.get(c["id"], c)
        for c in earlier
        if c["id"] in by_id or settings(c) in now_settings.get(c["method"], {settings(c)})
    ]
    seen = {c["id"] for c in kept}
    return kept + [c for c in now if c["id"] not in seen]


def with_preset_cells(manifest: dict) -> dict:
    """``manifest`` with its preset's size, unless it has one already."""
    if "preset_cells" not in manifest:
        manifest = {**manifest, "preset_cells": preset_size(manifest.get("source", ""))}
    return manifest


def manifest_with_preset_cells(data: bytes) -> bytes:
    manifest = json.loads(data)
    return data if "preset_cells" in manifest else manifest_bytes(with_preset_cells(manifest))


def manifest_bytes(manifest: dict) -> bytes:
    """A manifest as the store writes it, so an archived one reads as the sweep's own."""
    return (json.dumps(manifest, indent=2) + "\n").encode()
