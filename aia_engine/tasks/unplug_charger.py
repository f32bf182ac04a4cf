"""Unplug a charger: grasp the plug sticking out of a wall socket and pull it out along the
wall's normal.

The plug is held in its socket by a fixed constraint with a limited force (``HOLD_FORCE``), so
bumps do not dislodge it but a firm grasp and pull does. Once the plug is more than
``RELEASE_DISTANCE`` from its socket pose, ``after_step`` removes the constraint: the socket
lets go and the plug is a free body. The wall's yaw is random, so the hand must turn to put its
fingers either side of the plug.
"""

from __future__ import annotations

import numpy as np

from aia_engine.sim.world import Part
from aia_engine.tasks.base import (
    CORRECT_TRAJECTORY, GRASP_HOVER, Command, Task, grasp_yaw, wrist_safe_yaw,
)
from aia_engine.tasks.scatter import scatter

WALL_HALF = (0.01, 0.15, 0.06)  # thickness, width, height (halves)
WALL_COLOUR = (0.86, 0.83, 0.74, 1.0)
PLATE_HALF = (0.003, 0.035, 0.035)  # the socket's face plate on the wall
PLATE_COLOUR = (0.97, 0.97, 0.97, 1.0)
SOCKET_Z = 0.06  # plug centre height: the fingertips reach its sides clear of the table

CHARGER_HALF = (0.02, 0.02, 0.02)  # along the wall normal, along the wall, up
CHARGER_COLOUR = (0.12, 0.12, 0.15, 1.0)
PRONG_HALF = (0.008, 0.0015, 0.004)
PRONG_COLOUR = (0.8, 0.7, 0.3, 1.0)
GRASP_OFFSET = 0.008  # grasp ahead of the plug's centre: the fingers clear the wall by ~1 cm

MAX_WALL_TURN = np.radians(30)  # the wall's normal turns this far either side of facing the robot
HOLD_FORCE = 20.0  # N, the socket constraint's limit
RELEASE_DISTANCE = 0.01  # pulled this far out, the plug comes free
UNPLUGGED = 0.05  # success: plug this far from its socket pose
ALIGNED = np.radians(10)  # "align gripper": hand yaw within this of the plug's
DESCEND_ALIGNED = 0.05  # rad: the hand descends only this well turned, to clear the wall


class UnplugCharger(Task):
    name = "unplug_charger"
    description = "grasp the charger plugged into the wall and pull it out of the socket"
    stage_names = (CORRECT_TRAJECTORY, "align gripper", "approach & enclose", "grasp", "unplug")

    def build(self, rng: np.random.Generator) -> None:
        w = self.world
        (xy,) = scatter(rng, 1, min_distance=0.0, centre=(0.55, 0.0))
        yaw = np.pi + rng.uniform(-MAX_WALL_TURN, MAX_WALL_TURN)
        self.normal = np.array([np.cos(yaw), np.sin(yaw), 0.0])  # out of the wall's face
        self.socket = np.array([*xy, SOCKET_Z])  # the plug's centre when plugged in
        plate_x = -CHARGER_HALF[0] - PLATE_HALF[0]
        wall_x = plate_x - PLATE_HALF[0] - WALL_HALF[0]
        wall_parts = [
            Part("box", WALL_HALF, (wall_x, 0, WALL_HALF[2]), WALL_COLOUR),
            Part("box", PLATE_HALF, (plate_x, 0, SOCKET_Z), PLATE_COLOUR),
        ]
        self.wall = w.add_compound("wall", wall_parts, [*xy, 0.0], yaw, mass=0.0)
        # A box with two prongs behind it. The prongs are visual only: they sit inside the
        # wall, whose box has no socket holes to collide with.
        prong_x = -CHARGER_HALF[0] - PRONG_HALF[0]
        charger_parts = [
            Part("box", CHARGER_HALF, (0, 0, 0), CHARGER_COLOUR),
            Part("box", PRONG_HALF, (prong_x, 0.006, 0), PRONG_COLOUR, collide=False),
            Part("box", PRONG_HALF, (prong_x, -0.006, 0), PRONG_COLOUR, collide=False),
        ]
        self.charger = w.add_compound("charger", charger_parts, self.socket, yaw, mass=0.05)
        self.plug = w.pin(self.charger, self.socket, yaw, max_force=HOLD_FORCE)

    def after_step(self) -> None:
        if self.plug is not None and self._pulled_out() > RELEASE_DISTANCE:
            self.world.unpin(self.plug)
            self.plug = None

    def target_bodies(self) -> list[int]:
        return [self.charger]

    def _pulled_out(self) -> float:
        return float(np.linalg.norm(self.world.position(self.charger) - self.socket))

    def _grasp_point(self) -> np.ndarray:
        return self.world.point_on(self.charger, [GRASP_OFFSET, 0.0, 0.0])

    def _turn_to_plug(self) -> float:
        """The hand turn that puts the fingers either side of the plug (along the wall)."""
        robot = self.robot
        dyaw = grasp_yaw(robot.ee_yaw(), self.world.yaw(self.charger), np.pi)
        return wrist_safe_yaw(dyaw, robot.joint_angles()[6], np.pi)

    def success(self) -> bool:
        return self._pulled_out() >= UNPLUGGED

    def stage_checks(self) -> list[bool]:
        robot = self.robot
        ee, grasp = robot.ee_position(), self._grasp_point()
        xy_error = np.linalg.norm(ee[:2] - grasp[:2])
        aligned = abs(grasp_yaw(robot.ee_yaw(), self.world.yaw(self.charger), np.pi)) < ALIGNED
        above = xy_error < 0.03 and ee[2] > grasp[2] + CHARGER_HALF[2]
        enclosed = (
            aligned and xy_error < 0.015 and abs(ee[2] - grasp[2]) < 0.015
            and robot.gripper_opening() > 2 * CHARGER_HALF[1] - 0.004
        )
        return [aligned and above, enclosed, robot.is_grasping(self.charger), self.success()]

    def first_subgoal(self) -> np.ndarray:
        return self._grasp_point() + [0, 0, GRASP_HOVER]

    def oracle(self) -> Command:
        robot = self.robot
        ee, grasp = robot.ee_position(), self._grasp_point()
        if robot.is_grasping(self.charger):
            # Pull along the wall normal, past the success distance, once the fingers have
            # closed on the plug.
            goal = self.socket + self.normal * (UNPLUGGED + 0.03)
            if self.gripper_busy():
                return Command.stay(-1.0)
            return self.move_to(ee + goal - self.world.position(self.charger), -1.0)
        dyaw = self._turn_to_plug()
        return self.grasp_from_above(grasp, 2 * CHARGER_HALF[1], dyaw, DESCEND_ALIGNED)
