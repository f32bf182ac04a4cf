"""Per-control-step cost, split into IK, physics, wrist render and scene render."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from aia_engine.tasks.env import TaskEnv

PARTS = ("ik", "physics", "wrist", "scene")


@dataclass
class StepCost:
    task: str
    steps: int
    median_ms: dict[str, float]  # per part, plus "total"

    def as_dict(self) -> dict:
        return {"task": self.task, "steps": self.steps, "median_ms": self.median_ms}


def measure_step_cost(task: str, steps: int = 200, scene_camera: bool = False, seed: int = 0) -> StepCost:
    """Run oracle episodes until ``steps`` control steps were timed; medians in milliseconds.

    "total" is the whole control step as a caller sees it: oracle + IK, physics, renders.
    """
    env = TaskEnv(task, scene_camera=scene_camera)
    samples = {part: [] for part in (*PARTS, "total")}
    episode = 0
    try:
        while len(samples["total"]) < steps:
            env.reset(seed + episode)
            episode += 1
            for _ in range(env.max_steps):
                t0 = time.perf_counter()
                result = env.step(env.oracle_action())
                samples["total"].append(time.perf_counter() - t0)
                for part in PARTS:
                    samples[part].append(getattr(env.timings, part))
                if result.done or len(samples["total"]) >= steps:
                    break
    finally:
        env.close()
    medians = {part: float(np.median(values) * 1000) for part, values in samples.items()}
    return StepCost(task, len(samples["total"]), medians)
