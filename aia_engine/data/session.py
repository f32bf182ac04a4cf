"""Sessions on disk (docs/architecture.md, On disk): one directory per teaching session.

    SESSION/
      session.json     immutable description: task, method, teacher, seed, rounds, versions
      journal.jsonl    append-only events, the source of truth on resume
      episodes/        demo_NNNNN.npz (initial demonstrations), rNN_eNNNNN.npz (round NN)
      checkpoints/     round_NN.safetensors (round 00 = pre-training on the demonstrations);
                       round_00.training.safetensors while a pre-training stopped part-way
                       waits to go on (aia_engine.policy.resume)
      evals/           round_NN.json (evaluation of that round's checkpoint); round_NN/episode_NNNNN.npz
                       (the first few episodes of that evaluation, kept for review at a reduced
                       frame rate: docs/format.md); round_NN.partial.json while an evaluation
                       stopped part-way waits to go on (aia_engine.data.partial_evaluation)
      lock             present while a process writes the session (flock()ed by it)
      quarantine/      what `aia doctor --repair` moved aside (it never deletes)

A file that exists but has no journal event (a crash between writing and journaling) is not
part of the session: resuming writes it again.

A session is created whole or not at all: it is built beside its path as ``NAME.tmp-PID`` (the
work folders, session.json, the journal's ``created`` event), fsynced and renamed into place.
"""

from __future__ import annotations

import errno
import json
import os
import platform
import shutil
import stat
import time
from dataclasses import MISSING, Field, dataclass, field, fields
from glob import escape as glob_escape
from pathlib import Path

import numpy

from aia_engine import __version__, limits
from aia_engine.data.atomic import (
    TMP_MARK, DiskFullError, fsync_dir, is_disk_full, process_alive, temporary_owner, write_bytes_atomic,
)
from aia_engine.data.host import host_description
from aia_engine.data.journal import Journal, read_journal
from aia_engine.data.safe_paths import NotRegularFileError, read_regular
from aia_engine.errors import AiaError

SESSION_SCHEMA = 1
DESCRIPTION = "session.json"
JOURNAL = "journal.jsonl"
WORK_DIRS = ("episodes", "checkpoints", "evals")
# What a round's evaluation keeps for review: its first episodes in seed order, every KEPT_EVAL_EVERY-th
# control step of each (and its last) with both cameras. A reader lists at most MAX_KEPT_EVAL_EPISODES.
KEPT_EVAL_EPISODES = 3
KEPT_EVAL_EVERY = 2
MAX_KEPT_EVAL_EPISODES = 16
# What a session's writers write into while they hold its lock: none of it may be a link.
WRITTEN_UNDER_LOCK = (JOURNAL, *WORK_DIRS, "quarantine", "export")


class SessionError(AiaError):
    pass


# The start screen's defaults where the protocol's would keep an operator waiting: 20
# demonstrations, 1600 updates and 50 evaluation episodes take about half an hour before the first
# teaching episode on 2 cores; these take under 2 (measured in docs/results/README.md). The
# protocol's budget is measured: docs/teaching.md, "The training budget".
START_DEMOS = 5
START_PRETRAIN_UPDATES = 80
START_EVAL_EPISODES = 10
START_EPISODES_PER_ROUND = 5

KEYBOARD_TEACHER = "keyboard"  # the operator at the keyboard; every other teacher is a simulated profile


def _count(default: int, low: int, high: int, label: str, help: str, option: str | None = None,
           start: int | None = None) -> Field:
    """A whole-number setting from ``low`` to ``high``; ``label`` names it on the start screen,
    ``option`` is the command-line option that sets it where that is not named as the field
    (``--demos`` sets initial_demos). ``default`` is the paper's protocol (`aia run`, sweeps);
    ``start``, where given, the start screen's default instead: an operator at the keyboard
    should see the first teaching episode within 2 minutes of Start on a 2-core machine
    (README, "The first ten minutes")."""
    return field(default=default, metadata={"range": (low, high), "label": label, "help": help, "option": option,
                                            "start": start})


