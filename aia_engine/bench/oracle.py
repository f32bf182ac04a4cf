"""How good the oracles are: success from the start state and after random perturbation, and
how long their demonstrations run.

The benchmark's scenes come from a seed range of their own (``oracle_seed``), apart from the
small seeds the tests use, the demonstration seeds a person types, and the teaching and
evaluation ranges (``aia_engine.data.seeds``): a figure measured here is a held-out one.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aia_engine.tasks.env import TaskEnv
from aia_engine.teach.demos import perturb, record_oracle_episode

PERTURB_RANGE = (10, 40)  # random actions before the oracle takes over
ORACLE_BASE = 1_500_000_000  # between the teaching and the evaluation seed ranges
ORACLE_RANGE = 100_000_000


def oracle_seed(seed: int, index: int) -> int:
    """The scene seed of the benchmark's ``index``-th episode for benchmark seed ``seed``."""
    return ORACLE_BASE + (seed * 100_000 + index) % ORACLE_RANGE


@dataclass
class OracleReport:
    task: str
    episodes: int
    seeds: list[int]
    success_rate: float
    perturbed_success_rate: float
    median_length: float
    min_length: int
    max_length: int
    max_steps: int
    stage_rates: list[float]
    demo_seconds: float  # recording one demonstration, cameras included
    lengths: list[int]
    failed_seeds: list[int]
    perturbed_failed_seeds: list[int]

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def run_oracle(env: TaskEnv, seed: int, perturb_steps: int = 0) -> tuple[int, bool, np.ndarray]:
    """One oracle episode (nothing recorded): its length, success and the stages reached."""
    env.reset(seed)
    if perturb_steps:
        perturb(env, np.random.default_rng([seed, perturb_steps]), perturb_steps)
    result = None
    for _ in range(env.max_steps):
        result = env.step(env.oracle_action())
        if result.done:
            break
    return env.steps, bool(result.success), result.stages


def check_oracle(
    task: str, episodes: int = 50, seed: int = 0, progress: Callable[[], None] | None = None
) -> OracleReport:
    """Run ``episodes`` plain and ``episodes`` perturbed oracle episodes on the held-out scenes
    ``oracle_seed(seed, 0..episodes-1)``, without cameras; time one recorded demonstration."""
    seeds = [oracle_seed(seed, i) for i in range(episodes)]
    rng = np.random.default_rng(seed)
    env = TaskEnv(task, wrist_camera=False)
    lengths, successes, perturbed, stages = [], [], [], []
    try:
        for s in seeds:
            length, ok, reached = run_oracle(env, s)
            lengths.append(length)
            successes.append(ok)
            stages.append(reached)
            k = int(rng.integers(PERTURB_RANGE[0], PERTURB_RANGE[1] + 1))
            perturbed.append(run_oracle(env, s, perturb_steps=k)[1])
            if progress:
                progress()
    finally:
        env.close()
    recording = TaskEnv(task)
    try:
        t0 = time.perf_counter()
        record_oracle_episode(recording, seeds[0])
        demo_seconds = time.perf_counter() - t0
    finally:
        recording.close()
    return OracleReport(
        task=task,
        episodes=episodes,
        seeds=[seeds[0], seeds[-1]],
        success_rate=float(np.mean(successes)),
        perturbed_success_rate=float(np.mean(perturbed)),
        median_length=float(np.median(lengths)),
        min_length=int(np.min(lengths)),
        max_length=int(np.max(lengths)),
        max_steps=env.max_steps,
        stage_rates=np.mean(stages, axis=0).round(4).tolist(),
        demo_seconds=round(demo_seconds, 2),
        lengths=[int(n) for n in lengths],
        failed_seeds=[s for s, ok in zip(seeds, successes) if not ok],
        perturbed_failed_seeds=[s for s, ok in zip(seeds, perturbed) if not ok],
    )
