"""One teaching episode: the agent acts, the teacher may take over, every step is labelled.

The agent's policy runs on every observation, also while the teacher is in control, so its
recurrent state stays current and the teacher can judge what it *would* do. Labels per step:

- agent in control: source AGENT, feedback GOOD, or BAD when the teacher marked the step;
- teacher in control and commanding: source TEACHER, feedback CORRECTION;
- teacher in control, no command: source TEACHER, feedback IDLE (the arm holds still; not
  training data).

A good or bad mark labels the agent's step only: given while the teacher is in control it
labels nothing, and the step's record says so (``refused_mark``) so the operator can be told.

Protocols: ``reactive`` (the agent acts until the teacher takes over), ``proactive`` (the teacher
is in control for the whole episode: a full demonstration on the agent's start state),
``evaluative`` (the teacher only labels; take-overs are ignored).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from aia_engine.data.episode import Episode
from aia_engine.data.labels import Feedback, Source
from aia_engine.tasks.env import StepResult, TaskEnv
from aia_engine.teach.events import Abort, Bad, Good, Move, Release, TakeOver
from aia_engine.teach.recorder import EpisodeRecorder
from aia_engine.teach.teacher import Teacher

PROTOCOLS = ("reactive", "proactive", "evaluative")


@dataclass
class StepRecord:
    """What the loop reports after each step (for a live view)."""

    step: int
    source: int
    feedback: int
    result: StepResult
    interventions: int
    refused_mark: str | None = None  # "good"/"bad": a mark given while the teacher was in control


def run_teaching_episode(
    env: TaskEnv,
    actor,
    teacher: Teacher,
    seed: int,
    protocol: str = "reactive",
    scene_frames: bool = False,
    on_step: Callable[[StepRecord], None] | None = None,
) -> Episode:
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; valid: {', '.join(PROTOCOLS)}")
    obs = env.reset(seed)
    actor.reset()
    teacher.reset(env, seed)
    in_control = protocol == "proactive"
    recorder = EpisodeRecorder(env, seed, scene_frames)
    interventions = 0
    aborted = False
    for t in range(env.max_steps):
        agent_action = actor.act(obs)
        command, marked = None, None
        for event in teacher.events(env, agent_action, in_control):
            if isinstance(event, TakeOver) and protocol == "reactive" and not in_control:
                in_control = True
                interventions += 1
            elif isinstance(event, Release) and protocol == "reactive":
                in_control = False
            elif isinstance(event, Move):
                command = event
            elif isinstance(event, (Good, Bad)):
                marked = event
            elif isinstance(event, Abort):
                aborted = True
        if aborted:
            break
        if in_control and command is not None:
            action = env.command_action(command.dpos, command.dyaw, command.gripper)
            source, label = Source.TEACHER, Feedback.CORRECTION
        elif in_control:
            action = env.hold_still_action()
            source, label = Source.TEACHER, Feedback.IDLE
        else:
            action = agent_action
            source, label = Source.AGENT, Feedback.BAD if isinstance(marked, Bad) else Feedback.GOOD
        result = env.step(action)
        recorder.add(obs, result, source, label)
        if on_step:
            refused = type(marked).__name__.lower() if in_control and marked is not None else None
            on_step(StepRecord(t, int(source), int(label), result, interventions, refused))
        obs = result.observation
        if result.done:
            break
    if not len(recorder):
        raise EmptyEpisodeError("the episode was aborted before its first step")
    return recorder.episode(
        {"teacher": teacher.name, "protocol": protocol, "interventions": interventions, "aborted": aborted}
    )


class EmptyEpisodeError(ValueError):
    pass