def _named(registry: str, help: str, default=MISSING) -> Field:
    """A setting that must be a name in ``registry`` (task, method or teacher)."""
    return field(default=default, metadata={"registry": registry, "help": help})


@dataclass(frozen=True)
class SessionSpec:
    """What a session is: fixed when it is created.

    The one schema of a session's settings: each field's metadata gives its range (from
    ``aia_engine.limits``) or the registry its name must be in, its help text and its
    command-line option. ``from_dict`` checks a ``session.json`` against it on every read, and
    the command-line parsers of `aia run`, `aia teach` and the engine process take their options
    from it (``aia_engine.cli.common.add_spec_options``): a file and a command line accept the same values.
    """

    task: str = _named("task", "task to teach (see `aia tasks`)")
    method: str = _named("method", "teaching method (see `aia methods`)")
    teacher: str = _named("teacher", "a simulated teacher profile, or keyboard (the operator, in the app)",
                          default="typical")
    rounds: int = _count(3, 0, limits.MAX_ROUNDS, "Rounds", "teaching rounds after pre-training (0: pre-training only)")
    episodes_per_round: int = _count(10, 1, limits.MAX_EPISODES_PER_ROUND, "Episodes/round",
                                     "teaching episodes per round", start=START_EPISODES_PER_ROUND)
    initial_demos: int = _count(20, 1, limits.MAX_DEMOS, "Demonstrations", "initial demonstrations", option="demos",
                                start=START_DEMOS)
    seed: int = _count(0, 0, limits.MAX_SEED, "Seed", "seed of the session's scenes and training")
    eval_episodes: int = _count(50, 1, limits.MAX_EVAL_EPISODES, "Eval episodes", "evaluation episodes per checkpoint",
                                start=START_EVAL_EPISODES)
    eval_workers: int = _count(2, 1, limits.MAX_WORKERS, "Eval workers", "evaluation worker processes",
                               option="workers")
    pretrain_updates: int = _count(1600, 1, limits.MAX_PRETRAIN_UPDATES, "Pre-train updates",
                                   "pre-training updates on the demonstrations", start=START_PRETRAIN_UPDATES)
    finetune_epochs: int = _count(15, 1, limits.MAX_FINETUNE_EPOCHS, "Fine-tune epochs", "fine-tuning epochs per round")
    name: str = field(default="", metadata={"max_length": limits.MAX_NAME_LENGTH, "help": "the session's name",
                                            "cli": False})  # no command-line option

    def as_dict(self) -> dict:
        return dict(self.__dict__)

    @classmethod
    def from_dict(cls, data: object, source: object = DESCRIPTION, check_names: bool = True) -> "SessionSpec":
        """The spec ``data`` (a ``session.json``'s "spec") describes; SpecError lists every field
        that is missing, unknown or out of its range, naming ``source``. ``check_names=False``
        leaves task, method and teacher unchecked against the registries, which load the
        simulator: for a reader that only shows them (listing, export)."""
        problems = spec_problems(data, check_names)
        if problems:
            raise SpecError(source, problems)
        return cls(**data)


class SpecError(SessionError):
    """A session spec that breaks the schema; ``problems`` names each field, its value and what is valid."""

    def __init__(self, source: object, problems: list[str]) -> None:
        super().__init__(
            f"{source} has an invalid spec: {'; '.join(problems)}. Correct it there or restore it from a "
            f"backup (`aia doctor` lists the problems)"
        )
        self.problems = problems


def spec_fields() -> tuple[Field, ...]:
    return fields(SessionSpec)


