"""One PyBullet physics server in DIRECT mode, with builders for procedural objects.

Physics runs at 240 Hz and control at 20 Hz (12 substeps per control step). Each world owns
its own server (``BulletClient``), so several worlds can live in one process.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from aia_engine.sim.quiet import quiet_fd

with quiet_fd(2):  # pybullet writes its build time to stderr on import
    import pybullet as p
    from pybullet_utils.bullet_client import BulletClient

PHYSICS_HZ = 240
CONTROL_HZ = 20
SUBSTEPS = PHYSICS_HZ // CONTROL_HZ

TABLE_TOP_Z = 0.0
TABLE_COLOUR = (0.62, 0.52, 0.40, 1.0)
OBJECT_FRICTION = 1.0


@dataclass(frozen=True)
class Part:
    """One shape of a compound body, placed in the body's frame.

    ``size`` is the half extents of a box, or (radius, height) of a cylinder. A part with
    ``collide=False`` is only drawn: detail that would otherwise snag, such as a plug's
    prongs inside a wall without holes.
    """

    kind: Literal["box", "cylinder"]
    size: Sequence[float]
    position: Sequence[float]
    rgba: Sequence[float]
    yaw: float = 0.0  # about the body's z axis
    collide: bool = True

    def __post_init__(self) -> None:
        if self.kind not in ("box", "cylinder"):
            raise ValueError(f"unknown shape kind {self.kind!r}; use 'box' or 'cylinder'")


@dataclass(frozen=True)
class Link:
    """A body's one moving part on a joint to its base, placed in the base's frame.

    ``joint`` is "prismatic" (a button's cap) or "revolute" (a door), moving along or about
    ``axis`` between ``limits``; ``inertial_position`` is the link's centre of mass in its
    own frame.
    """

    shapes: tuple[int, int]  # collision, visual: from ``World.shape`` or ``World.shapes``
    mass: float
    position: Sequence[float]
    joint: Literal["prismatic", "revolute"]
    axis: Sequence[float]
    limits: tuple[float, float]
    inertial_position: Sequence[float] = (0.0, 0.0, 0.0)


_JOINT_TYPES = {"prismatic": p.JOINT_PRISMATIC, "revolute": p.JOINT_REVOLUTE}


class World:
    """A physics server with a table whose top is the plane z = 0."""

    def __init__(self) -> None:
        with quiet_fd(1):  # and "argv[0]=" to stdout on connect
            self.bullet = BulletClient(connection_mode=p.DIRECT)
        self.reset()

    def reset(self) -> None:
        """Remove every body and start again with an empty table."""
        b = self.bullet
        b.resetSimulation()
        b.setGravity(0.0, 0.0, -9.81)
        b.setTimeStep(1.0 / PHYSICS_HZ)
        b.setPhysicsEngineParameter(numSolverIterations=50, deterministicOverlappingPairs=1)
        self.bodies: dict[str, int] = {}
        self.table = self.add_box(
            "table", (0.75, 0.75, 0.025), (0.35, 0.0, TABLE_TOP_Z - 0.025), mass=0.0,
            rgba=TABLE_COLOUR,
        )

    def step(self) -> None:
        """Advance one control step (12 physics substeps)."""
        for _ in range(SUBSTEPS):
            self.bullet.stepSimulation()

    def close(self) -> None:
        if self.bullet is not None:
            self.bullet.disconnect()
            self.bullet = None

    # -- named bodies (as panda-gym's ``sim.create_box(body_name=...)``) ------------------

    def register_body(self, name: str, body: int) -> int:
        """Name ``body`` so that tests and tools can find it; every name once per scene."""
        if name in self.bodies:
            raise ValueError(
                f"a body named {name!r} is already in this scene; give each body its own name"
            )
        self.bodies[name] = body
        return body

    def body(self, name: str) -> int:
        """The id of the body named ``name``."""
        try:
            return self.bodies[name]
        except KeyError:
            known = ", ".join(self.bodies)
            raise KeyError(f"no body named {name!r}; this scene has {known}") from None

    def shape(self, kind: Literal["box", "cylinder"], size: Sequence[float], rgba: Sequence[float]):
        """The collision and visual shape of one box (half extents) or cylinder (radius,
        height) centred on its body's frame."""
        b = self.bullet
        if kind == "box":
            col = b.createCollisionShape(b.GEOM_BOX, halfExtents=list(size))
            vis = b.createVisualShape(b.GEOM_BOX, halfExtents=list(size), rgbaColor=list(rgba))
        elif kind == "cylinder":
            radius, height = size
            col = b.createCollisionShape(b.GEOM_CYLINDER, radius=radius, height=height)
            vis = b.createVisualShape(
                b.GEOM_CYLINDER, radius=radius, length=height, rgbaColor=list(rgba)
            )
        else:
            raise ValueError(f"unknown shape kind {kind!r}; use 'box' or 'cylinder'")
        return col, vis

    def shapes(self, parts: Sequence[Part]) -> tuple[int, int]:
        """The collision shape (-1 when no part collides) and the visual shape of ``parts``,
        for a body's base or for a multi-body link."""
        b = self.bullet
        colliding = [part for part in parts if part.collide]
        col = -1
        if colliding:
            shape, positions, orientations = _shape_arrays(b, colliding)
            col = b.createCollisionShapeArray(
                **shape,
                collisionFramePositions=positions,
                collisionFrameOrientations=orientations,
            )
        shape, positions, orientations = _shape_arrays(b, parts)
        vis = b.createVisualShapeArray(
            **shape,
            rgbaColors=[list(part.rgba) for part in parts],
            visualFramePositions=positions,
            visualFrameOrientations=orientations,
        )
        return col, vis

    def add_box(
        self,
        name: str,
        half_extents: Sequence[float],
        position: Sequence[float],
        yaw: float = 0.0,
        mass: float = 0.1,
        rgba: Sequence[float] = (0.8, 0.2, 0.2, 1.0),
        friction: float = OBJECT_FRICTION,
    ) -> int:
        shapes = self.shape("box", half_extents, rgba)
        return self.add_body(name, shapes, position, yaw, mass, friction)

    def add_cylinder(
        self,
        name: str,
        radius: float,
        height: float,
        position: Sequence[float],
        mass: float = 0.1,
        rgba: Sequence[float] = (0.2, 0.6, 0.2, 1.0),
        friction: float = OBJECT_FRICTION,
    ) -> int:
        shapes = self.shape("cylinder", (radius, height), rgba)
        return self.add_body(name, shapes, position, 0.0, mass, friction)

    def add_compound(
        self,
        name: str,
        parts: Sequence[Part],
        position: Sequence[float],
        yaw: float = 0.0,
        mass: float = 0.0,
        friction: float = OBJECT_FRICTION,
    ) -> int:
        """A rigid body made of several shapes."""
        return self.add_body(name, self.shapes(parts), position, yaw, mass, friction)

    def add_body(
        self,
        name: str,
        shapes: tuple[int, int],
        position: Sequence[float],
        yaw: float = 0.0,
        mass: float = 0.0,
        friction: float = OBJECT_FRICTION,
        link: Link | None = None,
    ) -> int:
        """A body from its base's (collision, visual) shapes, turned by ``yaw`` about z, with
        at most one ``link`` on a joint (a button's cap, a door)."""
        b = self.bullet
        col, vis = shapes
        orientation = b.getQuaternionFromEuler((0.0, 0.0, yaw))
        if link is None:
            body = b.createMultiBody(mass, col, vis, list(position), orientation)
        else:
            link_col, link_vis = link.shapes
            body = b.createMultiBody(
                mass, col, vis, list(position), orientation,
                linkMasses=[link.mass],
                linkCollisionShapeIndices=[link_col],
                linkVisualShapeIndices=[link_vis],
                linkPositions=[list(link.position)],
                linkOrientations=[[0, 0, 0, 1]],
                linkInertialFramePositions=[list(link.inertial_position)],
                linkInertialFrameOrientations=[[0, 0, 0, 1]],
                linkParentIndices=[0],
                linkJointTypes=[_JOINT_TYPES[link.joint]],
                linkJointAxis=[list(link.axis)],
            )
        self.set_friction(body, friction)
        if link is not None:
            lower, upper = link.limits
            b.changeDynamics(body, 0, jointLowerLimit=lower, jointUpperLimit=upper)
        return self.register_body(name, body)

    def set_friction(self, body: int, friction: float) -> None:
        b = self.bullet
        for link in range(-1, b.getNumJoints(body)):
            b.changeDynamics(body, link, lateralFriction=friction, spinningFriction=0.001)

    # -- joints and constraints -----------------------------------------------------------

    def joint_position(self, body: int) -> float:
        """The position of a body's one joint (m or rad)."""
        return self.bullet.getJointState(body, 0)[0]

    def set_joint_position(self, body: int, position: float) -> None:
        self.bullet.resetJointState(body, 0, position)

    def spring(self, body: int, rest: float, force: float) -> None:
        """A motor that pulls the body's joint back toward ``rest`` with at most ``force``."""
        b = self.bullet
        b.setJointMotorControl2(body, 0, b.POSITION_CONTROL, targetPosition=rest, force=force)

    def joint_friction(self, body: int, force: float) -> None:
        """Friction on the body's joint: a velocity motor toward rest is PyBullet's joint
        friction, holding the joint wherever it is left."""
        b = self.bullet
        b.setJointMotorControl2(body, 0, b.VELOCITY_CONTROL, targetVelocity=0.0, force=force)

    def pin(self, body: int, position: Sequence[float], yaw: float, max_force: float) -> int:
        """Hold ``body`` at a pose with a fixed constraint that gives way above ``max_force``;
        returns the constraint for ``unpin``."""
        b = self.bullet
        constraint = b.createConstraint(
            body, -1, -1, -1, b.JOINT_FIXED, [0, 0, 0], [0, 0, 0], list(position),
            childFrameOrientation=b.getQuaternionFromEuler((0.0, 0.0, yaw)),
        )
        b.changeConstraint(constraint, maxForce=max_force)
        return constraint

    def unpin(self, constraint: int) -> None:
        self.bullet.removeConstraint(constraint)

    # -- state queries -------------------------------------------------------------------

    def position(self, body: int, link: int = -1) -> np.ndarray:
        b = self.bullet
        if link < 0:
            return np.asarray(b.getBasePositionAndOrientation(body)[0])
        return np.asarray(b.getLinkState(body, link, computeForwardKinematics=True)[4])

    def rotation(self, body: int) -> np.ndarray:
        """The body's orientation as a 3 x 3 matrix (its columns: the body's axes)."""
        b = self.bullet
        orn = b.getBasePositionAndOrientation(body)[1]
        return np.asarray(b.getMatrixFromQuaternion(orn)).reshape(3, 3)

    def point_on(self, body: int, offset: Sequence[float]) -> np.ndarray:
        """Where a point given in the body's frame (``offset`` from its origin) is in the
        world, following the body as it moves, tilts or falls."""
        return self.position(body) + self.rotation(body) @ offset

    def yaw(self, body: int, link: int = -1) -> float:
        b = self.bullet
        if link < 0:
            orn = b.getBasePositionAndOrientation(body)[1]
        else:
            orn = b.getLinkState(body, link, computeForwardKinematics=True)[5]
        return float(b.getEulerFromQuaternion(orn)[2])

    def in_contact(self, a: int, b: int, link_a: int | None = None) -> bool:
        kwargs = {} if link_a is None else {"linkIndexA": link_a}
        return len(self.bullet.getContactPoints(bodyA=a, bodyB=b, **kwargs)) > 0


def _shape_arrays(b: BulletClient, parts: Sequence[Part]):
    """Bullet's per-shape argument lists for ``parts``, and each part's frame."""
    types, half, radii, lengths = [], [], [], []
    for part in parts:
        if part.kind == "box":
            types.append(b.GEOM_BOX)
            half.append(list(part.size))
            radii.append(0.0)
            lengths.append(0.0)
        else:
            types.append(b.GEOM_CYLINDER)
            half.append([0.0, 0.0, 0.0])
            radii.append(float(part.size[0]))
            lengths.append(float(part.size[1]))
    shape = {"shapeTypes": types, "halfExtents": half, "radii": radii, "lengths": lengths}
    positions = [list(part.position) for part in parts]
    orientations = [b.getQuaternionFromEuler((0.0, 0.0, part.yaw)) for part in parts]
    return shape, positions, orientations
