"""Take the lid off a saucepan: grasp the lid's bar knob and lift the lid clear of the pan."""

from __future__ import annotations

import numpy as np

from aia_engine.tasks.base import CORRECT_TRAJECTORY, Command, Task, grasp_yaw, toward
from aia_engine.tasks.registry import register
from aia_engine.tasks.scatter import scatter

PAN_RADIUS = 0.08  # outer radius of the wall ring
PAN_HEIGHT = 0.06
WALL_THICKNESS = 0.006
WALL_SEGMENTS = 10
PAN_COLOUR = (0.35, 0.37, 0.42, 1.0)
HANDLE_COLOUR = (0.12, 0.12, 0.12, 1.0)

LID_RADIUS = PAN_RADIUS + 0.008
LID_THICKNESS = 0.008
FLANGE_DEPTH = 0.008  # a disk under the lid, inside the rim, keeps the lid centred
KNOB_HALF = (0.025, 0.008, 0.015)  # a bar, along the lid's x axis
KNOB_CENTRE_Z = LID_THICKNESS / 2 + KNOB_HALF[2]  # above the lid's centre
LID_COLOUR = (0.75, 0.78, 0.82, 1.0)
KNOB_COLOUR = (0.85, 0.15, 0.1, 1.0)

REST_Z = PAN_HEIGHT + LID_THICKNESS / 2  # lid centre when it sits on the rim
GRASP_ABOVE_KNOB = 0.004  # grasp a little above the knob's centre: fingertips clear the lid
HOVER = 0.10  # pre-grasp height above the grasp point
LIFT = 0.12  # success: lid centre this far above its resting height ...
LIFT_Z = REST_Z + LIFT


def _add_pan(world, xy, yaw: float) -> int:
    """Bottom disk, a ring of wall boxes turned to face the centre, a handle along +x.

    ``World.add_compound`` takes no per-part rotation, so the pan is built here directly.
    """
    b = world.bullet
    chord = 2 * PAN_RADIUS * np.tan(np.pi / WALL_SEGMENTS)
    ring = PAN_RADIUS - WALL_THICKNESS / 2
    angles = 2 * np.pi * np.arange(WALL_SEGMENTS) / WALL_SEGMENTS
    types = [b.GEOM_CYLINDER] + [b.GEOM_BOX] * (WALL_SEGMENTS + 1)
    half = [[0, 0, 0]] + [[WALL_THICKNESS / 2, chord / 2, PAN_HEIGHT / 2]] * WALL_SEGMENTS
    half.append([0.06, 0.012, 0.006])
    frames = [[0, 0, 0.004]] + [[ring * np.cos(a), ring * np.sin(a), PAN_HEIGHT / 2] for a in angles]
    frames.append([PAN_RADIUS + 0.055, 0, PAN_HEIGHT - 0.012])
    turns = [[0, 0, 0, 1]] + [b.getQuaternionFromEuler((0, 0, a)) for a in angles] + [[0, 0, 0, 1]]
    shape = dict(
        shapeTypes=types, halfExtents=half, radii=[PAN_RADIUS] + [0] * (WALL_SEGMENTS + 1),
        lengths=[0.008] + [0] * (WALL_SEGMENTS + 1),
    )
    col = b.createCollisionShapeArray(
        **shape, collisionFramePositions=frames, collisionFrameOrientations=turns
    )
    vis = b.createVisualShapeArray(
        **shape, visualFramePositions=frames, visualFrameOrientations=turns,
        rgbaColors=[PAN_COLOUR] * (WALL_SEGMENTS + 1) + [HANDLE_COLOUR],
    )
    pan = b.createMultiBody(1.0, col, vis, [*xy, 0.0], b.getQuaternionFromEuler((0, 0, yaw)))
    world.set_friction(pan, 1.0)
    return pan


@register
class TakeLidOffSaucepan(Task):
    name = "take_lid_off_saucepan"
    description = "grasp the saucepan lid by its knob and lift it off the pan"
    stage_names = (CORRECT_TRAJECTORY, "approach lid", "grasp lid")
    max_steps = 150

    def build(self, rng: np.random.Generator) -> None:
        w = self.world
        (xy,) = scatter(rng, 1, min_distance=0.0)
        yaw = rng.uniform(-np.pi, np.pi)
        self.pan = _add_pan(w, xy, yaw)
        lid_parts = [
            ("cylinder", (LID_RADIUS, LID_THICKNESS), (0, 0, 0), LID_COLOUR),
            ("cylinder", (PAN_RADIUS - WALL_THICKNESS - 0.004, FLANGE_DEPTH),
             (0, 0, -(LID_THICKNESS + FLANGE_DEPTH) / 2), LID_COLOUR),
            ("box", KNOB_HALF, (0, 0, KNOB_CENTRE_Z), KNOB_COLOUR),
        ]
        self.lid = w.add_compound(lid_parts, [*xy, REST_Z], yaw, mass=0.15)

    def target_bodies(self) -> list[int]:
        return [self.lid]

    def _grasp_point(self) -> np.ndarray:
        """The knob's grasp point in the world, following the lid if it tilted or fell."""
        b = self.world.bullet
        pos, orn = b.getBasePositionAndOrientation(self.lid)
        rot = np.asarray(b.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.asarray(pos) + rot @ [0.0, 0.0, KNOB_CENTRE_Z + GRASP_ABOVE_KNOB]

    def success(self) -> bool:
        return self.world.position(self.lid)[2] >= LIFT_Z and self.robot.is_grasping(self.lid)

    def stage_checks(self) -> list[bool]:
        ee, knob = self.robot.ee_position(), self._grasp_point()
        near = np.linalg.norm(ee[:2] - knob[:2]) < 0.02 and ee[2] - knob[2] < 0.04
        return [near, self.robot.is_grasping(self.lid)]

    def first_subgoal(self) -> np.ndarray:
        return self._grasp_point() + [0, 0, HOVER]

    def oracle(self) -> Command:
        robot = self.robot
        ee, knob = robot.ee_position(), self._grasp_point()
        dyaw = grasp_yaw(robot.ee_yaw(), self.world.yaw(self.lid), symmetry=np.pi)
        if robot.is_grasping(self.lid):
            lid_z = self.world.position(self.lid)[2]
            return Command(toward(ee, [ee[0], ee[1], ee[2] + LIFT_Z + 0.03 - lid_z]), 0.0, -1.0)
        if robot.gripper_opening() < 2 * KNOB_HALF[1] - 0.004:
            # Closed but not holding: open and back off upward.
            return Command(toward(ee, [ee[0], ee[1], knob[2] + HOVER]), 0.0, 1.0)
        xy_error = np.linalg.norm(ee[:2] - knob[:2])
        if xy_error > 0.006 or abs(dyaw) > 0.08:
            # Align above the knob first; only descend once centred.
            height = knob[2] + (HOVER if xy_error > 0.02 else max(ee[2] - knob[2], 0.02))
            return Command(toward(ee, [knob[0], knob[1], height]), dyaw, 1.0)
        if ee[2] - knob[2] > 0.005:
            return Command(toward(ee, knob, gain=0.8), dyaw, 1.0)
        return Command(np.zeros(3), 0.0, -1.0)