def spec_problems(data: object, check_names: bool = True) -> list[str]:
    """What is wrong with ``data`` as a session spec: one line per field, empty when it is valid."""
    if data is None:
        return ["there is no spec (the session's settings)"]
    if not isinstance(data, dict):
        return [f"the spec must be an object of settings, not {_shown(data)}"]
    known = {f.name: f for f in spec_fields()}
    problems = [f"unknown field {_shown(key)}" for key in data if key not in known]
    for name, f in known.items():
        if name not in data:
            if f.default is MISSING:
                problems.append(f"{name} is missing")
            continue
        problem = setting_problem(name, data[name], check_names)
        if problem:
            problems.append(f"{name}: {problem}")
    return problems


def setting_problem(name: str, value: object, check_names: bool = True) -> str | None:
    """Why ``value`` is not valid for the spec field ``name``, quoting it and saying what is valid;
    None when it is valid."""
    meta = spec_field(name).metadata
    shown = _shown(value)
    if "range" in meta:
        low, high = meta["range"]
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            return f"{shown} is not a whole number from {low} to {high}"
        return None
    if not isinstance(value, str):
        return f"{shown} is not a text string"
    if "max_length" in meta:
        limit = meta["max_length"]
        return None if len(value) <= limit else f"{shown} is longer than {limit} characters"
    if not check_names:
        return None
    registry = meta["registry"]
    valid = registry_names(registry)
    if value not in valid:
        return f"unknown {registry} {shown}; valid {registry}s: {', '.join(valid)}"
    return None


def spec_field(name: str) -> Field:
    return next(f for f in spec_fields() if f.name == name)


def registry_names(registry: str) -> list[str]:
    """The names a task, method or teacher setting may take. The registries are not data/'s and
    are imported only when asked: the app's session readers import this module, never them."""
    if registry == "task":
        from aia_engine.tasks.registry import task_names  # a registry: only when asked (see above)

        return task_names()
    if registry == "method":
        from aia_engine.teach.methods import methods  # a registry: only when asked (see above)

        return list(methods())
    from aia_engine.teach.simulated import PROFILES  # also a cycle (it imports this module), and pybullet

    return [*PROFILES, KEYBOARD_TEACHER]


def _shown(value: object, limit: int = 40) -> str:
    """A value as a message quotes it: its repr, cut short if long."""
    try:
        text = repr(value)
    except ValueError:  # an int too long to print in full
        return "a number too long to show"
    length = len(value) if isinstance(value, str) else len(text)
    return text if len(text) <= limit else f"{text[:limit]}… ({length} characters)"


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


def training_state_file(round_: int) -> str:
    return f"checkpoints/round_{round_:02d}.training.safetensors"


def eval_file(round_: int) -> str:
    return f"evals/round_{round_:02d}.json"


def partial_eval_file(round_: int) -> str:
    """The outcomes so far of an evaluation of that round's checkpoint stopped part-way
    (aia_engine.data.partial_evaluation); gone once the evaluation is journaled."""
    return f"evals/round_{round_:02d}.partial.json"


def kept_eval_dir(round_: int) -> str:
    return f"evals/round_{round_:02d}"


