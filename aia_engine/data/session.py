"""Sessions on disk (DESIGN §7): one directory per teaching session.

    SESSION/
      session.json     immutable description: task, method, teacher, seed, rounds, versions
      journal.jsonl    append-only events, the source of truth on resume
      episodes/        demo_NNNNN.npz (initial demonstrations), rNN_eNNNNN.npz (round NN)
      checkpoints/     round_NN.safetensors (round 00 = pre-training on the demonstrations)
      evals/           round_NN.json (evaluation of that round's checkpoint)
      lock             present while a process writes the session (flock()ed by it)
      quarantine/      what `aia doctor --repair` moved aside (it never deletes)

A file that exists but has no journal event (a crash between writing and journaling) is not
part of the session: resuming writes it again.
"""

from __future__ import annotations

import json
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path

from aia_engine import __version__
from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.data.journal import Journal, read_journal
from aia_engine.errors import AiaError

SESSION_SCHEMA = 1
DESCRIPTION = "session.json"
JOURNAL = "journal.jsonl"


class SessionError(AiaError):
    pass


@dataclass(frozen=True)
class SessionSpec:
    """What a session is: fixed when it is created."""

    task: str
    method: str
    teacher: str = "typical"
    rounds: int = 3
    episodes_per_round: int = 10
    initial_demos: int = 20
    seed: int = 0
    eval_episodes: int = 50
    eval_workers: int = 2
    pretrain_updates: int = 500
    finetune_epochs: int = 15
    name: str = ""

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class SessionState:
    """What the journal says has been done."""

    demos: dict[int, dict] = field(default_factory=dict)
    episodes: dict[tuple[int, int], dict] = field(default_factory=dict)
    trained: dict[int, dict] = field(default_factory=dict)
    evaluated: dict[int, dict] = field(default_factory=dict)
    finished: bool = False

    @classmethod
    def replay(cls, events: list[dict]) -> "SessionState":
        state = cls()
        for e in events:
            kind = e["event"]
            if kind == "demo_saved":
                state.demos[e["index"]] = e
            elif kind == "episode_saved":
                state.episodes[(e["round"], e["index"])] = e
            elif kind == "trained":
                state.trained[e["round"]] = e
            elif kind == "evaluated":
                state.evaluated[e["round"]] = e
            elif kind == "finished":
                state.finished = True
        return state


def demo_file(index: int) -> str:
    return f"episodes/demo_{index:05d}.npz"


def episode_file(round_: int, index: int) -> str:
    return f"episodes/r{round_:02d}_e{index:05d}.npz"


def checkpoint_file(round_: int) -> str:
    return f"checkpoints/round_{round_:02d}.safetensors"


def eval_file(round_: int) -> str:
    return f"evals/round_{round_:02d}.json"


def work_file(event: dict) -> str | None:
    """Where the layout puts the file of a journal event's work (relative to the session), if it has one."""
    kind = event["event"]
    if kind == "demo_saved":
        return demo_file(event["index"])
    if kind == "episode_saved":
        return episode_file(event["round"], event["index"])
    if kind == "trained":
        return checkpoint_file(event["round"])
    if kind == "evaluated":
        return eval_file(event["round"])
    return None


def versions() -> dict:
    import numpy
    import torch

    return {
        "aia": __version__,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "torch": torch.__version__,
    }


class Session:
    def __init__(self, path: Path, spec: SessionSpec, description: dict) -> None:
        self.path = Path(path)
        self.spec = spec
        self.description = description
        self.journal = Journal(self.path / JOURNAL)

    # -- layout --------------------------------------------------------------------------

    @property
    def episodes_dir(self) -> Path:
        return self.path / "episodes"

    def demo_path(self, index: int) -> Path:
        return self.path / demo_file(index)

    def episode_path(self, round_: int, index: int) -> Path:
        return self.path / episode_file(round_, index)

    def checkpoint_path(self, round_: int) -> Path:
        return self.path / checkpoint_file(round_)

    def eval_path(self, round_: int) -> Path:
        return self.path / eval_file(round_)

    def state(self) -> SessionState:
        return SessionState.replay(read_journal(self.path / JOURNAL).events)

    # -- creation and opening ------------------------------------------------------------

    @classmethod
    def create(cls, path: Path, spec: SessionSpec, method_config: dict, teacher_config: dict) -> "Session":
        path = Path(path)
        if (path / DESCRIPTION).exists():
            raise SessionError(f"{path} already holds a session; resume it with `aia resume {path}`")
        if path.exists() and any(path.iterdir()):
            raise SessionError(f"{path} exists and is not empty; choose a new session directory")
        for sub in ("episodes", "checkpoints", "evals"):
            (path / sub).mkdir(parents=True, exist_ok=True)
        description = {
            "schema": SESSION_SCHEMA,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "spec": spec.as_dict(),
            "method": method_config,
            "teacher": teacher_config,
            "versions": versions(),
        }
        write_bytes_atomic(path / DESCRIPTION, (json.dumps(description, indent=2) + "\n").encode())
        session = cls(path, spec, description)
        session.journal.append("created", spec=spec.as_dict())
        return session

    @classmethod
    def open(cls, path: Path) -> "Session":
        path = Path(path)
        if not path.is_dir():
            raise SessionError(f"{path} is not a directory")
        try:
            description = json.loads((path / DESCRIPTION).read_text())
        except FileNotFoundError:
            raise SessionError(f"{path} is not a session directory (no {DESCRIPTION})") from None
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise SessionError(f"{path / DESCRIPTION} is damaged (not valid JSON)") from None
        if not isinstance(description, dict) or description.get("schema") != SESSION_SCHEMA:
            found = description.get("schema") if isinstance(description, dict) else None
            raise SessionError(
                f"{path} was written with session schema {found!r}; this version of aia reads "
                f"schema {SESSION_SCHEMA} (nothing was changed)"
            )
        try:
            spec = SessionSpec(**description["spec"])
        except (KeyError, TypeError) as exc:
            raise SessionError(f"{path / DESCRIPTION} has an invalid spec ({exc})") from None
        return cls(path, spec, description)
