"""Running a sweep: plan, execute, store each result the moment its cell ends, log the run."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

from aia_engine.bench.sweep.config import Sweep
from aia_engine.bench.sweep.jobs import Job, same_configuration
from aia_engine.bench.sweep.plan import plan_sweep
from aia_engine.bench.sweep.store import SweepStore
from aia_engine.teach.loop import Resources


@dataclass
class SweepOutcome:
    cells: int
    skipped: list[str] = field(default_factory=list)
    ran: list[str] = field(default_factory=list)
    copied: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)  # job id -> error
    seconds: float = 0.0

    @property
    def complete(self) -> bool:
        return (
            not self.failed and len(self.skipped) + len(self.ran) + len(self.copied) == self.cells
        )


def cell_resources(
    workers: int, eval_workers: int | None = None, cores: int | None = None
) -> Resources:
    """One training thread per cell, and evaluation workers so that ``workers`` cells side by
    side use the machine's cores and no more."""
    cores = cores or os.cpu_count() or 1
    return Resources(train_threads=1, eval_workers=eval_workers or max(1, cores // workers))


def run_sweep(
    sweep: Sweep, store: SweepStore, executor, resources: Resources, say: Callable[[str], None]
) -> SweepOutcome:
    """Run what ``sweep`` still lacks in ``store``; ``say`` gets one line per event."""
    outcome = SweepOutcome(cells=len(sweep.cells))
    start = time.perf_counter()

    def line(text: str) -> None:
        done = len(outcome.skipped) + len(outcome.ran) + len(outcome.copied)
        say(f"[{done}/{outcome.cells} cells, {_clock(time.perf_counter() - start)}] {text}")

    with store.lock():
        store.write_manifest(sweep)
        plan = plan_sweep(sweep, store)
        for cell in plan.finished:
            outcome.skipped.append(cell.id)
            note = "finished earlier"
            if store.result(cell.id)["work"] != cell.work_key():
                note += "; its method has been redefined since: delete its directory to redo it"
            line(f"skipped {cell.id} ({note})")
        for cell, result in plan.copies:
            store.write_result(cell, same_configuration(cell, result))
            outcome.copied.append(cell.id)
            line(f"copied {cell.id}: the same configuration as {result['id']}, finished earlier")

        def on_done(job: Job, result: dict | None, error: BaseException | None) -> None:
            if error is not None:
                outcome.failed[job.id] = f"{type(error).__name__}: {error}"
                line(f"FAILED {job.id}: {outcome.failed[job.id]}")
                for follower in plan.followers.get(job.target.id, []):
                    outcome.failed[f"cell:{follower.id}"] = f"not run: {job.id} failed"
            elif job.kind == "base":
                line(
                    f"shared {job.target.id}: round 0 ready (BC success {result['success_rate']:.0%})"
                )
            else:
                outcome.ran.append(job.target.id)
                line(f"done {job.target.id} in {_clock(result['run_seconds'])}: {_final(result)}")
                for follower in plan.followers[job.target.id]:
                    store.write_result(follower, same_configuration(follower, result))
                    outcome.copied.append(follower.id)
                    line(f"copied {follower.id}: the same configuration as {job.target.id}")

        if plan.jobs:
            executor.run(plan.jobs, str(store.path.resolve()), resources, on_done)
        outcome.seconds = round(time.perf_counter() - start, 2)
        store.record_run(
            sweep=sweep.name,
            source=sweep.source,
            **executor.describe(),
            resources=asdict(resources),
            cells=outcome.cells,
            ran=len(outcome.ran),
            skipped=len(outcome.skipped),
            copied=len(outcome.copied),
            failed=sorted(outcome.failed),
            seconds=outcome.seconds,
        )
    return outcome


def _final(result: dict) -> str:
    last = result["rounds"][-1]
    return f"success {last['success_rate']:.0%} after round {last['round']}"


def _clock(seconds: float) -> str:
    minutes, s = divmod(round(seconds), 60)
    return f"{minutes // 60}:{minutes % 60:02d}:{s:02d}" if minutes >= 60 else f"{minutes}:{s:02d}"
