"""Cameras: the wrist camera the policy sees and the over-the-shoulder scene camera.

Both use the Tiny renderer without shadows. The wrist render hides the arm and the hand (they
sit behind or beside the camera but would still be rasterised, and the hand would fill the
lower third of the image); the fingers stay visible, as on a real wrist camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aia_engine.sim.panda import HAND_LINK, Panda
from aia_engine.sim.world import World

WRIST_SIZE = 128
SCENE_SIZE = (192, 144)  # width, height


@dataclass
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    segmentation: np.ndarray | None = None  # (H, W) int32 body ids, -1 for background


def _render(world: World, width: int, height: int, view, proj, segmentation: bool) -> Frame:
    b = world.bullet
    flags = 0 if segmentation else b.ER_NO_SEGMENTATION_MASK
    _, _, rgba, _, seg = b.getCameraImage(
        width, height, view, proj, renderer=b.ER_TINY_RENDERER, shadow=0, flags=flags
    )
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
    mask = None
    if segmentation:
        raw = np.asarray(seg, dtype=np.int32).reshape(height, width)
        mask = np.where(raw < 0, -1, raw & ((1 << 24) - 1))
    return Frame(rgb, mask)


class WristCamera:
    """128x128 RGB on the hand, looking along the approach direction past the fingers."""

    # Mount in the hand frame: beside the palm, tilted so the image centre meets the finger
    # axis about 25 cm ahead.
    MOUNT = np.array([0.05, 0.0, 0.0])
    LOOK = np.array([-0.05, 0.0, 0.25])
    FOV = 70.0

    def __init__(self, world: World, robot: Panda, size: int = WRIST_SIZE) -> None:
        self.world, self.robot, self.size = world, robot, size
        self.proj = world.bullet.computeProjectionMatrixFOV(self.FOV, 1.0, 0.01, 2.0)
        self._visible_colours = {
            link: world.bullet.getVisualShapeData(robot.body)[i][7]
            for i, link in enumerate(range(-1, HAND_LINK + 1))
        }

    def render(self, segmentation: bool = False) -> Frame:
        b = self.world.bullet
        pos, rot = self.robot.hand_pose()
        eye = pos + rot @ self.MOUNT
        target = eye + rot @ self.LOOK
        view = b.computeViewMatrix(eye.tolist(), target.tolist(), (rot @ [1.0, 0, 0]).tolist())
        body = self.robot.body
        for link in self._visible_colours:
            b.changeVisualShape(body, link, rgbaColor=[1, 1, 1, 0])
        try:
            return _render(self.world, self.size, self.size, view, self.proj, segmentation)
        finally:
            for link, colour in self._visible_colours.items():
                b.changeVisualShape(body, link, rgbaColor=list(colour))


class SceneCamera:
    """A fixed camera above the robot's right side: the workspace and the gripper at once."""

    EYE = (0.2, -0.7, 0.8)
    TARGET = (0.47, 0.0, 0.18)
    FOV = 55.0

    def __init__(self, world: World, size: tuple[int, int] = SCENE_SIZE) -> None:
        self.world, self.size = world, size
        b = world.bullet
        self.view = b.computeViewMatrix(self.EYE, self.TARGET, (0, 0, 1))
        self.proj = b.computeProjectionMatrixFOV(self.FOV, size[0] / size[1], 0.05, 4.0)

    def render(self, segmentation: bool = False) -> Frame:
        return _render(self.world, self.size[0], self.size[1], self.view, self.proj, segmentation)
