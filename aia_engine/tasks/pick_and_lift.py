"""Pick up the target block (red) among two distractors and lift it into the zone above."""

from __future__ import annotations

import numpy as np

from aia_engine.tasks.base import CORRECT_TRAJECTORY, GRASP_HOVER, Command, Task, grasp_yaw
from aia_engine.tasks.scatter import scatter

HALF = 0.02  # block half size
TARGET_COLOUR = (0.85, 0.1, 0.1, 1.0)
DISTRACTOR_COLOURS = [(0.1, 0.3, 0.85, 1.0), (0.1, 0.7, 0.2, 1.0), (0.9, 0.8, 0.1, 1.0)]
LIFT_Z = 0.25  # zone: block centre above this height ...
ZONE_XY = 0.30  # ... and within this distance of the robot's workspace centre


class PickAndLift(Task):
    name = "pick_and_lift"
    description = "grasp the red block among distractors and lift it into the zone above the table"
    stage_names = (CORRECT_TRAJECTORY, "approach correct block", "grasp block", "lift")

    def build(self, rng: np.random.Generator) -> None:
        w = self.world
        spots = scatter(rng, 3, min_distance=0.09)
        yaws = rng.uniform(-np.pi / 4, np.pi / 4, size=3)
        colours = [DISTRACTOR_COLOURS[i] for i in rng.choice(3, size=2, replace=False)]
        self.target = w.add_box(
            "block", [HALF] * 3, [*spots[0], HALF], yaws[0], mass=0.08, rgba=TARGET_COLOUR
        )
        self.distractors = [
            w.add_box(f"distractor_{i}", [HALF] * 3, [*xy, HALF], yaw, mass=0.08, rgba=colour)
            for i, (xy, yaw, colour) in enumerate(zip(spots[1:], yaws[1:], colours), start=1)
        ]

    def target_bodies(self) -> list[int]:
        return [self.target]

    def _block(self) -> np.ndarray:
        return self.world.position(self.target)

    def success(self) -> bool:
        pos = self._block()
        in_zone = pos[2] >= LIFT_Z and np.linalg.norm(pos[:2] - [0.5, 0.0]) <= ZONE_XY
        return in_zone and self.robot.is_grasping(self.target)

    def stage_checks(self) -> list[bool]:
        ee, block = self.robot.ee_position(), self._block()
        near = np.linalg.norm(ee[:2] - block[:2]) < 0.03 and ee[2] - block[2] < 0.06
        grasped = self.robot.is_grasping(self.target)
        lifted = grasped and block[2] > HALF + 0.05
        return [near, grasped, lifted]

    def first_subgoal(self) -> np.ndarray:
        return self._block() + [0, 0, GRASP_HOVER]

    def oracle(self) -> Command:
        robot = self.robot
        ee, block = robot.ee_position(), self._block()
        dyaw = grasp_yaw(robot.ee_yaw(), self.world.yaw(self.target))
        if robot.is_grasping(self.target):
            if self.gripper_busy():  # the fingers still closing on it
                return Command.stay(-1.0)
            return self.move_to([block[0], block[1], LIFT_Z + 0.05] + ee - block, -1.0)
        return self.grasp_from_above(block, 2 * HALF, dyaw)
