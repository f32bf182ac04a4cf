"""Collects an episode step by step and turns it into an ``Episode``."""

from __future__ import annotations

import numpy as np

from aia_engine.data.episode import Episode
from aia_engine.tasks.env import Observation, StepResult, TaskEnv


class EpisodeRecorder:
    """Each ``add`` pairs the observation the action was chosen on with the step's outcome."""

    def __init__(self, env: TaskEnv, seed: int, scene_frames: bool = True) -> None:
        self.env, self.seed, self.scene_frames = env, seed, scene_frames
        self.frames, self.scenes, self.proprio, self.actions = [], [], [], []
        self.sources, self.feedback, self.stages = [], [], []
        self.success = False

    def __len__(self) -> int:
        return len(self.actions)

    def add(self, obs: Observation, result: StepResult, source: int, feedback: int) -> None:
        self.frames.append(obs.rgb)
        if self.scene_frames and obs.scene is not None:
            self.scenes.append(obs.scene)
        self.proprio.append(obs.proprio)
        self.actions.append(result.action)
        self.sources.append(source)
        self.feedback.append(feedback)
        self.stages.append(result.stages)
        self.success = result.success

    def episode(self, info: dict) -> Episode:
        return Episode(
            task=self.env.task.name,
            seed=self.seed,
            frames=np.stack(self.frames),
            scene_frames=np.stack(self.scenes) if self.scenes else None,
            proprio=np.stack(self.proprio),
            actions=np.stack(self.actions),
            source=np.array(self.sources, np.uint8),
            feedback=np.array(self.feedback, np.uint8),
            stages=np.stack(self.stages),
            stage_names=self.env.stage_names,
            success=self.success,
            info=info,
        )
