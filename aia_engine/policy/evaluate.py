"""Evaluation: run a policy on held-out seeds in parallel worker processes.

Workers are spawned (never forked), each with one torch thread and its own physics server, and
take seeds one at a time; results are gathered in seed order, so a run is reproducible whatever
the number of workers.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aia_engine import limits
from aia_engine.data.seeds import eval_seed
from aia_engine.errors import AiaError
from aia_engine.stats import wilson_interval


class SeedClashError(AiaError):
    pass


@dataclass
class EpisodeOutcome:
    seed: int
    success: bool
    length: int
    stages: list[bool]


@dataclass
class EvalReport:
    task: str
    stage_names: list[str]
    outcomes: list[EpisodeOutcome]
    seconds: float
    workers: int

    @property
    def episodes(self) -> int:
        return len(self.outcomes)

    @property
    def successes(self) -> int:
        return sum(o.success for o in self.outcomes)

    @property
    def success_rate(self) -> float:
        return self.successes / self.episodes if self.episodes else 0.0

    @property
    def interval(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.episodes)

    @property
    def stage_rates(self) -> list[float]:
        """Cumulative stage success (the paper's Table II form)."""
        return np.mean([o.stages for o in self.outcomes], axis=0).tolist()

    @property
    def mean_length(self) -> float:
        return float(np.mean([o.length for o in self.outcomes]))

    def as_dict(self) -> dict:
        lo, hi = self.interval
        return {
            "task": self.task,
            "episodes": self.episodes,
            "success_rate": self.success_rate,
            "interval95": [lo, hi],
            "stage_names": self.stage_names,
            "stage_rates": self.stage_rates,
            "mean_length": self.mean_length,
            "seconds": round(self.seconds, 2),
            "workers": self.workers,
            "episodes_per_second": round(self.episodes / self.seconds, 3) if self.seconds else None,
            "outcomes": [o.__dict__ for o in self.outcomes],
        }


# -- worker side ---------------------------------------------------------------------------

_worker: dict = {}


def _init_worker(task: str, checkpoint: str | None) -> None:
    import torch

    from aia_engine.policy.actor import OracleActor, PolicyActor
    from aia_engine.policy.checkpoint import load_checkpoint
    from aia_engine.tasks.env import TaskEnv

    torch.set_num_threads(1)
    env = TaskEnv(task)
    actor = OracleActor(env) if checkpoint is None else PolicyActor(load_checkpoint(Path(checkpoint)))
    _worker.update(env=env, actor=actor)


def run_episode(env, actor, seed: int) -> EpisodeOutcome:
    obs = env.reset(seed)
    actor.reset()
    result = None
    for _ in range(env.max_steps):
        result = env.step(actor.act(obs))
        obs = result.observation
        if result.done:
            break
    return EpisodeOutcome(seed, bool(result.success), env.steps, [bool(s) for s in result.stages])


def _run_seed(seed: int) -> EpisodeOutcome:
    return run_episode(_worker["env"], _worker["actor"], seed)


# -- caller side ---------------------------------------------------------------------------


def worker_count(requested: int, episodes: int) -> int:
    """The worker processes to start: never more than the episodes (an idle worker still costs
    a physics server and a copy of the policy), nor than ``limits.MAX_WORKERS``."""
    return max(1, min(requested, episodes, limits.MAX_WORKERS))


def evaluate(
    task: str,
    checkpoint: Path | None,
    episodes: int,
    seed: int = 0,
    workers: int = 1,
    exclude_seeds: set[int] = frozenset(),
    progress: Callable[[EpisodeOutcome], None] | None = None,
) -> EvalReport:
    """Evaluate ``checkpoint`` (``None``: the oracle) on ``episodes`` held-out seeds."""
    from aia_engine.tasks.registry import task_class

    if not 1 <= episodes <= limits.MAX_EVAL_EPISODES:
        raise ValueError(f"episodes must be from 1 to {limits.MAX_EVAL_EPISODES}, got {episodes}")
    workers = worker_count(workers, episodes)
    seeds = [eval_seed(seed, i) for i in range(episodes)]
    clash = sorted(set(seeds) & set(exclude_seeds))
    if clash:
        raise SeedClashError(
            f"evaluation seeds {clash[:5]} were used for training; choose another --seed"
        )
    ck = str(checkpoint) if checkpoint is not None else None
    start = time.perf_counter()
    outcomes: list[EpisodeOutcome] = []
    if workers <= 1:
        _init_worker(task, ck)
        try:
            for s in seeds:
                outcomes.append(_run_seed(s))
                if progress:
                    progress(outcomes[-1])
        finally:
            _worker.pop("env").close()
            _worker.clear()
    else:
        ctx = mp.get_context("spawn")
        with ctx.Pool(workers, initializer=_init_worker, initargs=(task, ck)) as pool:
            for outcome in pool.imap(_run_seed, seeds, chunksize=1):
                outcomes.append(outcome)
                if progress:
                    progress(outcome)
    return EvalReport(
        task=task,
        stage_names=list(task_class(task).stage_names),
        outcomes=outcomes,
        seconds=time.perf_counter() - start,
        workers=workers,
    )


