"""The task-decomposition metric: ordered, cumulative sub-stage flags per step.

Stage k counts only once stages 1..k-1 were reached. Stage 1, "correct trajectory", is decided
once, when the end effector has first moved ``DECIDE_DISTANCE`` from where it started: it holds
if that displacement points within ``MAX_ANGLE_DEG`` of the direction to the first sub-goal.
"""

from __future__ import annotations

import numpy as np

DECIDE_DISTANCE = 0.04
MAX_ANGLE_DEG = 45.0


class StageTracker:
    def __init__(self, n_stages: int, start: np.ndarray, first_subgoal: np.ndarray) -> None:
        self.reached = np.zeros(n_stages, dtype=bool)
        self.start = np.asarray(start, dtype=float)
        self.first_subgoal = np.asarray(first_subgoal, dtype=float)
        self.trajectory_decided = False

    def update(self, ee_position: np.ndarray, checks: list[bool], success: bool) -> np.ndarray:
        """Fold in the current state; returns the stages reached so far (a copy)."""
        if not self.trajectory_decided:
            moved = np.asarray(ee_position, dtype=float) - self.start
            if np.linalg.norm(moved) >= DECIDE_DISTANCE:
                self.trajectory_decided = True
                self.reached[0] = heads_toward(moved, self.first_subgoal - self.start)
        for k, ok in enumerate(checks, start=1):
            if ok and self.reached[k - 1]:
                self.reached[k] = True
        if success and self.reached[:-1].all():
            self.reached[-1] = True
        return self.reached.copy()


def heads_toward(moved: np.ndarray, wanted: np.ndarray, max_angle_deg: float = MAX_ANGLE_DEG) -> bool:
    """Whether ``moved`` points within ``max_angle_deg`` of ``wanted`` (any length)."""
    if np.linalg.norm(wanted) < 1e-9:
        return True
    cos = float(np.dot(moved, wanted) / (np.linalg.norm(moved) * np.linalg.norm(wanted)))
    return cos >= np.cos(np.radians(max_angle_deg))
