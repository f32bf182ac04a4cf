"""Pick up the crumpled rubbish among two tomatoes, carry it up and over, and drop it in the bin."""

from __future__ import annotations

from itertools import combinations

import numpy as np

from aia_engine.sim.world import Part
from aia_engine.tasks.base import CORRECT_TRAJECTORY, GRASP_HOVER, Command, Task, grasp_yaw
from aia_engine.tasks.scatter import WORKSPACE_CENTRE, WORKSPACE_HALF

RUBBISH_HALF = (0.018, 0.016, 0.016)  # the main crumpled box; a smaller lump sits on top
RUBBISH_COLOUR = (0.22, 0.22, 0.24, 1.0)
LUMP_COLOUR = (0.34, 0.31, 0.27, 1.0)
TOMATO_RADIUS, TOMATO_HEIGHT = 0.022, 0.04
TOMATO_COLOURS = [(0.85, 0.15, 0.1, 1.0), (0.95, 0.55, 0.1, 1.0), (0.2, 0.65, 0.2, 1.0)]
BIN_HALF, BIN_HEIGHT, BIN_WALL = 0.07, 0.10, 0.01  # outer half width, rim height, wall thickness
BIN_INNER = BIN_HALF - BIN_WALL
BIN_COLOUR = (0.3, 0.45, 0.75, 1.0)
BIN_CLEARANCE = 0.20  # bin centre to rubbish: the hand can descend on the rubbish beside the bin
OBSERVE_Z = 0.25  # "return to observe": the EE back up at this height with the rubbish
CARRY_Z = 0.28  # carry height: the lift stops here, above OBSERVE_Z
DROP_XY = 0.02  # release once the rubbish is this close to the bin's centre line


