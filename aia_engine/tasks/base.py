"""What every task provides: a scene, a success predicate, ordered stages and an oracle.

A task builds its objects into a ``World`` beside a ``Panda``, from a seeded random generator.
Its oracle is closed-loop and stateless: ``oracle()`` looks only at the current simulator state
(object poses, gripper opening, contacts), never at a step counter or a remembered phase, so it
can take over from any state a policy reached.

Oracles move as RLBench's scripted demonstrations do: point to point between waypoints, with
bounded speed and acceleration, settling at each waypoint before the next. ``Task.move_to`` is
the one motion primitive every task uses; the waypoints and the order of phases stay in each
task, each phase chosen from the state alone (a settle is "close to the waypoint and slow").
``Task.grasp_from_above`` is the one approach, descent and closing that every task which
picks an object up shares.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from aia_engine.limits import MAX_EPISODE_STEPS
from aia_engine.sim.panda import CONTROL_DT, LOWER, UPPER, Panda
from aia_engine.sim.world import World

CORRECT_TRAJECTORY = "correct trajectory"

# The oracles' motion limits: about RLBench's scripted motion (bounded joint speed, ~5-10 cm/s
# peak at the hand). One set for every task, not tuned per task.
MAX_SPEED = 0.10  # m/s, end effector
MAX_ACCEL = 0.25  # m/s^2: full speed after 0.4 s, and a stop from it within 2 cm
MAX_YAW_RATE = 0.5  # rad/s
MAX_YAW_ACCEL = 1.5  # rad/s^2
MAX_TURN_RATE = 0.6  # rad/s: the hand's whole turn (yaw, and righting a tilted hand)
MAX_JOINT_SPEED = 0.5  # rad/s, each arm joint
SETTLE_SPEED = 0.01  # m/s: slower than this at a waypoint counts as settled
FINGERS_SETTLED = 0.005  # m/s: fingers moving slower than this have finished their motion
ON_COURSE_COS = np.cos(np.radians(15.0))  # moving within this of the next phase's direction
DOWN = np.array([0.0, 0.0, -1.0])

# The top-down grasp every picking task shares (``Task.grasp_from_above``).
GRASP_HOVER = 0.10  # m: the pre-grasp point above the grasp point
GRASP_CENTRED = 0.01  # m: centred this well above it ...
GRASP_TURNED = 0.08  # rad: ... and turned this close to the grasp yaw, the hand may descend
GRASP_HOVER_XY = 0.02  # m: centred worse than this, the hand goes back up to the hover height
GRASP_LOWEST = 0.02  # m: the lowest the hand centres from, above the grasp point
GRASP_REACHED = 0.005  # m: the hand this close above the grasp point closes the fingers
MISSED_GRASP = 0.004  # m: fingers closed this much narrower than the object hold nothing


@dataclass(frozen=True)
class Command:
    """A Cartesian end-effector command: position delta (m), yaw delta (rad), gripper."""

    dpos: np.ndarray
    dyaw: float = 0.0
    gripper: float = 1.0  # >= 0 open, < 0 close

    @classmethod
    def stay(cls, gripper: float) -> Command:
        """No motion: the hand waits where it is, the gripper commanded to ``gripper``."""
        return cls(np.zeros(3), 0.0, gripper)


def braking_speed(distance: float, max_accel: float, dt: float = CONTROL_DT) -> float:
    """The fastest speed from which steps slowing by ``max_accel * dt`` each stop exactly at
    ``distance``: n steps of speeds a*dt*(n, n-1, ..., 1) cover a*dt^2*n(n+1)/2."""
    n = (np.sqrt(1.0 + 8.0 * distance / (max_accel * dt * dt)) - 1.0) / 2.0
    return float(max_accel * dt * n)


def approach(
    position, velocity, goal, max_speed: float, max_accel: float, dt: float = CONTROL_DT
) -> np.ndarray:
    """The next control step's displacement toward ``goal`` (a trapezoidal velocity profile).

    The step points at the goal. Its speed changes from the current speed toward the goal by
    at most ``max_accel * dt``, and stays within min(``max_speed``, the braking speed for the
    remaining distance); the step never goes past the goal. A point that follows its steps
    exactly starts, cruises and stops at the goal within both bounds. Motion the oracle did not
    command (sideways, or faster than the envelope: a policy, a push, a contact) is not carried
    on: it is dropped at once.
    """
    position, velocity, goal = (np.asarray(x, dtype=float) for x in (position, velocity, goal))
    error = goal - position
    distance = float(np.linalg.norm(error))
    if distance == 0.0:
        return np.zeros_like(error)
    heading = error / distance
    current = max(0.0, float(velocity @ heading))
    envelope = min(max_speed, braking_speed(distance, max_accel, dt))
    speed = min(envelope, current + max_accel * dt)
    return heading * min(speed * dt, distance)


def limit_joint_speed(delta: np.ndarray, max_speed: float = MAX_JOINT_SPEED) -> np.ndarray:
    """Scale a joint-delta step (all joints alike, so the hand keeps its direction) so that no
    joint moves faster than ``max_speed``."""
    delta = np.asarray(delta, dtype=float)
    largest = float(np.max(np.abs(delta))) if delta.size else 0.0
    bound = max_speed * CONTROL_DT
    return delta * (bound / largest) if largest > bound else delta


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
    A target needs ``margin`` from the limits only while the turn to it is at least that long,
    and then as much as the turn left: the wrist's angle for one world yaw drifts as the other
    joints move, and a fixed margin made the choice flip by ``symmetry`` on every step once
    the wrist had arrived at a target on the margin's edge.
    """
    choices = sorted((dyaw + k * symmetry for k in range(-2, 3)), key=abs)
    for choice in choices:
        keep = min(margin, abs(choice))
        if LOWER[6] + keep <= wrist_angle - choice <= UPPER[6] - keep:
            return choice
    return dyaw


