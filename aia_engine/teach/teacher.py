"""The teacher interface: anything that turns what it sees into events.

The scripted simulated human and the keyboard operator implement the same two methods, so the
round loop cannot tell them apart.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from aia_engine.tasks.env import TaskEnv
from aia_engine.teach.events import Event


class Teacher(Protocol):
    name: str

    def reset(self, env: TaskEnv, seed: int) -> None:
        """A new episode starts (``seed`` seeds any randomness of the teacher)."""

    def events(self, env: TaskEnv, agent_action: np.ndarray, in_control: bool) -> list[Event]:
        """Events for the current step, given what the agent would do now."""
