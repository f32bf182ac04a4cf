"""What every task provides: a scene, a success predicate, ordered stages and an oracle.

A task builds its objects into a ``World`` beside a ``Panda``, from a seeded random generator.
Its oracle is closed-loop and stateless: ``oracle()`` looks only at the current simulator state
(object poses, gripper opening, contacts), never at a step counter or a remembered phase, so it
can take over from any state a policy reached.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from aia_engine.sim.panda import LOWER, UPPER, Panda
from aia_engine.sim.world import World

CORRECT_TRAJECTORY = "correct trajectory"


@dataclass(frozen=True)
class Command:
    """A Cartesian end-effector command: position delta (m), yaw delta (rad), gripper."""

    dpos: np.ndarray
    dyaw: float = 0.0
    gripper: float = 1.0  # >= 0 open, < 0 close


def toward(current: np.ndarray, goal: np.ndarray, gain: float = 0.6, max_step: float = 0.02):
    """A proportional step from ``current`` toward ``goal``, at most ``max_step`` long."""
    delta = (np.asarray(goal, dtype=float) - current) * gain
    norm = np.linalg.norm(delta)
    return delta * (max_step / norm) if norm > max_step else delta


def wrap_angle(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def grasp_yaw(ee_yaw: float, object_yaw: float, symmetry: float = np.pi / 2) -> float:
    """The yaw change that aligns the fingers with an object symmetric under ``symmetry``."""
    diff = wrap_angle(object_yaw - ee_yaw)
    return float((diff + symmetry / 2) % symmetry - symmetry / 2)


def wrist_safe_yaw(dyaw: float, wrist_angle: float, symmetry: float, margin: float = 0.3) -> float:
    """The smallest yaw change equivalent to ``dyaw`` (modulo ``symmetry``) that keeps the
    last arm joint away from its limits: IK tracks badly with that joint pinned.

    Turning the hand by +dyaw about the world z axis turns the pointing-down wrist by -dyaw.
    """
    choices = sorted((dyaw + k * symmetry for k in range(-2, 3)), key=abs)
    for choice in choices:
        if LOWER[6] + margin <= wrist_angle - choice <= UPPER[6] - margin:
            return choice
    return dyaw


class Task(ABC):
    """A manipulation task. Subclasses set the class attributes and implement the hooks."""

    name: str
    description: str
    stage_names: tuple[str, ...]  # the first is always CORRECT_TRAJECTORY
    max_steps: int = 200

    def __init__(self) -> None:
        self.world: World | None = None
        self.robot: Panda | None = None

    def setup(self, world: World, robot: Panda, rng: np.random.Generator) -> None:
        self.world, self.robot = world, robot
        self.build(rng)

    @abstractmethod
    def build(self, rng: np.random.Generator) -> None:
        """Create the scene's objects at seeded random poses."""

    @abstractmethod
    def success(self) -> bool:
        """Whether the task is accomplished in the current state."""

    @abstractmethod
    def stage_checks(self) -> list[bool]:
        """Instantaneous predicates for stages 2..n (stage 1 is tracked from the motion)."""

    @abstractmethod
    def first_subgoal(self) -> np.ndarray:
        """Where the first motion should head: defines the "correct trajectory" stage."""

    @abstractmethod
    def oracle(self) -> Command:
        """The expert's command for the current state (closed loop, stateless)."""

    @abstractmethod
    def target_bodies(self) -> list[int]:
        """Bodies the wrist camera must see at the start (the task's target object)."""

    def after_step(self) -> None:
        """Called after each control step (e.g. to break a constraint pulled too hard)."""