class PutRubbishInBin(Task):
    name = "put_rubbish_in_bin"
    description = "pick up the rubbish among the tomatoes and drop it in the bin"
    stage_names = (
        CORRECT_TRAJECTORY,
        "approach rubbish",
        "grasp rubbish",
        "return to observe",
        "move to bin",
        "release",
    )

    def build(self, rng: np.random.Generator) -> None:
        w = self.world
        bin_xy, rubbish_xy, *tomato_xys = self._placements(rng)
        yaws = rng.uniform(-np.pi / 4, np.pi / 4, size=2)
        lump = (0.010, 0.012, 0.007)
        self.rubbish = w.add_compound(
            "rubbish",
            [
                Part("box", RUBBISH_HALF, (0, 0, 0), RUBBISH_COLOUR),
                Part("box", lump, (0.004, -0.003, RUBBISH_HALF[2] + lump[2] - 0.002), LUMP_COLOUR),
            ],
            [*rubbish_xy, RUBBISH_HALF[2]], yaws[0], mass=0.05,
        )
        colours = [TOMATO_COLOURS[i] for i in rng.choice(3, size=2, replace=False)]
        self.tomatoes = [
            w.add_cylinder(
                f"tomato_{i}", TOMATO_RADIUS, TOMATO_HEIGHT, [*xy, TOMATO_HEIGHT / 2], 0.06, rgba
            )
            for i, (xy, rgba) in enumerate(zip(tomato_xys, colours), start=1)
        ]
        wall_x = (BIN_WALL / 2, BIN_HALF, BIN_HEIGHT / 2)
        wall_y = (BIN_INNER, BIN_WALL / 2, BIN_HEIGHT / 2)
        mid, side = BIN_HEIGHT / 2, BIN_HALF - BIN_WALL / 2
        self.bin = w.add_compound(
            "bin",
            [
                Part("box", (BIN_INNER, BIN_INNER, BIN_WALL / 2), (0, 0, BIN_WALL / 2), BIN_COLOUR),
                Part("box", wall_x, (side, 0, mid), BIN_COLOUR),
                Part("box", wall_x, (-side, 0, mid), BIN_COLOUR),
                Part("box", wall_y, (0, side, mid), BIN_COLOUR),
                Part("box", wall_y, (0, -side, mid), BIN_COLOUR),
            ],
            [*bin_xy, 0.0], yaws[1], mass=0.0,
        )

    @staticmethod
    def _placements(rng: np.random.Generator) -> list[np.ndarray]:
        """Bin, rubbish and two tomatoes over the workspace; the bin kept clear of the others."""
        for _ in range(1000):
            points = [WORKSPACE_CENTRE + rng.uniform(-WORKSPACE_HALF, WORKSPACE_HALF, 2)
                      for _ in range(4)]
            bin_xy, rubbish_xy, *tomato_xys = points
            apart = all(np.linalg.norm(a - b) >= 0.09 for a, b in combinations(points[1:], 2))
            tomato_clearance = BIN_HALF * np.sqrt(2) + TOMATO_RADIUS + 0.01  # outside any corner
            clear = np.linalg.norm(rubbish_xy - bin_xy) >= BIN_CLEARANCE and all(
                np.linalg.norm(t - bin_xy) >= tomato_clearance for t in tomato_xys
            )
            if apart and clear:
                return points
        raise RuntimeError("could not place the bin, the rubbish and the tomatoes")

    def target_bodies(self) -> list[int]:
        return [self.rubbish]

    def _rubbish(self) -> np.ndarray:
        return self.world.position(self.rubbish)

    def _rubbish_yaw(self) -> float:
        """Yaw of the rubbish's most horizontal edge: well defined even when it lies on its side."""
        axes = self.world.rotation(self.rubbish)  # columns: its axes
        edge = axes[:, np.argmin(np.abs(axes[2]))]
        return float(np.arctan2(edge[1], edge[0]))

    def _in_bin_frame(self, point: np.ndarray) -> np.ndarray:
        """``point`` relative to the bin: x, y along its walls, z above the table."""
        centre, yaw = self.world.position(self.bin), self.world.yaw(self.bin)
        dx, dy = point[:2] - centre[:2]
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([c * dx + s * dy, -s * dx + c * dy, point[2]])

    def _over_bin(self, point: np.ndarray, margin: float = 0.0) -> bool:
        """``point`` lies over the bin's opening, ``margin`` inside its walls."""
        local = self._in_bin_frame(point)
        return bool(np.all(np.abs(local[:2]) < BIN_INNER - margin))

    def _rubbish_in_bin(self) -> bool:
        pos = self._rubbish()
        return self._over_bin(pos) and pos[2] < BIN_HEIGHT

    def success(self) -> bool:
        return self._rubbish_in_bin() and not self.robot.is_grasping(self.rubbish)

    def stage_checks(self) -> list[bool]:
        ee, rubbish = self.robot.ee_position(), self._rubbish()
        near = np.linalg.norm(ee[:2] - rubbish[:2]) < 0.03 and ee[2] - rubbish[2] < 0.06
        grasped = self.robot.is_grasping(self.rubbish)
        observing = grasped and ee[2] >= OBSERVE_Z
        at_bin = grasped and self._over_bin(ee) and ee[2] > BIN_HEIGHT
        return [near, grasped, observing, at_bin, self.success()]

    def first_subgoal(self) -> np.ndarray:
        return self._rubbish() + [0, 0, GRASP_HOVER]

    def oracle(self) -> Command:
        robot = self.robot
        ee, rubbish = robot.ee_position(), self._rubbish()
        if robot.is_grasping(self.rubbish):
            return self._carry(ee, rubbish)
        if self._over_bin(rubbish):
            # In the bin or falling into it: keep the gripper open and back off upward.
            return self.move_to([ee[0], ee[1], CARRY_Z], 1.0)
        dyaw = grasp_yaw(robot.ee_yaw(), self._rubbish_yaw())
        return self.grasp_from_above(rubbish, 2 * min(RUBBISH_HALF[:2]), dyaw)

    def _carry(self, ee: np.ndarray, rubbish: np.ndarray) -> Command:
        """Holding the rubbish: straight up to observe, across above the bin, stop, let go."""
        bin_centre = self.world.position(self.bin)
        goal = np.array([*(bin_centre[:2] + ee[:2] - rubbish[:2]), CARRY_Z])
        over_drop = self._over_bin(rubbish, margin=BIN_INNER - DROP_XY)
        if (over_drop and self.settled()) or self._rubbish_in_bin():
            return Command.stay(1.0)
        if ee[2] < OBSERVE_Z and self.gripper_busy():  # the fingers still closing on it
            return Command.stay(-1.0)
        if ee[2] < OBSERVE_Z or not (over_drop or self.settled(goal - ee)):
            # Up to the observe height and stop there before heading for the bin.
            return self.move_to([ee[0], ee[1], CARRY_Z], -1.0)
        return self.move_to(goal, -1.0)
