"""How long a sweep's remaining jobs should take, judged from jobs like them that finished in
the same directory: what an operator needs to plan a run on a small machine.

A job is timed by the median of finished jobs of the same kind, task, method and settings;
failing that, of the same kind, method and settings on any task. The wall time is the jobs
laid, in the order the sweep runs them, on whichever worker is free first.
"""

from __future__ import annotations

import heapq
import json
import statistics
from dataclasses import dataclass
from pathlib import Path

from aia_engine.bench.sweep.config import ROUND0_SETTINGS
from aia_engine.bench.sweep.jobs import Job
from aia_engine.bench.sweep.store import RESULT, SweepStore
from aia_engine.data.journal import JournalError, read_journal

ANY_TASK = "*"


@dataclass(frozen=True)
class Estimate:
    seconds: float  # wall time of the timed jobs on the workers
    timed: int  # jobs with a comparable finished job
    untimed: int  # jobs with none: not in ``seconds``


def job_keys(job: Job) -> tuple[tuple, tuple]:
    """The exact and the any-task key of what ``job`` computes."""
    if job.kind == "base":
        what = json.dumps(
            {**{k: getattr(job.target, k) for k in ROUND0_SETTINGS}, "method": job.target.method},
            sort_keys=True,
        )
        return ("base", job.target.task, what), ("base", ANY_TASK, what)
    cell = job.target
    what = cell.method + json.dumps(cell.setting, sort_keys=True)
    return ("cell", cell.task, what), ("cell", ANY_TASK, what)


def known_seconds(store: SweepStore) -> dict[tuple, list[float]]:
    """Seconds of every finished cell and base in ``store``, under both of their keys."""
    known: dict[tuple, list[float]] = {}

    def add(task: str, kind: str, what: str, seconds: float) -> None:
        for key in ((kind, task, what), (kind, ANY_TASK, what)):
            known.setdefault(key, []).append(seconds)

    for path in sorted((store.path / "cells").glob(f"**/{RESULT}")):
        result = json.loads(path.read_text())
        if not result.get("same_configuration_as") and "run_seconds" in result:
            what = result["method"] + json.dumps(result["settings"], sort_keys=True)
            add(result["task"], "cell", what, result["run_seconds"])
    for journal in sorted((store.path / "shared").glob("*/*/session/journal.jsonl")):
        timed = _base_seconds(journal)
        if timed is not None:
            spec, seconds = timed
            round0 = {"demos": spec["initial_demos"], "pretrain_updates": spec["pretrain_updates"],
                      "eval_episodes": spec["eval_episodes"], "method": spec["method"]}
            add(spec["task"], "base", json.dumps(round0, sort_keys=True), seconds)
    return known


def _base_seconds(journal: Path) -> tuple[dict, float] | None:
    """A finished base session's spec and seconds from its creation to its end."""
    try:
        events = read_journal(journal).events
    except JournalError:
        return None
    if not events or events[0]["event"] != "created" or events[-1]["event"] != "finished":
        return None
    return events[0]["spec"], events[-1]["time"] - events[0]["time"]


def job_seconds(keys: list[tuple[tuple, tuple]], known: dict[tuple, list[float]]) -> list[float | None]:
    """Each job's expected seconds: the median of its exact key, else of its any-task key."""
    out: list[float | None] = []
    for exact, loose in keys:
        times = known.get(exact) or known.get(loose)
        out.append(statistics.median(times) if times else None)
    return out


def wall_seconds(durations: list[float], workers: int) -> float:
    """The jobs, in order, each on the worker free first: when the last one ends."""
    free = [0.0] * max(1, workers)
    for d in durations:
        heapq.heapreplace(free, free[0] + d)
    return max(free)


def estimate(jobs: list[Job], store: SweepStore, workers: int) -> Estimate:
    seconds = job_seconds([job_keys(j) for j in jobs], known_seconds(store))
    timed = [s for s in seconds if s is not None]
    return Estimate(wall_seconds(timed, workers), len(timed), len(seconds) - len(timed))
