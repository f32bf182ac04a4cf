"""PyBullet world, Franka Panda arm and cameras."""

from aia_engine.sim.camera import SceneCamera, WristCamera
from aia_engine.sim.panda import Panda
from aia_engine.sim.world import World

__all__ = ["Panda", "SceneCamera", "World", "WristCamera"]
