"""Scripted demonstrations: the task's oracle drives the arm and every step is recorded."""

from __future__ import annotations

import numpy as np

from aia_engine.data.episode import Episode
from aia_engine.data.labels import Feedback, Source
from aia_engine.tasks.env import TaskEnv


def record_oracle_episode(env: TaskEnv, seed: int, perturb_steps: int = 0) -> Episode:
    """Run the oracle from ``reset(seed)`` to the end and return the recorded episode.

    With ``perturb_steps`` > 0 the arm is first driven by that many random joint-delta
    actions (not recorded), and the oracle takes over from wherever that left things.
    """
    obs = env.reset(seed)
    if perturb_steps:
        obs = perturb(env, np.random.default_rng([seed, perturb_steps]), perturb_steps)
    frames, scenes, proprio, actions, stages = [], [], [], [], []
    success = False
    for _ in range(env.max_steps):
        action = env.oracle_action()
        result = env.step(action)
        frames.append(obs.rgb)
        if obs.scene is not None:
            scenes.append(obs.scene)
        proprio.append(obs.proprio)
        actions.append(result.action)
        stages.append(result.stages)
        obs, success = result.observation, result.success
        if result.done:
            break
    n = len(actions)
    return Episode(
        task=env.task.name,
        seed=seed,
        frames=np.stack(frames),
        scene_frames=np.stack(scenes) if scenes else None,
        proprio=np.stack(proprio),
        actions=np.stack(actions),
        source=np.full(n, Source.DEMO, np.uint8),
        feedback=np.full(n, Feedback.GOOD, np.uint8),
        stages=np.stack(stages),
        stage_names=env.stage_names,
        success=success,
        info={"teacher": "oracle", "perturb_steps": perturb_steps},
    )


def perturb(env: TaskEnv, rng: np.random.Generator, steps: int):
    """Drive the arm with random joint deltas and random gripper commands."""
    obs = None
    for _ in range(steps):
        action = np.append(rng.normal(0.0, 0.04, 7), rng.choice([-1.0, 1.0]))
        obs = env.step(action).observation
    env.restart_stage_tracking()
    return obs
