"""The per-episode table of a session's exports: one row per demonstration and teaching episode
(drawn by aia_engine.render.session).

Rows come from the journal (take-overs, correction steps, marks, success, length) and, for the
steps the teacher held control without commanding (idle), from the episode file's labels. A
demonstration is the oracle's, recorded until it succeeded, so it is a success with every step
a demonstration step; its file is not read. An unreadable teaching episode leaves its idle and
teacher steps empty (None); the summary's warnings already name the file.

Columns (CSV, in order):

    round              0 = the demonstrations; 1..N the teaching rounds
    episode            index within the round
    kind               demonstration | teaching
    control            demonstration | agent (the agent acted throughout) | agent + teacher
    agent_steps        steps the agent acted (N_pos + N_neg)
    teacher_steps      steps the teacher held control (correction + idle)
    takeovers          times the teacher took control
    correction_steps   N_cor: steps the teacher commanded
    marked_good        N_pos: agent steps left good
    marked_bad         N_neg: agent steps marked bad
    idle_steps         teacher in control without commanding
    success            whether the episode reached the task's goal
    length             steps
    file               the episode file, relative to the session
"""

from __future__ import annotations

import numpy as np

from aia_engine.data.episode import EpisodeFileError, load_episode
from aia_engine.data.labels import Feedback
from aia_engine.data.session import Session, SessionState, demo_file, episode_file

EPISODE_COLUMNS = (
    "round",
    "episode",
    "kind",
    "control",
    "agent_steps",
    "teacher_steps",
    "takeovers",
    "correction_steps",
    "marked_good",
    "marked_bad",
    "idle_steps",
    "success",
    "length",
    "file",
)


def episode_rows(session: Session, state: SessionState) -> list[dict]:
    """The table's rows, demonstrations first, then each round's episodes in order."""
    rows = [demonstration_row(i, event) for i, event in sorted(state.demos.items())]
    for (round_, index), event in sorted(state.episodes.items()):
        rows.append(teaching_row(round_, index, event, _idle_or_none(session, round_, index)))
    return rows


def demonstration_row(index: int, event: dict) -> dict:
    length = event["length"]
    return {
        "round": 0,
        "episode": index,
        "kind": "demonstration",
        "control": "demonstration",
        "agent_steps": 0,
        "teacher_steps": 0,
        "takeovers": 0,
        "correction_steps": 0,
        "marked_good": 0,
        "marked_bad": 0,
        "idle_steps": 0,
        "success": True,
        "length": length,
        "file": demo_file(index),
    }


def teaching_row(round_: int, index: int, event: dict, idle: int | None) -> dict:
    """A teaching episode's row; ``idle`` None when its file could not be read."""
    return {
        "round": round_,
        "episode": index,
        "kind": "teaching",
        "control": "agent + teacher" if event["interventions"] else "agent",
        "agent_steps": event["n_pos"] + event["n_neg"],
        "teacher_steps": None if idle is None else event["n_cor"] + idle,
        "takeovers": event["interventions"],
        "correction_steps": event["n_cor"],
        "marked_good": event["n_pos"],
        "marked_bad": event["n_neg"],
        "idle_steps": idle,
        "success": event["success"],
        "length": event["length"],
        "file": episode_file(round_, index),
    }


def idle_steps(session: Session, round_: int, index: int) -> int:
    """Steps the teacher held control without commanding: only the episode file knows them.
    Raises EpisodeFileError when the file cannot be read."""
    feedback = load_episode(session.episode_path(round_, index), frames=False).feedback
    return int(np.count_nonzero(feedback == Feedback.IDLE))


def _idle_or_none(session: Session, round_: int, index: int) -> int | None:
    try:
        return idle_steps(session, round_, index)
    except EpisodeFileError:
        return None
