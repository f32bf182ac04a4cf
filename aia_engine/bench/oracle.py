"""How good the oracles are: success from the start state and after random perturbation."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from aia_engine.tasks.env import TaskEnv
from aia_engine.teach.demos import record_oracle_episode

PERTURB_RANGE = (10, 40)  # random actions before the oracle takes over


@dataclass
class OracleReport:
    task: str
    episodes: int
    success_rate: float
    perturbed_success_rate: float
    median_length: float
    max_length: int
    max_steps: int
    stage_rates: list[float]

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def check_oracle(
    task: str, episodes: int = 50, seed: int = 0, progress: Callable[[], None] | None = None
) -> OracleReport:
    """Run ``episodes`` plain and ``episodes`` perturbed oracle episodes on seeds seed..seed+n-1."""
    env = TaskEnv(task)
    lengths, successes, perturbed, stages = [], [], [], []
    rng = np.random.default_rng(seed)
    try:
        for i in range(episodes):
            ep = record_oracle_episode(env, seed + i)
            lengths.append(ep.length)
            successes.append(ep.success)
            stages.append(ep.stages_reached)
            k = int(rng.integers(PERTURB_RANGE[0], PERTURB_RANGE[1] + 1))
            perturbed.append(record_oracle_episode(env, seed + i, perturb_steps=k).success)
            if progress:
                progress()
    finally:
        env.close()
    return OracleReport(
        task=task,
        episodes=episodes,
        success_rate=float(np.mean(successes)),
        perturbed_success_rate=float(np.mean(perturbed)),
        median_length=float(np.median(lengths)),
        max_length=int(np.max(lengths)),
        max_steps=env.max_steps,
        stage_rates=np.mean(stages, axis=0).round(4).tolist(),
    )
