"""A scripted, human-like teacher built on the task's oracle (docs/architecture.md, Teaching).

A person does not correct the instant a robot goes wrong. This teacher:

1. **notices** an error only after the agent's proposed action has disagreed with the oracle's
   for ``notice_s`` (a step of disagreement is missed with probability ``miss_probability``);
2. **reacts** ``reaction_s`` later by taking over;
3. is in a **transition** for its first ``transition_s`` in control: its command blends from
   the motion the robot was making toward the oracle's, with Cartesian noise
   (``command_noise``, relative to the oracle's step) — these are the steps that delay
   compensation exists to drop;
4. **releases** once it has held control ``min_hold_s`` and the agent's proposals have agreed
   with the oracle for ``agree_s`` in a row, or after ``max_hold_s``;
5. marks the agent's steps **bad** from the moment it noticed the error until it takes over
   (when ``label_bad``), so its labels lag exactly as its reactions do.

Times are a person's, in seconds; the teacher counts them in control steps at the simulator's
control rate (20 Hz: 0.05 s a step, so a 0.3 s reaction is 6 steps and the paper's 10-step
delay truncation is 0.5 s of correction). Once past its transition it commands exactly the
oracle's step (plus its noise), so it corrects at the oracle's speed.

Disagreement: the joint-space distance between the agent's and the oracle's joint deltas
exceeds ``disagree_threshold`` times the oracle's step (plus a small floor), or the gripper
commands differ. The teacher's own state (streaks, timers) is its memory of the episode; the
oracle it consults stays stateless.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from aia_engine.data.session import KEYBOARD_TEACHER, SessionSpec
from aia_engine.errors import AiaError
from aia_engine.sim.world import CONTROL_HZ
from aia_engine.tasks.env import TaskEnv
from aia_engine.teach.events import Bad, Event, Release, TakeOver, move
from aia_engine.teach.methods import method

FLOOR = 0.01  # rad: below this a difference in joint deltas is noise, not an error
STEP_S = 1.0 / CONTROL_HZ  # seconds per control step
TIMES = ("notice", "reaction", "transition", "agree", "min_hold", "max_hold")


def seconds_to_steps(seconds: float) -> int:
    """Control steps in ``seconds`` at the control rate, to the nearest step."""
    return round(seconds * CONTROL_HZ)


@dataclass(frozen=True)
class TeacherProfile:
    name: str
    description: str
    notice_s: float  # disagreement lasting this long is noticed
    reaction_s: float  # from noticing to taking over
    transition_s: float  # blending from the robot's motion to the right one
    command_noise: float  # Cartesian noise, relative to the oracle's step
    agree_s: float  # the agent agrees this long: release
    min_hold_s: float
    max_hold_s: float
    miss_probability: float
    disagree_threshold: float = 0.5
    label_bad: bool = True

    def __post_init__(self) -> None:
        for time in TIMES:
            seconds = getattr(self, f"{time}_s")
            if not math.isfinite(seconds) or seconds_to_steps(seconds) < 1:
                raise ValueError(
                    f"teacher profile {self.name!r}: {time}_s must be at least one control step "
                    f"({STEP_S:g} s), got {seconds!r}"
                )
        if self.min_hold_s > self.max_hold_s:
            raise ValueError(f"teacher profile {self.name!r}: min_hold_s exceeds max_hold_s")

    @property
    def notice_steps(self) -> int:
        return seconds_to_steps(self.notice_s)

    @property
    def reaction_steps(self) -> int:
        return seconds_to_steps(self.reaction_s)

    @property
    def transition_steps(self) -> int:
        return seconds_to_steps(self.transition_s)

    @property
    def agree_steps(self) -> int:
        return seconds_to_steps(self.agree_s)

    @property
    def min_hold_steps(self) -> int:
        return seconds_to_steps(self.min_hold_s)

    @property
    def max_hold_steps(self) -> int:
        return seconds_to_steps(self.max_hold_s)

    def as_dict(self) -> dict:
        """The settings in seconds, the control rate, and the steps the teacher counts."""
        steps = {f"{time}_steps": getattr(self, f"{time}_steps") for time in TIMES}
        return {**asdict(self), "control_hz": CONTROL_HZ, **steps}


PROFILES = {
    p.name: p
    for p in (
        TeacherProfile(
            "expert", "quick to notice (0.1 s) and react (0.15 s), precise, holds until the "
            "robot is clearly back on track",
            notice_s=0.1, reaction_s=0.15, transition_s=0.15, command_noise=0.05,
            agree_s=0.2, min_hold_s=0.4, max_hold_s=3.0, miss_probability=0.0,
        ),
        TeacherProfile(
            "typical", "notices after 0.15 s, reacts in 0.3 s, some slack in the first "
            "corrective steps",
            notice_s=0.15, reaction_s=0.3, transition_s=0.3, command_noise=0.15,
            agree_s=0.15, min_hold_s=0.3, max_hold_s=2.0, miss_probability=0.1,
        ),
        TeacherProfile(
            "novice", "slow to notice (0.25 s) and react (0.5 s), noisy commands, lets go "
            "early",
            notice_s=0.25, reaction_s=0.5, transition_s=0.5, command_noise=0.3,
            agree_s=0.1, min_hold_s=0.2, max_hold_s=1.25, miss_probability=0.3,
        ),
    )
}


class UnknownProfileError(KeyError):
    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.name = name

    def __str__(self) -> str:
        return f"unknown teacher profile {self.name!r}; valid profiles: {', '.join(PROFILES)}"


def profile(name: str) -> TeacherProfile:
    try:
        return PROFILES[name]
    except KeyError:
        raise UnknownProfileError(name) from None


def disagrees(agent: np.ndarray, oracle: np.ndarray, threshold: float) -> bool:
    if (agent[7] >= 0) != (oracle[7] >= 0):
        return True
    gap = float(np.linalg.norm(agent[:7] - oracle[:7]))
    return gap > FLOOR + threshold * float(np.linalg.norm(oracle[:7]))


class SimulatedHuman:
    """A seeded human-like teacher; ``corrects=False`` gives evaluative feedback only;
    ``demonstrates=True`` (the proactive protocol, in control from the first step) keeps
    control to the episode's end instead of releasing it as a correction does, and its noise
    ends with its transition: a person driving the whole motion slows and stops with it, and
    noise without end keeps the hand from ever settling where the task needs it still."""

    def __init__(self, profile: TeacherProfile, corrects: bool = True, demonstrates: bool = False) -> None:
        self.profile = profile
        self.corrects = corrects
        self.demonstrates = demonstrates
        self.name = f"simulated-{profile.name}"

    def reset(self, env: TaskEnv, seed: int) -> None:
        self.rng = np.random.default_rng([seed, 7])
        self.streak = 0  # consecutive disagreeing steps seen
        self.noticed_at: int | None = None
        self.held = 0  # steps in control
        self.agreeing = 0
        self.t = 0
        self.last_ee = env.robot.ee_position()

    def events(self, env: TaskEnv, agent_action: np.ndarray, in_control: bool) -> list[Event]:
        p = self.profile
        oracle_action = env.oracle_action()
        wrong = disagrees(agent_action, oracle_action, p.disagree_threshold)
        ee = env.robot.ee_position()
        recent_motion, self.last_ee = ee - self.last_ee, ee
        self.t += 1
        if in_control:
            return self._correct(env, wrong, recent_motion)
        if wrong and self.rng.random() >= p.miss_probability:
            self.streak += 1
        elif not wrong:
            self.streak = 0
            self.noticed_at = None
        if self.noticed_at is None and self.streak >= p.notice_steps:
            self.noticed_at = self.t
        if self.noticed_at is None:
            return []
        out: list[Event] = [Bad()] if p.label_bad else []
        if self.corrects and self.t - self.noticed_at >= p.reaction_steps:
            self.held = 0
            self.agreeing = 0
            out = [TakeOver(), *self._correct(env, True, recent_motion)]
        return out

    def _correct(self, env: TaskEnv, agent_wrong: bool, recent_motion: np.ndarray) -> list[Event]:
        p = self.profile
        self.held += 1
        self.agreeing = 0 if agent_wrong else self.agreeing + 1
        if not self.demonstrates and self.held > p.min_hold_steps and (
                self.agreeing >= p.agree_steps or self.held > p.max_hold_steps):
            self.streak, self.noticed_at = 0, None
            return [Release()]
        command = env.task.oracle()
        blend = min(1.0, self.held / max(1, p.transition_steps))
        dpos = blend * np.asarray(command.dpos) + (1.0 - blend) * recent_motion
        if not self.demonstrates or self.held <= p.transition_steps:
            scale = float(np.linalg.norm(command.dpos)) + 1e-3
            dpos = dpos + self.rng.normal(0.0, p.command_noise * scale, 3)
        dyaw = blend * command.dyaw
        return [move(dpos, dyaw, command.gripper)]


class KeyboardSessionError(AiaError):
    """A session taught at the keyboard, asked to run without its operator."""


def teacher_for(spec: SessionSpec, keyboard=None):
    """The teacher of the session ``spec`` describes: ``keyboard`` (the operator, fed from the
    app) when its teacher is the keyboard, else the scripted profile it names (for an
    evaluative method one that only marks). The one place the choice is made."""
    if spec.teacher == KEYBOARD_TEACHER:
        if keyboard is None:
            raise KeyboardSessionError(
                "this session is taught at the keyboard; continue it in the app: `aia teach`, then Resume")
        return keyboard
    protocol = method(spec.method).protocol
    return SimulatedHuman(profile(spec.teacher), corrects=protocol != "evaluative", demonstrates=protocol == "proactive")
