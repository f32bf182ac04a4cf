"""The keyboard teacher's latches, on a hand-driven clock: a held key (a press, then key
repeats) keeps its motion or mark for the dead-man time after the last repeat, and no longer."""

from __future__ import annotations

from aia_engine.teach.events import Abort, Bad, Good, Move, TakeOver
from aia_engine.teach.keyboard import KeyboardTeacher


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def teacher() -> tuple[KeyboardTeacher, Clock]:
    clock = Clock()
    return KeyboardTeacher(deadman_s=0.25, clock=clock), clock


def test_a_held_bad_key_marks_every_step_it_is_held_and_lapses_after_the_deadman_time():
    keyboard, clock = teacher()
    marked = []
    for t in range(12):  # steps every 1/16 s; the key repeats every 1/8 s, last at t=4 (0.25 s)
        if t in (0, 2, 4):
            keyboard.push(Bad())
        marked.append(keyboard.events(None, None, False))
        clock.now += 0.0625
    # the latch holds 0.25 s past the last repeat: steps t=4..8 (0.25..0.5 s) are still marked
    assert marked == [[Bad()]] * 9 + [[]] * 3


def test_one_press_marks_its_step_even_after_a_pause_longer_than_the_latch():
    keyboard, clock = teacher()
    keyboard.push(Good())
    clock.now += 5.0  # paused: no step ran for 5 s
    assert keyboard.events(None, None, False) == [Good()]
    clock.now += 0.3
    assert keyboard.events(None, None, False) == []


def test_the_newer_mark_wins_and_other_events_come_once_in_order():
    keyboard, clock = teacher()
    keyboard.push(Bad())
    keyboard.push(TakeOver())
    keyboard.push(Good())
    keyboard.push(Abort())
    assert keyboard.events(None, None, False) == [TakeOver(), Abort(), Good()]
    clock.now += 0.05
    assert keyboard.events(None, None, False) == [Good()]


def test_motion_and_mark_latch_side_by_side_and_a_reset_drops_both():
    keyboard, clock = teacher()
    keyboard.push(Move((0.009, 0.0, 0.0)))
    keyboard.push(Bad())
    assert keyboard.events(None, None, False) == [Move((0.009, 0.0, 0.0)), Bad()]
    keyboard.reset(None, 0)
    clock.now += 0.05
    assert keyboard.events(None, None, False) == []
