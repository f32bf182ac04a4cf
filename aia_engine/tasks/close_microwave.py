"""Push the open door of a microwave shut (a box with a door on a vertical hinge)."""

from __future__ import annotations

import numpy as np

from aia_engine.sim.world import Link, Part
from aia_engine.tasks.base import CORRECT_TRAJECTORY, DOWN, Command, Task, wrap_angle
from aia_engine.tasks.scatter import scatter

# The body's local frame: +x out of the front face (toward the robot), z up from the table.
DEPTH, WIDTH, HEIGHT = 0.20, 0.30, 0.18  # housing
DOOR_WIDTH, DOOR_THICKNESS = 0.22, 0.016  # the rest of the front is the control panel
# The hinge: the front corner on the robot's left (local -y), just in front of the face.
HINGE = np.array([DEPTH / 2 + DOOR_THICKNESS / 2, -WIDTH / 2])
OPEN_RANGE = np.radians([60.0, 100.0])
YAW_RANGE = np.radians(30.0)  # about facing the robot
CLOSED = np.radians(5.0)  # success: the door within this angle of shut
PUSHED = np.radians(20.0)  # "grasp & push": the door closed this much from where it started
HINGE_FRICTION = 0.3  # N m: holds the door wherever it is left, so it never flaps

HOUSING_COLOUR = (0.86, 0.86, 0.88, 1.0)
CAVITY_COLOUR = (0.08, 0.08, 0.09, 1.0)
PANEL_COLOUR = (0.30, 0.30, 0.33, 1.0)
DOOR_COLOUR = (0.20, 0.42, 0.75, 1.0)
HANDLE_COLOUR = (0.75, 0.75, 0.78, 1.0)

# The oracle pushes the outer face with the closed fingers, the hand just above the door's top
# edge: only the fingers reach down beside the door, so any yaw fits and the wrist keeps yaw 0.
PUSH_RADIUS = 0.16  # from the hinge, toward the free edge
FINGER_HALF = 0.03  # the closed fingers' reach from the end effector's axis, any yaw
STANDOFF = 0.02  # extra gap at the pre-push point
PUSH_INTO = 0.04  # the push aims this far past the fingers' contact, into the door
PUSH_Z = HEIGHT - 0.02  # end effector height while pushing (the hand's underside is 3.5 cm up)
CLEAR_Z = HEIGHT + 0.07  # end effector height that clears the door and the housing
REACH = (0.32, 0.70)  # m from the robot base: the push arc must stay in this band


def door_frame(centre: np.ndarray, yaw: float, angle: float):
    """The hinge's xy, the unit vector along the door to its free edge, and its outer normal."""
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    along = rot @ [np.sin(angle), np.cos(angle)]
    outward = np.array([along[1], -along[0]])
    return centre + rot @ HINGE, along, outward


def push_point(centre: np.ndarray, yaw: float, angle: float, gap: float) -> np.ndarray:
    """The xy on the door's outer side, ``gap`` from its face, where the fingers push."""
    hinge, along, outward = door_frame(centre, yaw, angle)
    return hinge + PUSH_RADIUS * along + (DOOR_THICKNESS / 2 + gap) * outward