def kept_eval_file(round_: int, index: int) -> str:
    """Kept evaluation episode ``index`` of round ``round_`` (its evaluation's episode ``index``)."""
    return f"{kept_eval_dir(round_)}/episode_{index:05d}.npz"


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
    import torch  # only to record its version in a new session: the session readers never load torch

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
        self.took_over: str | None = None  # set by ``create``: the remains it took the directory over from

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

    def training_state_path(self, round_: int) -> Path:
        return self.path / training_state_file(round_)

    def eval_path(self, round_: int) -> Path:
        return self.path / eval_file(round_)

    def partial_eval_path(self, round_: int) -> Path:
        return self.path / partial_eval_file(round_)

    def kept_eval_path(self, round_: int, index: int) -> Path:
        return self.path / kept_eval_file(round_, index)

    def state(self) -> SessionState:
        return SessionState.replay(read_journal(self.path / JOURNAL).events)

    # -- creation and opening ------------------------------------------------------------

    @classmethod
    def create(cls, path: Path, spec: SessionSpec, method_config: dict, teacher_config: dict) -> "Session":
        """A new session at ``path``, which then holds the whole of it (or, after a crash or an
        error, nothing: the directory built beside it is removed, or by the next creation once
        its process is gone). A directory holding only the remains of an unfinished creation
        by a process that is gone is taken over; ``took_over`` then says what it held."""
        path = Path(path)
        took_over = _take_over_remains(path)
        _remove_dead_creations(path)
        description = {
            "schema": SESSION_SCHEMA,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "spec": spec.as_dict(),
            "method": method_config,
            "teacher": teacher_config,
            "versions": versions(),
            "host": host_description(),
        }
        tmp = path.with_name(f"{path.name}{TMP_MARK}{os.getpid()}")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            _remove_creation(tmp)  # left by a dead process that had this pid
            os.mkdir(tmp)
            for sub in WORK_DIRS:
                os.mkdir(tmp / sub)
            write_bytes_atomic(tmp / DESCRIPTION, (json.dumps(description, indent=2) + "\n").encode())
            Journal(tmp / JOURNAL).append("created", spec=spec.as_dict(), host=description["host"])
            for sub in WORK_DIRS:
                fsync_dir(tmp / sub)
            fsync_dir(tmp)
            os.rename(tmp, path)  # replaces an empty directory, never a non-empty one
        except BaseException as exc:
            _remove_creation(tmp)
            if isinstance(exc, OSError) and exc.errno in (errno.ENOTEMPTY, errno.EEXIST):
                raise SessionError(f"{path} was filled by another process meanwhile; choose a new session "
                                   "directory") from None
            if isinstance(exc, DiskFullError) or (isinstance(exc, OSError) and is_disk_full(exc)):
                raise DiskFullError(path) from None
            raise
        fsync_dir(path.parent)
        session = cls(path, spec, description)
        session.took_over = took_over
        return session

    @classmethod
    def open(cls, path: Path, check_names: bool = True) -> "Session":
        path = Path(path)
        if not path.is_dir():
            raise SessionError(f"{path} is not a directory")
        remains = unfinished_creation(path)
        if remains:
            raise UnfinishedCreationError(path, remains)
        try:
            description = json.loads(read_regular(path / DESCRIPTION))
        except FileNotFoundError:
            raise SessionError(f"{path} is not a session directory (no {DESCRIPTION})") from None
        except NotRegularFileError as exc:
            raise SessionError(f"{path / DESCRIPTION} is {exc.kind}, not a regular file: "
                               "restore the session description from a backup") from None
        except OSError as exc:
            raise SessionError(f"{path / DESCRIPTION} cannot be read ({exc.strerror or exc})") from None
        except (ValueError, RecursionError):  # not JSON, not UTF-8, a number or nesting past the parser's limits
            raise SessionError(f"{path / DESCRIPTION} is damaged (not valid JSON)") from None
        if not isinstance(description, dict) or description.get("schema") != SESSION_SCHEMA:
            found = description.get("schema") if isinstance(description, dict) else None
            raise SessionError(
                f"{path} was written with session schema {found!r}; this version of aia reads "
                f"schema {SESSION_SCHEMA} (nothing was changed)"
            )
        spec = SessionSpec.from_dict(description.get("spec"), path / DESCRIPTION, check_names)
        return cls(path, spec, description)


# -- what an unfinished creation leaves -----------------------------------------------------------


class UnfinishedCreationError(SessionError):
    """Not a session: the remains of a creation that never finished (nothing was saved in it)."""

    def __init__(self, path: Path, remains: str) -> None:
        if temporary_owner(path) is None:
            found = f"it holds only {remains}; `aia run --session {path}` takes it over, or remove it"
        elif remains.startswith("a session being created"):
            found = f"it is {remains}; wait for it to finish"
        else:
            session = path.with_name(path.name.rpartition(TMP_MARK)[0])
            found = f"it is {remains}; the next creation of {session} removes it, or remove it yourself"
        super().__init__(f"{path} is not a session: {found}")
        self.remains = remains


