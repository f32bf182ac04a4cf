"""What a teacher can say during an episode: one vocabulary for the keyboard and the script.

Each control step the loop asks its teacher for events. ``TakeOver`` and ``Release`` switch who
is in control; ``Move`` is a Cartesian command (only meaningful in control); ``Good``/``Bad``
label the agent's current step; ``Abort`` ends the episode (it is still saved).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TakeOver:
    pass


@dataclass(frozen=True)
class Release:
    pass


@dataclass(frozen=True)
class Move:
    dpos: tuple[float, float, float]
    dyaw: float = 0.0
    gripper: float = 1.0  # >= 0 open, < 0 close


@dataclass(frozen=True)
class Good:
    pass


@dataclass(frozen=True)
class Bad:
    pass


@dataclass(frozen=True)
class Abort:
    pass


Event = TakeOver | Release | Move | Good | Bad | Abort


def move(dpos, dyaw: float = 0.0, gripper: float = 1.0) -> Move:
    return Move(tuple(float(x) for x in np.asarray(dpos, dtype=float)), float(dyaw), float(gripper))
