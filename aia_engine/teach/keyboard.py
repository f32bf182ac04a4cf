"""The operator at the keyboard, as a teacher fed from a queue.

Terminals send key presses but no key releases, so a motion key *latches* its motion for a
short dead-man time (``deadman_s``); key repeat refreshes it, and once the key stops repeating
the motion lapses: the robot never keeps moving on a stale key. A good or bad mark latches the
same way, so holding the key marks every step it is held, as CEILing marks while its key is
down; a single press still marks the step it reaches, even one taken after the latch lapsed
(a paused session). The newer of the two marks wins. Other events (take over, release,
abort) are delivered once, in order, never dropped.

Rates are CEILing's: a held key moves the hand ``KEY_STEP_M`` per control step along its axis
(its keyboard's 0.9 times its environment's 0.01 m: 9 mm a step, 0.18 m/s at 20 Hz) and turns
it ``KEY_YAW_STEP_RAD`` a step (0.9 times 0.04 rad: 0.036 rad, about 2 degrees, a step).
The gripper key sets an open or closed command that holds until it is pressed again, as
CEILing's open and close keys do. This module stays light (no simulator) so that the terminal
app can take its rates from here.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from aia_engine.teach.events import Bad, Event, Good, Move

if TYPE_CHECKING:
    from aia_engine.tasks.env import TaskEnv

DEADMAN_S = 0.25  # longer than a typical key-repeat interval (~30-50 ms after the first ~250-500 ms)
KEY_STEP_M = 0.009  # m per control step per held axis (CEILing: key value 0.9 x 0.01 m)
KEY_YAW_STEP_RAD = 0.036  # rad per control step (CEILing: key value 0.9 x 0.04 rad)


class KeyboardTeacher:
    name = "keyboard"

    def __init__(self, deadman_s: float = DEADMAN_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.deadman_s = deadman_s
        self.clock = clock
        self.inbox: queue.SimpleQueue[Event] = queue.SimpleQueue()
        self.motion: Move | None = None
        self.motion_until = 0.0
        self.mark: Good | Bad | None = None
        self.mark_until = 0.0

    def push(self, event: Event) -> None:
        """Thread-safe: called by whatever reads the keys."""
        self.inbox.put(event)

    def reset(self, env: TaskEnv, seed: int) -> None:
        self.motion = None
        self.mark = None

    def events(self, env: TaskEnv, agent_action: np.ndarray, in_control: bool) -> list[Event]:
        now = self.clock()
        out: list[Event] = []
        pressed: Good | Bad | None = None
        while True:
            try:
                event = self.inbox.get_nowait()
            except queue.Empty:
                break
            if isinstance(event, Move):
                self.motion, self.motion_until = event, now + self.deadman_s
            elif isinstance(event, (Good, Bad)):
                self.mark, self.mark_until, pressed = event, now + self.deadman_s, event
            else:
                out.append(event)
        if self.motion is not None and now <= self.motion_until:
            out.append(self.motion)
        else:
            self.motion = None
        if pressed is not None or (self.mark is not None and now <= self.mark_until):
            out.append(self.mark)
        else:
            self.mark = None
        return out
