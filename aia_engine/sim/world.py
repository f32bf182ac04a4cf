"""One PyBullet physics server in DIRECT mode, with builders for procedural objects.

Physics runs at 240 Hz and control at 20 Hz (12 substeps per control step). Each world owns
its own server (``BulletClient``), so several worlds can live in one process.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pybullet as p
from pybullet_utils.bullet_client import BulletClient

PHYSICS_HZ = 240
CONTROL_HZ = 20
SUBSTEPS = PHYSICS_HZ // CONTROL_HZ

TABLE_TOP_Z = 0.0
TABLE_COLOUR = (0.62, 0.52, 0.40, 1.0)
OBJECT_FRICTION = 1.0


class World:
    """A physics server with a table whose top is the plane z = 0."""

    def __init__(self) -> None:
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

    def add_compound(
        self,
        parts: Sequence[tuple[str, Sequence[float], Sequence[float], Sequence[float]]],
        position: Sequence[float],
        yaw: float = 0.0,
        mass: float = 0.0,
        friction: float = OBJECT_FRICTION,
    ) -> int:
        """A rigid body made of several shapes.

        ``parts`` holds ``(kind, size, local_position, rgba)`` with kind ``"box"`` (size = half
        extents) or ``"cylinder"`` (size = radius, height).
        """
        b = self.bullet
        kinds, sizes, frames, colours = zip(*parts)
        col_args, vis_args = _shape_arrays(b, kinds, sizes)
        col = b.createCollisionShapeArray(
            shapeTypes=col_args["types"],
            halfExtents=col_args["half"],
            radii=col_args["radii"],
            lengths=col_args["lengths"],
            collisionFramePositions=[list(f) for f in frames],
        )
        vis = b.createVisualShapeArray(
            shapeTypes=vis_args["types"],
            halfExtents=vis_args["half"],
            radii=vis_args["radii"],
            lengths=vis_args["lengths"],
            rgbaColors=[list(c) for c in colours],
            visualFramePositions=[list(f) for f in frames],
        )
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


def _shape_arrays(b: BulletClient, kinds, sizes):
    types, half, radii, lengths = [], [], [], []
    for kind, size in zip(kinds, sizes):
        if kind == "box":
            types.append(b.GEOM_BOX)
            half.append(list(size))
            radii.append(0.0)
            lengths.append(0.0)
        elif kind == "cylinder":
            types.append(b.GEOM_CYLINDER)
            half.append([0.0, 0.0, 0.0])
            radii.append(float(size[0]))
            lengths.append(float(size[1]))
        else:
            raise ValueError(f"unknown shape kind {kind!r}; use 'box' or 'cylinder'")
    args = {"types": types, "half": half, "radii": radii, "lengths": lengths}
    return args, args
