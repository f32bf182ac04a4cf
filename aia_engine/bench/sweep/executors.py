"""Where a sweep's jobs run: a local pool of spawned processes, or Ray.

Both take jobs with dependencies (a cell waits for its shared base) and report each job as it
ends through ``on_done(job, result, error)``; a job whose dependency failed ends with a
``DependencyFailed`` error without running. Neither holds any state of its own: everything a
job does is on disk in the sweep directory, so a sweep stopped at any moment resumes.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import signal
import sys
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from aia_engine.bench.sweep.jobs import Job, run_job
from aia_engine.errors import AiaError
from aia_engine.teach.loop import Resources

OnDone = Callable[[Job, dict | None, BaseException | None], None]
RAY_INSTALL = "pip install 'aia-studio[ray]'"


class DependencyFailed(AiaError):
    def __init__(self, job_id: str) -> None:
        super().__init__(f"not run: {job_id} failed")


class RayMissingError(AiaError):
    def __init__(self) -> None:
        super().__init__(f"the Ray executor needs Ray, which is not installed: {RAY_INSTALL}")


class LocalExecutor:
    """``workers`` spawned processes (never forked: torch and PyBullet do not survive a fork);
    each stops when the sweep's process dies, so a killed sweep leaves nothing running."""

    def __init__(self, workers: int) -> None:
        self.workers = workers

    def describe(self) -> dict:
        return {"executor": "local", "workers": self.workers}

    def run(self, jobs: list[Job], sweep_dir: str, resources: Resources, on_done: OnDone) -> None:
        by_id = {j.id: j for j in jobs}
        waiting = {j.id: set(j.deps) for j in jobs}

        def fail_dependents(job_id: str) -> None:
            for other in [o for o, deps in waiting.items() if job_id in deps]:
                del waiting[other]
                on_done(by_id[other], None, DependencyFailed(job_id))
                fail_dependents(other)

        context = mp.get_context("spawn")
        with ProcessPoolExecutor(
            self.workers, mp_context=context, initializer=_die_with_parent
        ) as pool:
            running = {}
            broken: BaseException | None = None  # a worker died: the pool takes no more jobs
            while waiting or running:
                for job_id in [j for j, deps in waiting.items() if not deps or broken]:
                    job = by_id[job_id]
                    del waiting[job_id]
                    if broken:
                        on_done(job, None, broken)
                    else:
                        running[pool.submit(run_job, sweep_dir, job, resources)] = job
                if not running:
                    break
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    job = running.pop(future)
                    error = future.exception()
                    on_done(job, None if error else future.result(), error)
                    if isinstance(error, BrokenProcessPool):
                        broken = error
                    elif error:
                        fail_dependents(job.id)
                    else:
                        for deps in waiting.values():
                            deps.discard(job.id)


def _die_with_parent() -> None:
    """Linux: the kernel kills this worker when the sweep's process dies (even by SIGKILL)."""
    if sys.platform.startswith("linux"):
        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


class RayExecutor:
    """Each job a Ray task (one CPU per evaluation worker), retried ``retries`` times if its
    worker dies. ``address`` joins an existing cluster (its nodes must see the sweep directory
    at the same path, e.g. on a shared file system, and have aia-studio installed); without it a
    local Ray instance with ``workers`` CPUs' worth of cells is started and stopped."""

    def __init__(self, workers: int, address: str | None = None, retries: int = 2) -> None:
        self.workers = workers
        self.address = address
        self.retries = retries

    def describe(self) -> dict:
        return {
            "executor": "ray",
            "workers": self.workers,
            "address": self.address,
            "retries": self.retries,
        }

    def run(self, jobs: list[Job], sweep_dir: str, resources: Resources, on_done: OnDone) -> None:
        ray = import_ray()
        cpus = max(resources.train_threads, resources.eval_workers or 1)
        started = not ray.is_initialized()
        if started:
            if self.address:
                ray.init(address=self.address, log_to_driver=False)
            else:
                ray.init(num_cpus=self.workers * cpus, include_dashboard=False, log_to_driver=False)
        try:
            task = ray.remote(num_cpus=cpus, max_retries=self.retries)(run_job)
            refs: dict[str, object] = {}
            for job in jobs:  # dependencies come first in the list
                refs[job.id] = task.remote(sweep_dir, job, resources, *(refs[d] for d in job.deps))
            pending = {refs[j.id]: j for j in jobs}
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    job = pending.pop(ref)
                    try:
                        on_done(job, ray.get(ref), None)
                    except ray.exceptions.RayError as exc:
                        failed = next((d for d in job.deps if _failed(ray, refs[d])), None)
                        on_done(
                            job,
                            None,
                            DependencyFailed(failed)
                            if failed
                            else getattr(exc, "cause", None) or exc,
                        )
        finally:
            if started:
                ray.shutdown()


def _failed(ray, ref) -> bool:
    try:
        ray.get(ref, timeout=0)
    except ray.exceptions.RayError:
        return True
    return False


def import_ray():
    try:
        import ray  # the optional extra aia-studio[ray]: RayMissingError says how to install it
    except ImportError:
        raise RayMissingError() from None
    return ray


def make_executor(name: str, workers: int, address: str | None = None, retries: int = 2):
    if name == "ray":
        return RayExecutor(workers, address, retries)
    return LocalExecutor(workers)
