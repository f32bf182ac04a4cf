"""Press the red cap of a spring-loaded button down by at least 3 mm."""

from __future__ import annotations

import numpy as np

from aia_engine.sim.world import Link
from aia_engine.tasks.base import CORRECT_TRAJECTORY, DOWN, Command, Task
from aia_engine.tasks.scatter import scatter

BASE_HALF = (0.045, 0.045, 0.015)  # the housing, resting on the table
CAP_RADIUS = 0.022
CAP_HEIGHT = 0.02
CAP_REST_TOP = 0.045  # cap top above the table when released
MAX_TRAVEL = 0.008  # the cap bottoms out here
PRESS_TRAVEL = 0.003  # success: the cap pushed down this far
SPRING_FORCE = 10.0  # N: the return motor's force limit, small against the arm's
BASE_COLOUR = (0.25, 0.25, 0.28, 1.0)
CAP_COLOUR = (0.85, 0.1, 0.1, 1.0)
HOVER = 0.08  # above the cap top, before the press
FINGERTIP_BELOW_EE = 0.011  # the closed fingertips reach this far below the end effector
PRESS_DEPTH = 0.02  # the oracle aims the fingertips this far below the resting cap top (arm lag)


class PushButton(Task):
    name = "push_button"
    description = "close the gripper and press the red button down"
    stage_names = (CORRECT_TRAJECTORY, "approach button", "press correctly")

    def build(self, rng: np.random.Generator) -> None:
        w = self.world
        (xy,) = scatter(rng, 1, min_distance=0.0)
        yaw = rng.uniform(-np.pi / 4, np.pi / 4)  # the square housing repeats every 90 deg
        housing = w.shape("box", BASE_HALF, BASE_COLOUR)
        # The cap rides on a vertical prismatic joint: 0 released, negative pressed.
        cap = Link(
            w.shape("cylinder", (CAP_RADIUS, CAP_HEIGHT), CAP_COLOUR),
            mass=0.05,
            position=(0.0, 0.0, CAP_REST_TOP - CAP_HEIGHT / 2 - BASE_HALF[2]),
            joint="prismatic",
            axis=(0, 0, 1),
            limits=(-MAX_TRAVEL, 0.0),
        )
        self.button = w.add_body(
            "button", housing, [*xy, BASE_HALF[2]], yaw, friction=1.0, link=cap
        )
        # The spring: a motor toward the released pose with a small force limit.
        w.spring(self.button, rest=0.0, force=SPRING_FORCE)
        self.cap_xy = np.asarray(xy, dtype=float)

    def target_bodies(self) -> list[int]:
        return [self.button]

    def travel(self) -> float:
        """How far the cap is pushed down, m."""
        return -self.world.joint_position(self.button)

    def _cap_top(self) -> np.ndarray:
        """The released cap's top centre (fixed: the housing does not move)."""
        return np.array([*self.cap_xy, CAP_REST_TOP])

    def success(self) -> bool:
        return self.travel() >= PRESS_TRAVEL

    def stage_checks(self) -> list[bool]:
        ee, top = self.robot.ee_position(), self._cap_top()
        near = np.linalg.norm(ee[:2] - top[:2]) < 0.02 and ee[2] - top[2] < 0.05
        return [near, self.success()]

    def first_subgoal(self) -> np.ndarray:
        return self._cap_top() + [0, 0, HOVER]

    def oracle(self) -> Command:
        robot = self.robot
        ee, top = robot.ee_position(), self._cap_top()
        xy_error = np.linalg.norm(ee[:2] - top[:2])
        closed = robot.gripper_opening() < 0.01
        if not closed or not self.fingers_settled():
            # Close the fingers into a pad first, where the hand is.
            return Command.stay(-1.0)
        if xy_error > 0.008 or not self.settled(DOWN):
            # Centre above the cap and stop; only then press.
            height = HOVER if xy_error > 0.02 else np.clip(ee[2] - top[2], 0.02, HOVER)
            return self.move_to([top[0], top[1], top[2] + height], -1.0)
        return self.move_to(top + [0, 0, FINGERTIP_BELOW_EE - PRESS_DEPTH], -1.0)