def unfinished_creation(path: Path) -> str | None:
    """What ``path`` holds, if it holds nothing but the remains of a session creation that never
    finished (None otherwise): empty work folders, a session description without a journal
    event, an unfinished write; or it is a directory ``NAME.tmp-PID`` built by ``create``.

    Older versions made the folders in place before writing session.json, so a kill or a full
    disk in between left such remains; ``create`` now builds beside and renames, and leaves
    only ``NAME.tmp-PID`` (until the next creation of NAME removes it)."""
    path = Path(path)
    owner = temporary_owner(path)
    if owner is not None and path.is_dir() and not path.is_symlink():
        if process_alive(owner):
            return f"a session being created by process {owner}"
        return f"an unfinished session creation left by process {owner}, which is gone"
    try:
        entries = list(os.scandir(path))
    except OSError:
        return None
    if not entries:
        return None
    found = []
    for entry in entries:
        if entry.name in WORK_DIRS and entry.is_dir(follow_symlinks=False) and not any(os.scandir(entry.path)):
            found.append(f"an empty {entry.name}/")
        elif entry.name == JOURNAL and _empty_file(entry) and any(e.name == DESCRIPTION for e in entries):
            found.append(f"an empty {JOURNAL}")
        elif entry.name == DESCRIPTION and entry.is_file(follow_symlinks=False):
            found.append(f"{DESCRIPTION} with no journal event")  # a journal with events returns None
        elif entry.name.startswith(DESCRIPTION + TMP_MARK) and entry.is_file(follow_symlinks=False):
            writer = temporary_owner(Path(entry.name))
            if writer is None or (process_alive(writer) and writer != os.getpid()):
                return None  # a live process is writing it: not remains
            found.append(f"an unfinished write of {DESCRIPTION}")
        else:
            return None
    return f"the remains of a session creation that stopped before it was complete ({', '.join(sorted(found))})"


def _empty_file(entry: os.DirEntry) -> bool:
    return entry.is_file(follow_symlinks=False) and entry.stat(follow_symlinks=False).st_size == 0


def _take_over_remains(path: Path) -> str | None:
    """Make ``path`` ready for ``create`` (missing or an empty directory, which the rename
    replaces); remains of an unfinished creation are removed, and described in the return."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return None
    if stat.S_ISLNK(mode):
        raise SessionError(f"{path} is a symbolic link; give the directory itself, or a new path, as the session")
    if not stat.S_ISDIR(mode):
        raise SessionError(f"{path} exists and is not a directory; choose a new session directory")
    remains = unfinished_creation(path)
    if remains is None:
        if os.path.lexists(path / DESCRIPTION):
            raise SessionError(f"{path} already holds a session; resume it with `aia resume {path}`")
        if any(os.scandir(path)):
            raise SessionError(f"{path} exists and is not empty; choose a new session directory")
        return None
    for entry in os.scandir(path):
        if entry.is_dir(follow_symlinks=False):
            os.rmdir(entry.path)  # empty, as checked: a file put there meanwhile stops the take-over
        else:
            os.unlink(entry.path)
    return f"took over {path}: it held only {remains} (nothing had been saved in it)"


def _remove_dead_creations(path: Path) -> None:
    """Remove the directories ``NAME.tmp-PID`` that creations of ``path`` by dead processes left."""
    for tmp in path.parent.glob(f"{glob_escape(path.name)}{TMP_MARK}*"):
        owner = temporary_owner(tmp)
        if owner is not None and owner != os.getpid() and not process_alive(owner):
            _remove_creation(tmp)


def _remove_creation(tmp: Path) -> None:
    if tmp.is_symlink() or tmp.is_file():
        tmp.unlink(missing_ok=True)
    else:
        shutil.rmtree(tmp, ignore_errors=True)
