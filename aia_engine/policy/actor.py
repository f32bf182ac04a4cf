"""Acting step by step: the policy keeps its LSTM state across the steps of an episode."""

from __future__ import annotations

import numpy as np
import torch

from aia_engine.policy.checkpoint import Checkpoint
from aia_engine.tasks.env import Observation, TaskEnv


class PolicyActor:
    """Runs a checkpoint's policy on observations, one control step at a time."""

    def __init__(self, checkpoint: Checkpoint) -> None:
        self.checkpoint = checkpoint
        self.state = None

    def reset(self) -> None:
        self.state = None

    @torch.inference_mode()
    def act(self, obs: Observation) -> np.ndarray:
        ck = self.checkpoint
        image = torch.from_numpy(obs.rgb).permute(2, 0, 1)[None, None]
        proprio = torch.from_numpy(ck.proprio_norm.apply(obs.proprio))[None, None]
        out, self.state = ck.policy(image, proprio, self.state)
        action = ck.action_norm.invert(out[0, 0].numpy())
        action[7] = 1.0 if action[7] >= 0 else -1.0
        return action

    def observe(self, obs: Observation) -> None:
        """Keep the recurrent state current while someone else is in control."""
        self.act(obs)


class OracleActor:
    """The task's oracle as an actor: what a perfect policy would score."""

    def __init__(self, env: TaskEnv) -> None:
        self.env = env

    def reset(self) -> None:
        pass

    def act(self, obs: Observation) -> np.ndarray:
        return self.env.oracle_action()
