"""The same sweep on several executors, each into a new directory: wall time and speed-up.

Every run does the same cells with the same resources per cell (one training thread, one
evaluation worker), so runs differ only in how many cells run at once. Wall time is the whole
sweep as a user waits for it, worker processes (and Ray) starting included. The runs' results
are compared cell by cell: where a cell runs must not change what it computes.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from aia_engine.bench.sweep.config import Sweep
from aia_engine.bench.sweep.executors import make_executor
from aia_engine.bench.sweep.run import run_sweep
from aia_engine.bench.sweep.store import SweepStore
from aia_engine.errors import AiaError
from aia_engine.teach.loop import Resources

GOAL_SPEEDUP_2 = 1.7


class ScalingError(AiaError):
    pass


def measure_scaling(sweep: Sweep, root: Path, runs, say: Callable[[str], None]) -> dict:
    root = Path(root)
    directories = [root / f"{name}-{workers}" for name, workers in runs]
    taken = [str(d) for d in directories if d.exists()]
    if taken:
        raise ScalingError(
            f"a measurement needs new directories, and {', '.join(taken)} is already there "
            "(choose another --dir)"
        )
    resources = Resources(train_threads=1, eval_workers=1)
    measured, outcomes = [], []
    for (name, workers), directory in zip(runs, directories):
        say(f"-- {sweep.name} on {name} with {workers} worker(s), into {directory}")
        outcome = run_sweep(
            sweep, SweepStore(directory), make_executor(name, workers), resources, say
        )
        store = SweepStore(directory)
        outcomes.append(
            {
                c.id: [r["success_rate"] for r in store.result(c.id)["rounds"]]
                for c in sweep.cells
                if store.result(c.id)
            }
        )
        measured.append(
            {
                "executor": name,
                "workers": workers,
                "seconds": outcome.seconds,
                "complete": outcome.complete,
                "failed": sorted(outcome.failed),
            }
        )
    reference = measured[0]["seconds"]
    for m in measured:
        m["speedup"] = round(reference / m["seconds"], 3) if m["seconds"] else None
    differing = sorted(
        {
            cid
            for o in outcomes[1:]
            for cid in set(o) | set(outcomes[0])
            if o.get(cid) != outcomes[0].get(cid)
        }
    )
    return {
        "sweep": sweep.name,
        "cells": len(sweep.cells),
        "cpu_count": os.cpu_count(),
        "resources_per_cell": {"train_threads": 1, "eval_workers": 1},
        "runs": measured,
        "speedup_relative_to": f"{runs[0][0]} with {runs[0][1]} worker(s)",
        "goal_speedup_2_workers": GOAL_SPEEDUP_2,
        "results_identical": not differing,
        "cells_differing": differing,
    }
