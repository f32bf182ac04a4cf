"""Evaluation: run a policy on held-out seeds in parallel worker processes.

Workers are spawned (never forked), each with one torch thread and its own physics server, and
take seeds one at a time; results are gathered in seed order, so a run is reproducible whatever
the number of workers.

The first ``keep`` episodes can be kept for review (``EvalReport.kept``): every ``keep_every``-th
step of each (and its last) is recorded with the wrist frame and a small scene-camera frame,
rendered on those steps only. Rendering reads the scene and changes nothing in it, and the policy
draws no random numbers, so a kept episode's outcome is the one it has when it is not kept.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from aia_engine import limits
from aia_engine.data.episode import Episode
from aia_engine.data.labels import Feedback, Source
from aia_engine.data.seeds import eval_seed
from aia_engine.errors import AiaError
from aia_engine.policy.actor import OracleActor, PolicyActor
from aia_engine.policy.checkpoint import load_checkpoint
from aia_engine.sim.camera import SceneCamera
from aia_engine.stats import wilson_interval
from aia_engine.tasks.env import TaskEnv
from aia_engine.tasks.registry import task_class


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
    kept: list[Episode] = field(default_factory=list)  # for review; not part of the record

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


def _init_worker(task: str, checkpoint: str | None, keep_every: int = 1) -> None:
    torch.set_num_threads(1)
    env = TaskEnv(task)
    actor = OracleActor(env) if checkpoint is None else PolicyActor(load_checkpoint(Path(checkpoint)))
    _worker.update(task=task, env=env, actor=actor, keep_every=keep_every)


KEPT_SCENE_SIZE = (128, 96)  # width, height of a kept episode's scene frames (the review shows them small)


class StepKeeper:
    """Every ``every``-th step of an episode (counting from 0) and its last: the observation the
    action was chosen on, the scene camera's view at that moment (``scene()`` renders it, only on
    the kept steps: rendering costs as much as a physics step), and the step's outcome. The last
    step, where it is off the stride, gets the scene as the episode ended."""

    def __init__(self, every: int, scene: Callable[[], np.ndarray]) -> None:
        if not 1 <= every <= limits.MAX_EPISODE_STEPS:
            raise ValueError(f"keep_every must be from 1 to {limits.MAX_EPISODE_STEPS}, got {every}")
        self.every, self.scene = every, scene
        self.kept: list[tuple] = []
        self.last: tuple | None = None
        self._view: np.ndarray | None = None

    def before(self, step: int, obs) -> None:
        self._view = self.scene() if step % self.every == 0 else None

    def after(self, step: int, obs, result) -> None:
        self.last = (obs, self._view, result)
        if self._view is not None:
            self.kept.append(self.last)

    def episode(self, task: str, stage_names, outcome: "EpisodeOutcome", index: int) -> Episode:
        steps = self.kept
        if self.kept[-1] is not self.last:
            obs, _, result = self.last
            steps = [*self.kept, (obs, self.scene(), result)]
        n = len(steps)
        return Episode(
            task=task, seed=outcome.seed,
            frames=np.stack([obs.rgb for obs, _, _ in steps]),
            scene_frames=np.stack([scene for _, scene, _ in steps]),
            proprio=np.stack([obs.proprio for obs, _, _ in steps]),
            actions=np.stack([result.action for _, _, result in steps]),
            source=np.full(n, Source.AGENT, np.uint8), feedback=np.full(n, Feedback.GOOD, np.uint8),
            stages=np.stack([result.stages for _, _, result in steps]),
            stage_names=tuple(stage_names), success=outcome.success,
            info={"evaluation": {"index": index, "every": self.every, "length": outcome.length}},
        )


def run_episode(env, actor, seed: int, keeper: StepKeeper | None = None) -> EpisodeOutcome:
    """One episode; ``keeper`` sees each step before and after it is taken."""
    obs = env.reset(seed)
    actor.reset()
    result = None
    for step in range(env.max_steps):
        if keeper:
            keeper.before(step, obs)
        result = env.step(actor.act(obs))
        if keeper:
            keeper.after(step, obs, result)
        obs = result.observation
        if result.done:
            break
    return EpisodeOutcome(seed, bool(result.success), env.steps, [bool(s) for s in result.stages])


def _run_seed(job: tuple[int, int, bool]) -> tuple[EpisodeOutcome, Episode | None]:
    """Episode ``index`` of an evaluation on ``seed``; kept (with the scene camera) when ``keep``."""
    index, seed, keep = job
    env, actor = _worker["env"], _worker["actor"]
    if not keep:
        return run_episode(env, actor, seed), None
    if "scene" not in _worker:
        _worker["scene"] = SceneCamera(env.world, KEPT_SCENE_SIZE)  # the world's client outlives its resets
    keeper = StepKeeper(_worker["keep_every"], lambda: _worker["scene"].render().rgb)
    outcome = run_episode(env, actor, seed, keeper)
    return outcome, keeper.episode(_worker["task"], env.stage_names, outcome, index)


def _close_worker() -> None:
    _worker.pop("env").close()
    _worker.clear()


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
    keep: int = 0,
    keep_every: int = 1,
    only: Sequence[int] | None = None,
    record: Callable[[int, EpisodeOutcome, Episode | None, float], None] | None = None,
) -> EvalReport:
    """Evaluate ``checkpoint`` (``None``: the oracle) on ``episodes`` held-out seeds, keeping the
    first ``keep`` of them for review (every ``keep_every``-th step). ``only`` runs just those
    episodes of the evaluation (by index; the report then holds their outcomes alone).
    ``record(index, outcome, kept episode or None, seconds since the last)`` sees each episode
    as it is gathered, before ``progress``: a caller keeps what a stop would otherwise lose."""
    if not 1 <= episodes <= limits.MAX_EVAL_EPISODES:
        raise ValueError(f"episodes must be from 1 to {limits.MAX_EVAL_EPISODES}, got {episodes}")
    if not 0 <= keep <= episodes:
        raise ValueError(f"keep must be from 0 to the {episodes} episodes, got {keep}")
    StepKeeper(keep_every, lambda: None)  # checks the stride before any worker starts
    seeds = [eval_seed(seed, i) for i in range(episodes)]
    clash = sorted(set(seeds) & set(exclude_seeds))
    if clash:
        raise SeedClashError(
            f"evaluation seeds {clash[:5]} were used for training; choose another --seed"
        )
    indices = range(episodes) if only is None else sorted(set(only))
    if any(not 0 <= i < episodes for i in indices):
        raise ValueError(f"only: episode indices must be from 0 to {episodes - 1}")
    jobs = [(i, seeds[i], i < keep) for i in indices]
    workers = worker_count(workers, len(jobs))
    ck = str(checkpoint) if checkpoint is not None else None
    start = last = time.perf_counter()
    outcomes: list[EpisodeOutcome] = []
    kept: list[Episode] = []

    def gather(result: tuple[EpisodeOutcome, Episode | None]) -> None:
        nonlocal last
        outcome, episode = result
        if record:
            now = time.perf_counter()
            record(jobs[len(outcomes)][0], outcome, episode, now - last)
            last = now
        outcomes.append(outcome)
        if episode is not None:
            kept.append(episode)
        if progress:
            progress(outcome)

    if workers <= 1:
        _init_worker(task, ck, keep_every)
        try:
            for job in jobs:
                gather(_run_seed(job))
        finally:
            _close_worker()
    else:
        ctx = mp.get_context("spawn")
        with ctx.Pool(workers, initializer=_init_worker, initargs=(task, ck, keep_every)) as pool:
            for result in pool.imap(_run_seed, jobs, chunksize=1):
                gather(result)
    return EvalReport(
        task=task,
        stage_names=list(task_class(task).stage_names),
        outcomes=outcomes,
        seconds=time.perf_counter() - start,
        workers=workers,
        kept=kept,
    )
