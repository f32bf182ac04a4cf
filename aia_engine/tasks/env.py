"""A task running in the simulator: reset by seed, step by joint-delta action, observe.

The env composes a ``World``, a ``Panda``, the cameras and a ``Task`` (as panda-gym composes a
robot and a task). It tracks the sub-stage flags and success after every control step.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from aia_engine.sim.camera import SceneCamera, WristCamera
from aia_engine.sim.panda import CONTROL_DT, Panda
from aia_engine.sim.world import World
from aia_engine.tasks.base import MAX_TURN_RATE, Task, limit_joint_speed
from aia_engine.tasks.registry import make_task
from aia_engine.tasks.stages import StageTracker


@dataclass
class Observation:
    rgb: np.ndarray  # wrist camera (128, 128, 3) uint8
    proprio: np.ndarray  # 7 joint angles + gripper opening, float32
    scene: np.ndarray | None = None  # scene camera (H, W, 3) uint8, when enabled


@dataclass
class StepTimings:
    """Seconds spent in each part of the last control step (for `aia bench step`)."""

    ik: float = 0.0
    physics: float = 0.0
    wrist: float = 0.0
    scene: float = 0.0


@dataclass
class StepResult:
    observation: Observation
    done: bool
    success: bool
    stages: np.ndarray
    action: np.ndarray  # the action as applied (clipped)
    info: dict = field(default_factory=dict)


class TaskEnv:
    """One task in one physics server. ``reset(seed)`` rebuilds the scene deterministically."""

    def __init__(self, task: str | Task, scene_camera: bool = False, wrist_camera: bool = True) -> None:
        self.task = make_task(task) if isinstance(task, str) else task
        self.world = World()
        self.scene_camera_enabled = scene_camera
        # Without the wrist camera observations carry a black image: for benchmarks and tests
        # of the task and its oracle, where rendering would be most of the cost.
        self.wrist_camera_enabled = wrist_camera
        self.timings = StepTimings()
        self.seed: int | None = None
        self._build()

    def _build(self) -> None:
        self.world.reset()
        self.robot = Panda(self.world)
        self.wrist = WristCamera(self.world, self.robot)
        self.scene = SceneCamera(self.world) if self.scene_camera_enabled else None

    @property
    def stage_names(self) -> tuple[str, ...]:
        return self.task.stage_names

    @property
    def max_steps(self) -> int:
        return self.task.max_steps

    def reset(self, seed: int) -> Observation:
        self.seed = int(seed)
        self._build()
        rng = np.random.default_rng(self.seed)
        self.task.setup(self.world, self.robot, rng)
        # Let objects settle on the table before the episode starts.
        for _ in range(5):
            self.world.step()
        self.restart_stage_tracking()
        return self.observe()

    def restart_stage_tracking(self) -> None:
        """Start counting steps and sub-stages afresh from the current state."""
        self.steps = 0
        self.tracker = StageTracker(
            len(self.task.stage_names), self.robot.ee_position(), self.task.first_subgoal()
        )
        self.stages = self.tracker.reached.copy()

    def observe(self) -> Observation:
        t0 = time.perf_counter()
        if self.wrist_camera_enabled:
            rgb = self.wrist.render().rgb
        else:
            rgb = np.zeros((self.wrist.size, self.wrist.size, 3), np.uint8)
        t1 = time.perf_counter()
        scene = self.scene.render().rgb if self.scene is not None else None
        t2 = time.perf_counter()
        self.timings.wrist, self.timings.scene = t1 - t0, t2 - t1
        return Observation(rgb=rgb, proprio=self.robot.proprio(), scene=scene)

    def oracle_action(self) -> np.ndarray:
        """The oracle's command for the current state, as a joint-delta action within the
        oracles' joint speed limit."""
        t0 = time.perf_counter()
        command = self.task.oracle()
        action = self.robot.cartesian_to_action(
            command.dpos, command.dyaw, command.gripper, max_turn=MAX_TURN_RATE * CONTROL_DT
        )
        action[:7] = limit_joint_speed(action[:7])
        self.timings.ik = time.perf_counter() - t0
        return action

    def hold_still_action(self) -> np.ndarray:
        """No joint motion, the gripper kept as last commanded: a teacher in control without a
        command holds the arm where it is."""
        return np.append(np.zeros(7), self.robot.gripper_command).astype(np.float32)

    def command_action(self, dpos, dyaw: float, gripper: float) -> np.ndarray:
        """An operator's Cartesian command as a joint-delta action."""
        return self.robot.cartesian_to_action(np.asarray(dpos, dtype=float), dyaw, gripper)

    def step(self, action: np.ndarray) -> StepResult:
        applied = self.robot.apply_action(action)
        t0 = time.perf_counter()
        self.world.step()
        self.task.after_step()
        self.timings.physics = time.perf_counter() - t0
        self.steps += 1
        success = bool(self.task.success())
        self.stages = self.tracker.update(self.robot.ee_position(), self.task.stage_checks(), success)
        done = success or self.steps >= self.task.max_steps
        return StepResult(self.observe(), done, success, self.stages, applied)

    def close(self) -> None:
        self.world.close()