class Task(ABC):
    """A manipulation task. Subclasses set the class attributes and implement the hooks."""

    name: str
    description: str
    stage_names: tuple[str, ...]  # the first is always CORRECT_TRAJECTORY
    max_steps: int = MAX_EPISODE_STEPS  # CEILing's episodes: up to 300 steps at 20 Hz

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

    def move_to(self, goal, gripper: float, dyaw: float = 0.0) -> Command:
        """A step toward the end-effector ``goal`` (and a yaw change of ``dyaw``), within the
        oracles' speed and acceleration limits, from the arm's current motion."""
        robot = self.robot
        dpos = approach(robot.ee_position(), robot.ee_velocity(), goal, MAX_SPEED, MAX_ACCEL)
        turn = approach([0.0], [robot.ee_yaw_rate()], [dyaw], MAX_YAW_RATE, MAX_YAW_ACCEL)
        return Command(dpos, float(turn[0]), gripper)

    def grasp_from_above(
        self, point, width: float, dyaw: float, yaw_tolerance: float = GRASP_TURNED
    ) -> Command:
        """The oracle's top-down grasp of an object ``width`` across the fingers at ``point``
        (while not holding it): fingers open, turn by ``dyaw`` and centre above it and stop;
        only then descend onto it and stop; then close. Fingers that closed on nothing open
        again while the hand backs off upward."""
        robot = self.robot
        ee = robot.ee_position()
        if robot.gripper_opening() < width - MISSED_GRASP:
            return self.move_to([ee[0], ee[1], point[2] + GRASP_HOVER], 1.0)
        xy_error = np.linalg.norm(ee[:2] - point[:2])
        if xy_error > GRASP_CENTRED or abs(dyaw) > yaw_tolerance or not self.settled(DOWN):
            if xy_error > GRASP_HOVER_XY:
                height = point[2] + GRASP_HOVER
            else:
                height = point[2] + np.clip(ee[2] - point[2], GRASP_LOWEST, GRASP_HOVER)
            return self.move_to([point[0], point[1], height], 1.0, dyaw)
        if ee[2] - point[2] > GRASP_REACHED or not self.settled():
            return self.move_to(point, 1.0, dyaw)
        return Command.stay(-1.0)

    def settled(self, next_direction=None) -> bool:
        """The hand has stopped at its waypoint, or is already on its way along
        ``next_direction`` (the next phase's motion): a phase that starts at a waypoint starts
        only once this holds, so the oracle stops at each waypoint as RLBench's do."""
        velocity = self.robot.ee_velocity()
        speed = float(np.linalg.norm(velocity))
        if speed < SETTLE_SPEED:
            return True
        if next_direction is None:
            return False
        direction = np.asarray(next_direction, dtype=float)
        return float(velocity @ direction) >= ON_COURSE_COS * speed * float(np.linalg.norm(direction))

    def fingers_settled(self) -> bool:
        """The fingers have finished opening or closing (or are held still by an object)."""
        return abs(self.robot.gripper_speed()) < FINGERS_SETTLED

    def gripper_busy(self) -> bool:
        """The hand waits while its fingers finish closing or opening, as RLBench's gripper
        actions finish before the arm moves on (once under way, the hand no longer waits)."""
        resting = float(np.linalg.norm(self.robot.ee_velocity())) < SETTLE_SPEED
        return resting and not self.fingers_settled()

    def after_step(self) -> None:
        """Called after each control step (e.g. to break a constraint pulled too hard)."""
