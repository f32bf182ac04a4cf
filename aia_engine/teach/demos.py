"""Scripted demonstrations: the task's oracle drives the arm and every step is recorded."""

from __future__ import annotations

import numpy as np

from aia_engine.data.episode import Episode
from aia_engine.data.labels import Feedback, Source
from aia_engine.tasks.env import TaskEnv
from aia_engine.teach.recorder import EpisodeRecorder


def record_oracle_episode(env: TaskEnv, seed: int, perturb_steps: int = 0) -> Episode:
    """Run the oracle from ``reset(seed)`` to the end and return the recorded episode.

    With ``perturb_steps`` > 0 the arm is first driven by that many random joint-delta
    actions (not recorded), and the oracle takes over from wherever that left things.
    """
    obs = env.reset(seed)
    if perturb_steps:
        obs = perturb(env, np.random.default_rng([seed, perturb_steps]), perturb_steps)
    recorder = EpisodeRecorder(env, seed)
    for _ in range(env.max_steps):
        result = env.step(env.oracle_action())
        recorder.add(obs, result, Source.DEMO, Feedback.GOOD)
        obs = result.observation
        if result.done:
            break
    return recorder.episode({"teacher": "oracle", "perturb_steps": perturb_steps})


def perturb(env: TaskEnv, rng: np.random.Generator, steps: int):
    """Drive the arm with random joint deltas and random gripper commands."""
    obs = None
    for _ in range(steps):
        action = np.append(rng.normal(0.0, 0.04, 7), rng.choice([-1.0, 1.0]))
        obs = env.step(action).observation
    env.restart_stage_tracking()
    return obs
