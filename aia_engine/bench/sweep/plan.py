"""What a sweep still has to do, given what its directory holds.

A cell with a result is finished (skipped). A cell computing the same thing as a finished one
under another method name gets a copy of that result. Of the rest, one cell per computation
runs; the others are copied from it when it finishes. A cell whose session does not exist yet
waits for its base, unless the base is finished already.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from aia_engine.bench.sweep.config import Cell, Sweep
from aia_engine.bench.sweep.jobs import Job
from aia_engine.bench.sweep.shared import base_finished
from aia_engine.bench.sweep.store import SweepStore


@dataclass
class Plan:
    finished: list[Cell] = field(default_factory=list)
    copies: list[tuple[Cell, dict]] = field(
        default_factory=list
    )  # (cell, the finished result it shares)
    jobs: list[Job] = field(default_factory=list)  # bases first, then cells
    followers: dict[str, list[Cell]] = field(
        default_factory=dict
    )  # cell id -> cells copied from it


def plan_sweep(sweep: Sweep, store: SweepStore) -> Plan:
    plan = Plan()
    done_work = store.finished_by_work()
    leaders: dict[str, Cell] = {}
    for cell in sweep.cells:
        if store.result(cell.id) is not None:
            plan.finished.append(cell)
            continue
        key = cell.work_key()
        if key in done_work:
            plan.copies.append((cell, done_work[key]))
        elif key in leaders:
            plan.followers[leaders[key].id].append(cell)
        else:
            leaders[key] = cell
            plan.followers[cell.id] = []
    base_jobs: dict[str, Job] = {}
    cell_jobs = []
    for cell in leaders.values():
        deps: tuple[str, ...] = ()
        if not store.session_path(cell.id).exists() and not base_finished(store, cell.base):
            job = base_jobs.setdefault(cell.base.id, Job("base", cell.base))
            deps = (job.id,)
        cell_jobs.append(Job("cell", cell, deps))
    plan.jobs = [*base_jobs.values(), *cell_jobs]
    return plan