class CloseMicrowave(Task):
    name = "close_microwave"
    description = "push the open microwave door shut"
    stage_names = (CORRECT_TRAJECTORY, "approach door", "grasp & push")

    def build(self, rng: np.random.Generator) -> None:
        # Resample until the whole push arc lies within the arm's reach.
        while True:
            (centre,) = scatter(rng, 1, min_distance=0.0, centre=[0.6, 0.0])
            yaw = np.pi + rng.uniform(-YAW_RANGE, YAW_RANGE)
            start = rng.uniform(*OPEN_RANGE)
            arc = [push_point(centre, yaw, a, FINGER_HALF) for a in np.linspace(0, start, 8)]
            if all(REACH[0] <= np.linalg.norm(p) <= REACH[1] for p in arc):
                break
        self.centre, self.body_yaw, self.start_angle = centre, float(yaw), float(start)
        self.microwave = self._build_body()
        self.world.set_joint_position(self.microwave, self.start_angle)
        self.world.joint_friction(self.microwave, HINGE_FRICTION)

    def _build_body(self) -> int:
        w = self.world
        front = DEPTH / 2 + 0.001
        cavity_half = (0.001, DOOR_WIDTH / 2 - 0.015, HEIGHT / 2 - 0.015)
        cavity_at = (front, HINGE[1] + DOOR_WIDTH / 2, 0)
        panel_half = (0.001, (WIDTH - DOOR_WIDTH) / 2 - 0.01, HEIGHT / 2 - 0.02)
        panel_at = (front, (HINGE[1] + DOOR_WIDTH + WIDTH / 2) / 2, 0)
        # The cavity and the control panel are only painted on the housing's front face.
        housing = w.shapes([
            Part("box", (DEPTH / 2, WIDTH / 2, HEIGHT / 2), (0, 0, 0), HOUSING_COLOUR),
            Part("box", cavity_half, cavity_at, CAVITY_COLOUR, collide=False),
            Part("box", panel_half, panel_at, PANEL_COLOUR, collide=False),
        ])
        # The door's frame sits on the hinge; closed, the door extends along local +y.
        door_half = (DOOR_THICKNESS / 2, DOOR_WIDTH / 2, HEIGHT / 2)
        handle_at = (DOOR_THICKNESS / 2 + 0.008, DOOR_WIDTH - 0.02, 0)
        door = Link(
            w.shapes([
                Part("box", door_half, (0, DOOR_WIDTH / 2, 0), DOOR_COLOUR),
                Part("box", (0.008, 0.006, 0.05), handle_at, HANDLE_COLOUR),
            ]),
            mass=0.5,
            position=(HINGE[0], HINGE[1], 0.0),
            joint="revolute",
            axis=(0, 0, -1),  # a positive angle swings the door out toward +x
            limits=(0.0, np.radians(110.0)),
            inertial_position=(0, DOOR_WIDTH / 2, 0),
        )
        return w.add_body(
            "microwave", housing, [*self.centre, HEIGHT / 2], self.body_yaw, friction=0.8, link=door
        )

    def target_bodies(self) -> list[int]:
        return [self.microwave]

    def angle(self) -> float:
        """How far the door is open, rad (0 shut)."""
        return self.world.joint_position(self.microwave)

    def _door_coordinates(self) -> tuple[float, float]:
        """The end effector's position along the door from the hinge and off its outer face."""
        hinge, along, outward = door_frame(self.centre, self.body_yaw, self.angle())
        rel = self.robot.ee_position()[:2] - hinge
        return float(rel @ along), float(rel @ outward) - DOOR_THICKNESS / 2

    def success(self) -> bool:
        return self.angle() <= CLOSED

    def stage_checks(self) -> list[bool]:
        along, off = self._door_coordinates()
        near = 0.06 <= along <= DOOR_WIDTH and -0.005 <= off <= 0.05
        approached = near and self.robot.ee_position()[2] < HEIGHT
        # The hinge friction holds the door, so only a push closes it this far.
        pushed = self.angle() <= self.start_angle - PUSHED
        return [approached, pushed]

    def first_subgoal(self) -> np.ndarray:
        xy = push_point(self.centre, self.body_yaw, self.angle(), FINGER_HALF + STANDOFF)
        return np.array([*xy, CLEAR_Z])

    def oracle(self) -> Command:
        robot = self.robot
        ee, angle = robot.ee_position(), self.angle()
        dyaw = wrap_angle(-robot.ee_yaw())
        along, off = self._door_coordinates()
        outside = 0.06 <= along <= DOOR_WIDTH and 0.0 <= off <= 0.08
        ready = push_point(self.centre, self.body_yaw, angle, FINGER_HALF + STANDOFF)
        goal = push_point(self.centre, self.body_yaw, angle, FINGER_HALF - PUSH_INTO)
        pushing = off < FINGER_HALF + STANDOFF - 0.005 or self.settled([*(goal - ready), 0.0])
        if outside and abs(ee[2] - PUSH_Z) < 0.03 and pushing:
            # Aim into the door: following its arc, the fingers sweep it shut.
            return self.move_to([*goal, PUSH_Z], -1.0, dyaw)
        low = ee[2] < CLEAR_Z - 0.02
        at_ready = np.linalg.norm(ee[:2] - ready) < 0.02 and (low or self.settled(DOWN))
        if (low and outside and off > FINGER_HALF + 0.005) or at_ready:
            # Fingers clear of the door on its outer side: nothing is in the way of the pre-push.
            return self.move_to([*ready, PUSH_Z], -1.0, dyaw)
        if low:
            # Wrong side of the door, or too far off: up first, then around above it.
            return self.move_to([ee[0], ee[1], CLEAR_Z], -1.0, dyaw)
        return self.move_to([*ready, CLEAR_Z], -1.0, dyaw)
