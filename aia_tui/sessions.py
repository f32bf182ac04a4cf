"""Sessions on disk as the review and start screens need them, read without the engine.

Reads ``session.json``, the journal and episode files directly (the session module of the
engine is not needed for reading). A damaged session never stops a listing: its summary
carries the problem instead.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aia_engine.data.episode import EpisodeFileError, load_episode
from aia_engine.data.journal import JournalError, read_journal
from aia_engine.data.labels import Feedback, Source
from aia_engine.data.safe_paths import NotRegularFileError, read_regular
from aia_engine.errors import AiaError

DESCRIPTION, JOURNAL = "session.json", "journal.jsonl"

# What a step of an episode was, for control timelines: who acted and what the teacher said.
AGENT, OPERATOR, IDLE, BAD, DEMO = "agent", "operator", "idle", "bad", "demo"
CONTROL_KINDS = (AGENT, OPERATOR, IDLE, BAD, DEMO)


def control_kind(source: int, feedback: int) -> str:
    if feedback == Feedback.BAD:
        return BAD
    if source == Source.TEACHER:
        return IDLE if feedback == Feedback.IDLE else OPERATOR
    return DEMO if source == Source.DEMO else AGENT


class SessionReadError(AiaError):
    pass


@dataclass(frozen=True)
class SessionSummary:
    """One row of the sessions list."""

    path: Path
    created: str = ""
    task: str = ""
    method: str = ""
    teacher: str = ""
    rounds: int = 0
    rounds_done: int = 0
    best_success: float | None = None
    finished: bool = False
    problem: str | None = None

    @property
    def name(self) -> str:
        return self.path.name


@dataclass(frozen=True)
class RoundSummary:
    round: int
    success_rate: float
    interval95: tuple[float, float]
    stage_rates: tuple[float, ...]
    mean_length: float
    alpha: float | None = None
    train_loss: float | None = None
    counts: dict = field(default_factory=dict)


@dataclass(frozen=True)
class EpisodeSummary:
    round: int  # 0 for the initial demonstrations
    index: int
    file: Path
    success: bool
    length: int
    interventions: int = 0
    n_pos: int = 0
    n_neg: int = 0
    n_cor: int = 0

    @property
    def label(self) -> str:
        return f"demo {self.index}" if self.round == 0 else f"r{self.round} e{self.index}"


@dataclass(frozen=True)
class SessionDetail:
    summary: SessionSummary
    spec: dict
    stage_names: tuple[str, ...]
    rounds: tuple[RoundSummary, ...]
    episodes: tuple[EpisodeSummary, ...]


def _description(path: Path) -> dict:
    try:
        description = json.loads(read_regular(path / DESCRIPTION))
    except FileNotFoundError:
        raise SessionReadError(f"not a session (no {DESCRIPTION})") from None
    except NotRegularFileError as exc:
        raise SessionReadError(f"{DESCRIPTION} is {exc.kind}, not a regular file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SessionReadError(f"{DESCRIPTION} is damaged ({type(exc).__name__})") from None
    if not isinstance(description, dict) or not isinstance(description.get("spec"), dict):
        raise SessionReadError(f"{DESCRIPTION} has no session spec")
    return description


def _events(path: Path) -> list[dict]:
    try:
        return read_journal(path / JOURNAL).events
    except JournalError as exc:
        raise SessionReadError(str(exc).replace(f"{path / JOURNAL}: ", f"{JOURNAL}: ")) from None
    except OSError as exc:
        raise SessionReadError(f"{JOURNAL} cannot be read ({exc.strerror})") from None


def summarise(path: Path) -> SessionSummary:
    """The sessions-list row of ``path``; never raises (a damaged session names its problem)."""
    path = Path(path)
    try:
        description = _description(path)
        spec, events = description["spec"], _events(path)
        evaluated = {e.get("round"): e for e in events if e.get("event") == "evaluated"}
        rates = [e["success_rate"] for e in evaluated.values() if isinstance(e.get("success_rate"), (int, float))]
        return SessionSummary(
            path=path,
            created=str(description.get("created", "")),
            task=str(spec.get("task", "?")),
            method=str(spec.get("method", "?")),
            teacher=str(spec.get("teacher", "?")),
            rounds=int(spec.get("rounds", 0)),
            rounds_done=sum(1 for r in evaluated if isinstance(r, int) and r > 0),
            best_success=max(rates) if rates else None,
            finished=any(e.get("event") == "finished" for e in events),
        )
    except SessionReadError as exc:
        return SessionSummary(path=path, problem=str(exc))
    except (TypeError, ValueError, KeyError) as exc:
        return SessionSummary(path=path, problem=f"unexpected content ({exc})")


def list_sessions(root: Path) -> list[SessionSummary]:
    """Every directory under ``root`` that looks like a session, newest first."""
    root = Path(root)
    if not root.is_dir():
        return []
    candidates = [p for p in root.iterdir() if p.is_dir() and ((p / DESCRIPTION).exists() or (p / JOURNAL).exists())]
    return sorted((summarise(p) for p in candidates), key=lambda s: (s.created, s.name), reverse=True)


def _stage_names(path: Path, events: list[dict], episodes: list[EpisodeSummary]) -> tuple[str, ...]:
    for e in events:
        if e.get("event") == "evaluated" and e.get("file"):
            try:
                names = json.loads(read_regular(path / e["file"])).get("stage_names")
            except (OSError, ValueError, AttributeError):
                continue
            if isinstance(names, list):
                return tuple(str(n) for n in names)
    for episode in episodes:
        try:
            return load_episode(episode.file, frames=False).stage_names
        except EpisodeFileError:
            continue
    return ()


def read_session(path: Path) -> SessionDetail:
    """Rounds and episodes of a session; raises ``SessionReadError`` if it cannot be read."""
    path = Path(path)
    summary = summarise(path)
    if summary.problem:
        raise SessionReadError(f"{path.name}: {summary.problem}")
    spec = _description(path)["spec"]
    events = _events(path)
    trained = {e.get("round"): e for e in events if e.get("event") == "trained"}
    rounds, episodes = [], []
    try:
        for e in events:
            kind = e.get("event")
            if kind == "evaluated":
                r = int(e["round"])
                t = trained.get(r, {})
                rounds.append(RoundSummary(
                    round=r, success_rate=float(e["success_rate"]), interval95=tuple(e.get("interval95", (0, 0))),
                    stage_rates=tuple(float(x) for x in e.get("stage_rates", ())), mean_length=float(e.get("mean_length", 0)),
                    alpha=t.get("alpha"), train_loss=t.get("train_loss"), counts=t.get("counts", {}),
                ))
            elif kind == "demo_saved":
                episodes.append(EpisodeSummary(0, int(e["index"]), path / e["file"], True, int(e.get("length", 0))))
            elif kind == "episode_saved":
                episodes.append(EpisodeSummary(
                    int(e["round"]), int(e["index"]), path / e["file"], bool(e["success"]), int(e["length"]),
                    int(e.get("interventions", 0)), int(e.get("n_pos", 0)), int(e.get("n_neg", 0)), int(e.get("n_cor", 0)),
                ))
    except (KeyError, TypeError, ValueError) as exc:
        raise SessionReadError(f"{path.name}: a journal event lacks a field ({exc})") from None
    rounds.sort(key=lambda r: r.round)
    episodes.sort(key=lambda e: (e.round, e.index))
    return SessionDetail(summary, spec, _stage_names(path, events, episodes), tuple(rounds), tuple(episodes))


def episode_controls(path: Path) -> list[str]:
    """The control kind of every step of an episode file (for its timeline)."""
    episode = load_episode(path, frames=False)
    return [control_kind(s, f) for s, f in zip(episode.source.tolist(), episode.feedback.tolist())]


@dataclass(frozen=True)
class Playback:
    """An episode's frames and per-step labels for frame-by-frame review."""

    frames: np.ndarray
    scene_frames: np.ndarray | None
    controls: tuple[str, ...]
    stages: np.ndarray
    stage_names: tuple[str, ...]
    success: bool

    @property
    def length(self) -> int:
        return int(self.frames.shape[0])


def load_playback(path: Path) -> Playback:
    episode = load_episode(path)
    controls = tuple(control_kind(s, f) for s, f in zip(episode.source.tolist(), episode.feedback.tolist()))
    return Playback(episode.frames, episode.scene_frames, controls, episode.stages, episode.stage_names, episode.success)
