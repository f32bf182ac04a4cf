"""What a worker does with one job of a sweep: prepare a shared base, or run a cell to its
result. Jobs are plain data and this module is importable everywhere, so any executor (a
spawned process, a Ray worker on another machine) can run them."""

from __future__ import annotations

import os
import socket
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import torch

from aia_engine.bench.sweep.config import Base, Cell
from aia_engine.bench.sweep.shared import base_session, cell_session, logging_progress
from aia_engine.bench.sweep.store import RESULT_SCHEMA, SweepStore
from aia_engine.teach.loop import Resources, run_session
from aia_engine.teach.report import round_record
from aia_engine.teach.simulated import teacher_for


@dataclass(frozen=True)
class Job:
    kind: str  # "base" or "cell"
    target: Base | Cell
    deps: tuple[str, ...] = ()  # ids of jobs that must finish first

    @property
    def id(self) -> str:
        return f"{self.kind}:{self.target.id}"


def run_job(sweep_dir: str, job: Job, resources: Resources, *_dependencies) -> dict:
    """Run ``job`` in the sweep at ``sweep_dir``; returns the cell's result (or the base's
    round-0 summary). ``_dependencies`` are the results of ``job.deps`` (Ray passes them)."""
    torch.set_num_threads(resources.train_threads)
    store = SweepStore(Path(sweep_dir))
    if job.kind == "base":
        session = base_session(store, job.target, resources)
        return {"base": job.target.id, "success_rate": session.state().evaluated[0]["success_rate"]}
    return run_cell(store, job.target, resources)


def run_cell(store: SweepStore, cell: Cell, resources: Resources) -> dict:
    finished = store.result(cell.id)
    if finished:
        return finished
    start = time.perf_counter()
    session = cell_session(store, cell, resources)
    run_session(
        session,
        teacher_for(session.spec),
        logging_progress(store.cell_dir(cell.id)),
        resources=resources,
    )
    result = cell_result(store, cell, session, resources, time.perf_counter() - start)
    store.write_result(cell, result)
    return result


def cell_result(
    store: SweepStore, cell: Cell, session, resources: Resources, seconds: float
) -> dict:
    """What the report needs from a finished cell: every evaluated round's record."""
    evaluated = sorted(session.state().evaluated)
    return {
        "schema": RESULT_SCHEMA,
        **cell.as_dict(),
        "work": cell.work_key(),
        "base": cell.base.id,
        "session": os.path.relpath(session.path, store.path),
        "rounds": [round_record(session, r) for r in evaluated],
        "final_round": evaluated[-1],
        "resources": asdict(resources),
        "host": socket.gethostname(),
        # The run that finished the cell (of a resumed cell, only its own part).
        "run_seconds": round(seconds, 2),
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def same_configuration(cell: Cell, result: dict) -> dict:
    """``result`` (of a cell computing the same thing under another method name) as ``cell``'s."""
    return {**result, **cell.as_dict(), "same_configuration_as": result["id"]}
