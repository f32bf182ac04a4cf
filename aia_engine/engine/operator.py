"""The keyboard teacher as the engine runs it: the operator's commands, from the app, as the
events of aia_engine.teach.keyboard."""

from __future__ import annotations

from dataclasses import dataclass

from aia_engine.data.labels import Feedback
from aia_engine.data.session import KEYBOARD_TEACHER as KEYBOARD
from aia_engine.protocol import (
    AbortCommand,
    BadCommand,
    GoodCommand,
    Message,
    MoveCommand,
    ReleaseCommand,
    TakeOverCommand,
)
from aia_engine.teach.events import Abort, Bad, Good, Move, Release, TakeOver
from aia_engine.teach.keyboard import KeyboardTeacher

SIMPLE_COMMANDS = {
    TakeOverCommand: TakeOver, ReleaseCommand: Release, GoodCommand: Good, BadCommand: Bad,
    AbortCommand: Abort,
}


@dataclass(frozen=True)
class NumberedMove(Move):
    """A move with the app's sequence number, echoed in the status of the step that applied it."""

    seq: int = 0


class KeyboardOperator:
    """The keyboard teacher, fed from the app's commands.

    Moves are numbered so a status can say which one its step applied (the app measures key to
    motion latency with it). Commands left over from before an episode are dropped at its start
    (a take-over pressed during retraining does not carry into the next episode), and an abort
    on the first step waits for the second: an episode needs at least one step to be saved.
    """

    name = KEYBOARD

    def __init__(self) -> None:
        self.keyboard = KeyboardTeacher()
        self.steps = 0
        self.move_in_step: int | None = None

    def push_command(self, command: Message) -> None:
        """Thread-safe: called by the engine's command reader."""
        if isinstance(command, MoveCommand):
            self.keyboard.push(NumberedMove(command.dpos, command.dyaw, command.gripper, command.seq))
        else:
            self.keyboard.push(SIMPLE_COMMANDS[type(command)]())

    def reset(self, env, seed: int) -> None:
        while not self.keyboard.inbox.empty():
            self.keyboard.inbox.get_nowait()
        self.keyboard.reset(env, seed)
        self.steps = 0

    def events(self, env, agent_action, in_control: bool) -> list:
        events = self.keyboard.events(env, agent_action, in_control)
        if self.steps == 0 and any(isinstance(e, Abort) for e in events):
            events = [e for e in events if not isinstance(e, Abort)]
            self.keyboard.push(Abort())
        self.steps += 1
        self.move_in_step = next((e.seq for e in events if isinstance(e, NumberedMove)), None)
        return events

    def applied_move(self, record) -> int | None:
        """The number of the move the step of ``record`` applied, if it applied one."""
        return self.move_in_step if record.feedback == Feedback.CORRECTION else None
