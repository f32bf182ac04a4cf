"""Take the lid off a saucepan: grasp the lid's bar knob and lift the lid 12 cm clear of the
pan. The pan's yaw (its handle's direction) sets the knob's, so the hand must turn to it."""

from __future__ import annotations

import numpy as np

from aia_engine.sim.world import Part, World
from aia_engine.tasks.base import (
    CORRECT_TRAJECTORY, GRASP_HOVER, Command, Task, grasp_yaw, wrist_safe_yaw,
)
from aia_engine.tasks.scatter import scatter

PAN_RADIUS = 0.08  # outer radius of the wall ring
PAN_HEIGHT = 0.06
BOTTOM_THICKNESS = 0.008
WALL_THICKNESS = 0.006
WALL_SEGMENTS = 10
PAN_COLOUR = (0.35, 0.37, 0.42, 1.0)
HANDLE_HALF = (0.06, 0.012, 0.006)
HANDLE_COLOUR = (0.12, 0.12, 0.12, 1.0)

LID_RADIUS = PAN_RADIUS + 0.008
LID_THICKNESS = 0.008
KNOB_HALF = (0.025, 0.008, 0.015)  # a bar, along the lid's x axis
KNOB_CENTRE_Z = LID_THICKNESS / 2 + KNOB_HALF[2]  # above the lid's centre
LID_COLOUR = (0.75, 0.78, 0.82, 1.0)
KNOB_COLOUR = (0.85, 0.15, 0.1, 1.0)

REST_Z = PAN_HEIGHT + LID_THICKNESS / 2  # lid centre when it sits on the rim
GRASP_ABOVE_KNOB = 0.004  # grasp a little above the knob's centre: fingertips clear the lid
LIFT_Z = REST_Z + 0.12  # success: the grasped lid's centre above this height


def _add_pan(world: World, xy: np.ndarray, yaw: float) -> int:
    """A static pan (fixed as if on a hob; a free one costs ~2 ms more a step): a bottom
    disk, a ring of wall boxes each turned to face the centre, a handle along the pan's +x."""
    chord = 2 * PAN_RADIUS * np.tan(np.pi / WALL_SEGMENTS)
    ring = PAN_RADIUS - WALL_THICKNESS / 2
    wall_half_height = (PAN_HEIGHT - BOTTOM_THICKNESS) / 2
    parts = [Part("cylinder", (PAN_RADIUS, BOTTOM_THICKNESS), (0, 0, BOTTOM_THICKNESS / 2),
                  PAN_COLOUR)]
    wall_half = (WALL_THICKNESS / 2, chord / 2, wall_half_height)
    wall_z = BOTTOM_THICKNESS + wall_half_height
    for angle in 2 * np.pi * np.arange(WALL_SEGMENTS) / WALL_SEGMENTS:
        at = (ring * np.cos(angle), ring * np.sin(angle), wall_z)
        parts.append(Part("box", wall_half, at, PAN_COLOUR, yaw=angle))
    handle_at = (PAN_RADIUS + HANDLE_HALF[0] - 0.005, 0, PAN_HEIGHT - 0.012)
    parts.append(Part("box", HANDLE_HALF, handle_at, HANDLE_COLOUR))
    return world.add_compound("pan", parts, [*xy, 0.0], yaw, mass=0.0)


class TakeLidOffSaucepan(Task):
    name = "take_lid_off_saucepan"
    description = "grasp the saucepan lid by its knob and lift it off the pan"
    stage_names = (CORRECT_TRAJECTORY, "approach lid", "grasp lid")

    def build(self, rng: np.random.Generator) -> None:
        w = self.world
        (xy,) = scatter(rng, 1, min_distance=0.0)
        yaw = rng.uniform(-np.pi, np.pi)
        self.pan = _add_pan(w, xy, yaw)
        lid_parts = [
            Part("cylinder", (LID_RADIUS, LID_THICKNESS), (0, 0, 0), LID_COLOUR),
            Part("box", KNOB_HALF, (0, 0, KNOB_CENTRE_Z), KNOB_COLOUR),
        ]
        self.lid = w.add_compound("lid", lid_parts, [*xy, REST_Z], yaw, mass=0.15)

    def target_bodies(self) -> list[int]:
        return [self.lid]

    def _grasp_point(self) -> np.ndarray:
        """The knob's grasp point in the world, following the lid if it tilted or fell."""
        return self.world.point_on(self.lid, [0.0, 0.0, KNOB_CENTRE_Z + GRASP_ABOVE_KNOB])

    def success(self) -> bool:
        return self.world.position(self.lid)[2] >= LIFT_Z and self.robot.is_grasping(self.lid)

    def stage_checks(self) -> list[bool]:
        ee, knob = self.robot.ee_position(), self._grasp_point()
        near = np.linalg.norm(ee[:2] - knob[:2]) < 0.02 and ee[2] - knob[2] < 0.04
        return [near, self.robot.is_grasping(self.lid)]

    def first_subgoal(self) -> np.ndarray:
        return self._grasp_point() + [0, 0, GRASP_HOVER]

    def oracle(self) -> Command:
        robot = self.robot
        ee, knob = robot.ee_position(), self._grasp_point()
        dyaw = grasp_yaw(robot.ee_yaw(), self.world.yaw(self.lid), np.pi)
        dyaw = wrist_safe_yaw(dyaw, robot.joint_angles()[6], np.pi)
        if robot.is_grasping(self.lid):
            if self.gripper_busy():  # the fingers still closing on the knob
                return Command.stay(-1.0)
            lid_z = self.world.position(self.lid)[2]
            return self.move_to([ee[0], ee[1], ee[2] + LIFT_Z + 0.03 - lid_z], -1.0)
        return self.grasp_from_above(knob, 2 * KNOB_HALF[1], dyaw)
