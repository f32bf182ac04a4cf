"""Sessions on disk as the review and start screens need them, read without the engine.

Reads ``session.json``, the journal, episode files and checkpoint headers directly (the session
module of the engine is not needed for reading, only its layout). A damaged session never stops
a listing: its summary carries the problem instead.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aia_engine import limits
from aia_engine.data.episode import Episode, EpisodeFileError, load_episode
from aia_engine.data.journal import JournalError, read_journal
from aia_engine.data.labels import Feedback, Source
from aia_engine.data.safe_paths import (
    LinkRefusedError, NotRegularFileError, open_regular_file, read_regular, real_directories,
)
from aia_engine.data.session import MAX_KEPT_EVAL_EPISODES, checkpoint_file, kept_eval_file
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
class KeptEvaluation:
    """An evaluation episode a round kept for review (``evals/round_NN/episode_NNNNN.npz``)."""

    round: int
    index: int  # the episode's place in its round's evaluation
    file: Path

    @property
    def label(self) -> str:
        return f"{'pre' if self.round == 0 else f'r{self.round}'} eval {self.index}"


@dataclass(frozen=True)
class SessionDetail:
    summary: SessionSummary
    spec: dict
    stage_names: tuple[str, ...]
    rounds: tuple[RoundSummary, ...]
    episodes: tuple[EpisodeSummary, ...]
    kept: tuple[KeptEvaluation, ...] = ()

    def teaching_episodes(self, round_: int) -> tuple[EpisodeSummary, ...]:
        """The episodes a round's evaluation is compared with: its teaching episodes (the
        demonstrations for round 0, whose policy learned from them alone)."""
        return tuple(e for e in self.episodes if e.round == round_)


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
    rounds, episodes, kept = [], [], []
    try:
        for e in events:
            kind = e.get("event")
            if kind == "evaluated":
                r = int(e["round"])
                kept += _kept_evaluations(path, r, e.get("kept_episodes"))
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
    kept = sorted({(k.round, k.index): k for k in kept}.values(), key=lambda k: (k.round, k.index))
    return SessionDetail(summary, spec, _stage_names(path, events, episodes), tuple(rounds), tuple(episodes),
                         tuple(kept))


def _kept_evaluations(path: Path, round_: int, count: object) -> list[KeptEvaluation]:
    """The episodes an ``evaluated`` event says its round kept, where the layout puts them (the
    journal names no file: the event's count, within ``MAX_KEPT_EVAL_EPISODES``, is all it gives)."""
    if isinstance(count, bool) or not isinstance(count, int) or round_ < 0:
        return []
    return [KeptEvaluation(round_, i, path / kept_eval_file(round_, i))
            for i in range(min(max(count, 0), MAX_KEPT_EVAL_EPISODES))]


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
    steps: tuple[int, ...] | None = None  # the control step of each frame, where not every step was kept
    episode_length: int | None = None  # the steps of the episode, where not every step was kept

    @property
    def length(self) -> int:
        return int(self.frames.shape[0])

    def step_number(self, position: int) -> int:
        """The control step (from 1) frame ``position`` shows."""
        return (self.steps[position] if self.steps else position) + 1

    @property
    def total_steps(self) -> int:
        return self.episode_length or self.length


def load_playback(path: Path) -> Playback:
    episode = load_episode(path)
    controls = tuple(control_kind(s, f) for s, f in zip(episode.source.tolist(), episode.feedback.tolist()))
    return Playback(episode.frames, episode.scene_frames, controls, episode.stages, episode.stage_names, episode.success)


# -- evaluation episodes kept for review ------------------------------------------------------------


def kept_steps(length: int, every: int) -> list[int]:
    """The control steps a kept evaluation episode of ``length`` steps holds: every ``every``-th
    from the first, and the last."""
    steps = list(range(0, length, every))
    return steps if steps[-1] == length - 1 else [*steps, length - 1]


@dataclass(frozen=True)
class KeptHeader:
    """What a kept evaluation episode's header says (its list row)."""

    seed: int
    success: bool
    length: int  # control steps of the episode
    every: int
    frames: int  # steps kept


def _kept_episode(kept: KeptEvaluation, frames: bool) -> tuple[Episode, KeptHeader]:
    """Read a kept evaluation episode, refusing one that is not where the layout puts it (a link
    among its directories), is not a regular episode file within the reader's bounds, or whose
    header does not describe the steps it holds."""
    try:
        real_directories(kept.file.parents[2], kept.file.parent)
    except LinkRefusedError as exc:
        raise EpisodeFileError(kept.file, f"{exc.path.name}/ is {exc.kind}, not a directory of the session: "
                               "the studio reads no evaluation episode through it") from None
    episode = load_episode(kept.file, frames=frames)
    evaluation = episode.info.get("evaluation") if isinstance(episode.info, dict) else None
    if not isinstance(evaluation, dict):
        raise EpisodeFileError(kept.file, "not a kept evaluation episode (its header has no 'evaluation' entry)")
    length, every, index = (evaluation.get(k) for k in ("length", "every", "index"))
    whole = all(isinstance(v, int) and not isinstance(v, bool) for v in (length, every, index))
    if not whole or not 1 <= length <= limits.MAX_EPISODE_STEPS or not 1 <= every <= limits.MAX_EPISODE_STEPS:
        raise EpisodeFileError(kept.file, f"its header's evaluation entry is not valid ({_brief(evaluation)}): "
                               f"length and every must be whole numbers from 1 to {limits.MAX_EPISODE_STEPS}")
    if index != kept.index or episode.info.get("round") != kept.round:
        raise EpisodeFileError(kept.file, f"its header says round {episode.info.get('round')!r} episode {index}, "
                               f"but it is kept as round {kept.round} episode {kept.index}")
    steps = kept_steps(length, every)
    if len(steps) != episode.length:
        raise EpisodeFileError(kept.file, f"its header says {length} steps kept every {every} ({len(steps)} "
                               f"frames), but it holds {episode.length}")
    return episode, KeptHeader(int(episode.seed), bool(episode.success), length, every, episode.length)


def _brief(value: object, limit: int = 60) -> str:
    """A JSON value as a message quotes it, cut short if long."""
    text = json.dumps(value, default=str)
    return text if len(text) <= limit else text[:limit] + "…"


def kept_header(kept: KeptEvaluation) -> KeptHeader:
    """A kept evaluation episode's row (its frames not read); ``EpisodeFileError`` if it is refused."""
    return _kept_episode(kept, frames=False)[1]


def load_kept_playback(kept: KeptEvaluation) -> Playback:
    episode, header = _kept_episode(kept, frames=True)
    controls = tuple(control_kind(s, f) for s, f in zip(episode.source.tolist(), episode.feedback.tolist()))
    return Playback(episode.frames, episode.scene_frames, controls, episode.stages, episode.stage_names,
                    episode.success, tuple(kept_steps(header.length, header.every)), header.length)


# -- training loss per epoch, from the checkpoints' headers ------------------------------------------

CHECKPOINT_METADATA = "aia_checkpoint"  # aia_engine.policy.checkpoint.METADATA_KEY (that module imports torch)


@dataclass(frozen=True)
class LossCurve:
    """A round's training loss per epoch (None for an epoch whose loss was not a finite number)."""

    round: int
    train_loss: tuple[float | None, ...]

    @property
    def last(self) -> float | None:
        return next((v for v in reversed(self.train_loss) if v is not None), None)


def loss_curves(path: Path, rounds: list[int]) -> tuple[tuple[LossCurve, ...], dict[int, str]]:
    """Each round's loss per epoch, read from its checkpoint's header alone (no tensor is read);
    and, by round, why a checkpoint gave none."""
    curves, problems = [], {}
    for round_ in rounds:
        try:
            losses = _checkpoint_losses(Path(path) / checkpoint_file(round_))
        except CheckpointHeaderError as exc:
            problems[round_] = str(exc)
            continue
        if losses:
            curves.append(LossCurve(round_, losses))
    return tuple(curves), problems


class CheckpointHeaderError(AiaError):
    pass


def _checkpoint_losses(file: Path) -> tuple[float | None, ...]:
    try:
        with open_regular_file(file) as f:
            raw = f.read(8)
            if len(raw) < 8:
                raise CheckpointHeaderError(f"{file.name} is too short to be a checkpoint")
            size = struct.unpack("<Q", raw)[0]
            if size > limits.MAX_CHECKPOINT_HEADER_BYTES:
                raise CheckpointHeaderError(f"{file.name} declares a {size}-byte header; a checkpoint's is at most "
                                            f"{limits.MAX_CHECKPOINT_HEADER_BYTES}")
            header = json.loads(f.read(size))
        info = json.loads(header["__metadata__"][CHECKPOINT_METADATA])["info"]
        values = info["report"]["train_loss"]
    except FileNotFoundError:
        raise CheckpointHeaderError(f"{file.name} is missing") from None
    except NotRegularFileError as exc:
        raise CheckpointHeaderError(f"{file.name} is {exc.kind}, not a regular file") from None
    except OSError as exc:
        raise CheckpointHeaderError(f"{file.name} cannot be read ({exc.strerror})") from None
    except (ValueError, KeyError, TypeError, RecursionError):
        raise CheckpointHeaderError(f"{file.name} has no readable training report in its header") from None
    if not isinstance(values, list) or len(values) > limits.MAX_EPOCHS:
        raise CheckpointHeaderError(f"{file.name}'s training report is not a list of at most {limits.MAX_EPOCHS} "
                                    "losses")
    return tuple(float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None
                 for v in values)
