"""The Franka Panda arm: joint-delta actions, a Cartesian command path through damped IK.

The action (what policies output and episodes store) is the change of the 7 arm joint angles
plus a gripper command in [-1, 1] (>= 0 open, < 0 close). Oracles and operators command the
end effector in Cartesian space (position delta, yaw delta, gripper); ``cartesian_to_action``
turns that into the same joint-delta action, so everything recorded is in one action space.

Velocities are measured over the last control step (the state at its start is kept with the
robot, as a controller keeps its previous sample). PyBullet's instantaneous joint and link
velocities read near zero between control steps: the position servo reaches each step's target
within the step's 50 ms and stops there, so at the control instant the arm is almost still.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np
import pybullet_data

from aia_engine.data.locations import cache_dir
from aia_engine.sim.world import CONTROL_HZ, World

ARM_JOINTS = list(range(7))
FINGER_JOINTS = (9, 10)
HAND_LINK = 8
EE_LINK = 11  # panda_grasptarget: between the fingertips

# End effector at (0.45, 0, 0.45) pointing straight down, yaw 0.
HOME = np.array([0.0, -0.3497, 0.0, -2.1223, 0.0, 1.7726, 0.7854])
LOWER = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
UPPER = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
MAX_FORCE = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]) * 2.0

MAX_JOINT_STEP = 0.1  # rad per control step
MAX_CART_STEP = 0.02  # m per control step (0.4 m/s)
MAX_YAW_STEP = 0.15  # rad per control step
FINGER_OPEN = 0.04  # per finger, m
FINGER_FORCE = 40.0  # N per finger
FINGER_FRICTION = 1.5

CONTROL_DT = 1.0 / CONTROL_HZ  # s per control step

ACTION_DIM = 8
PROPRIO_DIM = 8
# Damped IK takes one entry per movable joint: the 7 arm joints and the 2 fingers. It solves
# from the current angles without a null-space pull toward a rest pose: that pull moves the
# hand by up to ~1 mm a step, as much as a slow step itself (joint limits are kept by the
# clip in ``apply_action``, the wrist's by the tasks' ``wrist_safe_yaw``).
JOINT_DAMPING = [0.05] * 7 + [0.1, 0.1]


def light_urdf() -> Path:
    """The Panda URDF with its collision meshes as visuals.

    The visual meshes hold ~300k lines of OBJ; rendering them dominates frame time. The convex
    collision meshes look close enough at 128x128 and render several times faster.
    """
    src_dir = Path(pybullet_data.getDataPath()) / "franka_panda"
    text = (src_dir / "panda.urdf").read_text()
    text = text.replace("meshes/visual/", "meshes/collision/")
    text = text.replace("package://meshes/", f"{src_dir.as_posix()}/meshes/")
    name = f"panda_light_{hashlib.sha256(text.encode()).hexdigest()[:12]}.urdf"
    try:
        return _written(cache_dir() / name, text)
    except OSError:  # an unusable cache loses only the reuse, here as for the work it caches
        return _written(Path(tempfile.gettempdir()) / f"aia-studio-{os.getuid()}" / name, text)


def _written(out: Path, text: str) -> Path:
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(text)
        os.replace(tmp, out)
    return out


def down_quaternion(bullet, yaw: float):
    """Gripper pointing straight down with the given yaw about the world z axis."""
    return bullet.getQuaternionFromEuler((np.pi, 0.0, yaw))


def turn_toward(current, target, max_angle: float):
    """The orientation (xyzw quaternion) at most ``max_angle`` rad from ``current`` along the
    shortest turn to ``target`` (spherical interpolation)."""
    a, c = np.asarray(current, dtype=float), np.asarray(target, dtype=float)
    dot = float(a @ c)
    if dot < 0.0:
        c, dot = -c, -dot
    angle = 2.0 * np.arccos(min(1.0, dot))
    if angle <= max_angle:
        return tuple(c)
    half, frac = angle / 2.0, max_angle / angle
    mixed = (np.sin((1.0 - frac) * half) * a + np.sin(frac * half) * c) / np.sin(half)
    return tuple(mixed / np.linalg.norm(mixed))


class Panda:
    """A Panda on the table at the origin, with geared fingers."""

    def __init__(self, world: World) -> None:
        self.world = world
        b = world.bullet
        self.body = world.register_body(
            "panda", b.loadURDF(str(light_urdf()), (0, 0, 0), useFixedBase=True)
        )
        for link in range(-1, 12):
            grey = 0.25 if link in (-1, 3, 7) else 0.92
            b.changeVisualShape(self.body, link, rgbaColor=[grey, grey, grey + 0.02, 1.0])
        gear = b.createConstraint(
            self.body, FINGER_JOINTS[0], self.body, FINGER_JOINTS[1],
            jointType=b.JOINT_GEAR, jointAxis=[1, 0, 0],
            parentFramePosition=[0, 0, 0], childFramePosition=[0, 0, 0],
        )
        b.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=50)
        for j in FINGER_JOINTS:
            b.changeDynamics(self.body, j, lateralFriction=FINGER_FRICTION, spinningFriction=0.01)
        self.reset()

    def reset(self, joints: np.ndarray = HOME, gripper_open: bool = True) -> None:
        b = self.world.bullet
        for j, q in zip(ARM_JOINTS, joints):
            b.resetJointState(self.body, j, float(q))
        width = FINGER_OPEN if gripper_open else 0.0
        for j in FINGER_JOINTS:
            b.resetJointState(self.body, j, width)
        self.gripper_command = 1.0 if gripper_open else -1.0
        self._hold(np.asarray(joints, dtype=float))
        self._drive_fingers()
        self._remember_step_start()

    def _remember_step_start(self) -> None:
        self._step_start = (
            self.joint_angles(), self.ee_position(), self.ee_yaw(), self.gripper_opening()
        )

    # -- state -----------------------------------------------------------------------

    def joint_angles(self) -> np.ndarray:
        states = self.world.bullet.getJointStates(self.body, ARM_JOINTS)
        return np.array([s[0] for s in states])

    def gripper_opening(self) -> float:
        """Distance between the fingers, 0 (closed) to 0.08 m (open)."""
        states = self.world.bullet.getJointStates(self.body, FINGER_JOINTS)
        return float(states[0][0] + states[1][0])

    def proprio(self) -> np.ndarray:
        return np.append(self.joint_angles(), self.gripper_opening()).astype(np.float32)

    def ee_position(self) -> np.ndarray:
        return self.world.position(self.body, EE_LINK)

    def ee_yaw(self) -> float:
        """Yaw of the hand's x axis in the world xy plane (0 at home)."""
        b = self.world.bullet
        orn = b.getLinkState(self.body, EE_LINK, computeForwardKinematics=True)[5]
        m = np.asarray(b.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return float(np.arctan2(m[1, 0], m[0, 0]))

    def joint_velocity(self) -> np.ndarray:
        """Arm joint velocities over the last control step, rad/s."""
        return (self.joint_angles() - self._step_start[0]) / CONTROL_DT

    def ee_velocity(self) -> np.ndarray:
        """End-effector velocity over the last control step, m/s."""
        return (self.ee_position() - self._step_start[1]) / CONTROL_DT

    def gripper_speed(self) -> float:
        """How fast the fingers opened (+) or closed (-) over the last control step, m/s."""
        return (self.gripper_opening() - self._step_start[3]) / CONTROL_DT

    def ee_yaw_rate(self) -> float:
        """End-effector yaw rate over the last control step, rad/s."""
        turn = self.ee_yaw() - self._step_start[2]
        return float((turn + np.pi) % (2 * np.pi) - np.pi) / CONTROL_DT

    def hand_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Position and rotation matrix of the hand link (the wrist camera's mount)."""
        b = self.world.bullet
        state = b.getLinkState(self.body, HAND_LINK, computeForwardKinematics=True)
        return np.asarray(state[4]), np.asarray(b.getMatrixFromQuaternion(state[5])).reshape(3, 3)

    def finger_contacts(self, body: int) -> tuple[bool, bool]:
        w = self.world
        return (
            w.in_contact(self.body, body, link_a=FINGER_JOINTS[0]),
            w.in_contact(self.body, body, link_a=FINGER_JOINTS[1]),
        )

    def is_grasping(self, body: int) -> bool:
        """Both fingers touch ``body`` and the gripper is commanded closed."""
        left, right = self.finger_contacts(body)
        return left and right and self.gripper_command < 0

    # -- commands --------------------------------------------------------------------

    def apply_action(self, action: np.ndarray) -> np.ndarray:
        """Apply a joint-delta + gripper action; returns the clipped action actually used."""
        action = np.asarray(action, dtype=float)
        self._remember_step_start()
        delta = np.clip(action[:7], -MAX_JOINT_STEP, MAX_JOINT_STEP)
        gripper = float(np.clip(action[7], -1.0, 1.0))
        target = np.clip(self.joint_angles() + delta, LOWER, UPPER)
        self._hold(target)
        self.gripper_command = gripper
        self._drive_fingers()
        return np.append(delta, gripper)

    def cartesian_to_action(
        self, dpos: np.ndarray, dyaw: float, gripper: float, max_turn: float | None = None
    ) -> np.ndarray:
        """Turn an end-effector command into a joint-delta action (damped IK).

        The hand is turned to point straight down (with the commanded yaw); ``max_turn`` (rad)
        bounds that turn per step, so a tilted hand rights itself gradually and the IK step
        stays small enough to hold the commanded position on the way.
        """
        b = self.world.bullet
        dpos = np.asarray(dpos, dtype=float)
        norm = np.linalg.norm(dpos)
        if norm > MAX_CART_STEP:
            dpos = dpos * (MAX_CART_STEP / norm)
        dyaw = float(np.clip(dyaw, -MAX_YAW_STEP, MAX_YAW_STEP))
        target_pos = self.ee_position() + dpos
        target_orn = down_quaternion(b, self.ee_yaw() + dyaw)
        if max_turn is not None:
            current = b.getLinkState(self.body, EE_LINK, computeForwardKinematics=True)[5]
            target_orn = turn_toward(current, target_orn, max_turn)
        q = self.joint_angles()
        solution = b.calculateInverseKinematics(
            self.body, EE_LINK, target_pos.tolist(), target_orn,
            jointDamping=JOINT_DAMPING, maxNumIterations=20, residualThreshold=1e-5,
        )
        delta = np.clip(np.asarray(solution[:7]) - q, -MAX_JOINT_STEP, MAX_JOINT_STEP)
        return np.append(delta, 1.0 if gripper >= 0 else -1.0).astype(np.float32)

    def _hold(self, target: np.ndarray) -> None:
        b = self.world.bullet
        b.setJointMotorControlArray(
            self.body, ARM_JOINTS, b.POSITION_CONTROL,
            targetPositions=target.tolist(), forces=MAX_FORCE.tolist(),
            positionGains=[0.3] * 7, velocityGains=[1.0] * 7,
        )

    def _drive_fingers(self) -> None:
        b = self.world.bullet
        width = FINGER_OPEN if self.gripper_command >= 0 else 0.0
        b.setJointMotorControlArray(
            self.body, list(FINGER_JOINTS), b.POSITION_CONTROL,
            targetPositions=[width, width], forces=[FINGER_FORCE, FINGER_FORCE],
        )
