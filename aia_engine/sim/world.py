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
        self.table = self.add_box(
            (0.75, 0.75, 0.025), (0.35, 0.0, TABLE_TOP_Z - 0.025), mass=0.0, rgba=TABLE_COLOUR
        )

    def step(self) -> None:
        """Advance one control step (12 physics substeps)."""
        for _ in range(SUBSTEPS):
            self.bullet.stepSimulation()

    def close(self) -> None:
        if self.bullet is not None:
            self.bullet.disconnect()
            self.bullet = None

    # -- procedural objects -------------------------------------------------------------

    def add_box(
        self,
        half_extents: Sequence[float],
        position: Sequence[float],
        yaw: float = 0.0,
        mass: float = 0.1,
        rgba: Sequence[float] = (0.8, 0.2, 0.2, 1.0),
        friction: float = OBJECT_FRICTION,
    ) -> int:
        b = self.bullet
        col = b.createCollisionShape(b.GEOM_BOX, halfExtents=list(half_extents))
        vis = b.createVisualShape(b.GEOM_BOX, halfExtents=list(half_extents), rgbaColor=list(rgba))
        body = b.createMultiBody(
            mass, col, vis, list(position), b.getQuaternionFromEuler((0.0, 0.0, yaw))
        )
        self.set_friction(body, friction)
        return body

    def add_cylinder(
        self,
        radius: float,
        height: float,
        position: Sequence[float],
        mass: float = 0.1,
        rgba: Sequence[float] = (0.2, 0.6, 0.2, 1.0),
        friction: float = OBJECT_FRICTION,
    ) -> int:
        b = self.bullet
        col = b.createCollisionShape(b.GEOM_CYLINDER, radius=radius, height=height)
        vis = b.createVisualShape(b.GEOM_CYLINDER, radius=radius, length=height, rgbaColor=list(rgba))
        body = b.createMultiBody(mass, col, vis, list(position))
        self.set_friction(body, friction)
        return body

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

    def add_compound(
        self,
        parts: Sequence[Part],
        position: Sequence[float],
        yaw: float = 0.0,
        mass: float = 0.0,
        friction: float = OBJECT_FRICTION,
    ) -> int:
        """A rigid body made of several shapes."""
        b = self.bullet
        col, vis = self.shapes(parts)
        body = b.createMultiBody(
            mass, col, vis, list(position), b.getQuaternionFromEuler((0.0, 0.0, yaw))
        )
        self.set_friction(body, friction)
        return body

    def set_friction(self, body: int, friction: float) -> None:
        b = self.bullet
        for link in range(-1, b.getNumJoints(body)):
            b.changeDynamics(body, link, lateralFriction=friction, spinningFriction=0.001)

    # -- state queries -------------------------------------------------------------------

    def position(self, body: int, link: int = -1) -> np.ndarray:
        b = self.bullet
        if link < 0:
            return np.asarray(b.getBasePositionAndOrientation(body)[0])
        return np.asarray(b.getLinkState(body, link, computeForwardKinematics=True)[4])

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
