"""Creating a session: its directory name, and the method and teacher settings it records;
a session that starts from another one's round 0."""

from __future__ import annotations

import glob
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

from aia_engine.data.atomic import TMP_MARK, fsync_dir, process_alive, temporary_owner, write_bytes_atomic
from aia_engine.data.journal import read_journal
from aia_engine.data.locations import sessions_dir
from aia_engine.data.safe_paths import read_regular
from aia_engine.data.session import JOURNAL, Session, SessionError, SessionSpec, kept_eval_dir, kept_eval_file
from aia_engine.teach.keyboard import DEADMAN_S, KeyboardTeacher
from aia_engine.teach.methods import method
from aia_engine.teach.simulated import profile

KEYBOARD = KeyboardTeacher.name


def default_session_path(spec: SessionSpec, root: str | None = None) -> Path:
    return sessions_dir(root) / f"{time.strftime('%Y%m%d-%H%M%S')}-{spec.task}-{spec.method}-s{spec.seed}"


def create_session(spec: SessionSpec, path: str | None = None, root: str | None = None) -> Session:
    """A new session for ``spec`` at ``path`` (default: a new directory under the sessions root).

    Unknown method or teacher names raise before anything is written.
    """
    m = method(spec.method)
    if spec.teacher == KEYBOARD:
        teacher_config = {"name": KEYBOARD, "deadman_s": DEADMAN_S}
    else:
        teacher_config = profile(spec.teacher).as_dict()
    target = Path(path) if path else default_session_path(spec, root)
    return Session.create(target, spec, m.as_dict(), teacher_config)


# What BC pre-training and its evaluation depend on: sessions equal in these share round 0.
ROUND0_FIELDS = ("task", "seed", "initial_demos", "pretrain_updates", "eval_episodes")
SHARED_EVENT = "shared_round_0"


def create_atomically(path: Path, fill: Callable[[Path], object]) -> Session:
    """The session ``fill`` writes into a temporary sibling of ``path``, renamed into place.

    ``path`` then holds a whole new session or nothing: a crash leaves only ``NAME.tmp-PID``,
    which the next call removes once its process is gone.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for stale in path.parent.glob(f"{glob.escape(path.name)}{TMP_MARK}*"):
        owner = temporary_owner(stale)
        if owner is not None and (owner == os.getpid() or not process_alive(owner)):
            shutil.rmtree(stale, ignore_errors=True)
    tmp = path.with_name(f"{path.name}{TMP_MARK}{os.getpid()}")
    try:
        fill(tmp)
        os.rename(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    fsync_dir(path.parent)
    return Session.open(path)


def create_from_base(spec: SessionSpec, path: Path, base: Session) -> Session:
    """A new session for ``spec`` that starts where ``base`` finished round 0.

    The demonstrations, the round-0 checkpoint and its evaluation (with the evaluation episodes
    it kept) are ``base``'s files, hard-linked (copied where a link cannot be made), and their journal events are repeated
    verbatim, so the loop finds round 0 done and starts at round 1: one pre-training serves
    every method taught from the same seed. A ``shared_round_0`` event names the base.
    """
    differ = [f for f in ROUND0_FIELDS if getattr(spec, f) != getattr(base.spec, f)]
    if differ:
        raise SessionError(
            f"{base.path} cannot serve as round 0 of this session: {', '.join(differ)} differ"
        )
    state = base.state()
    if 0 not in state.evaluated or len(state.demos) < spec.initial_demos:
        raise SessionError(
            f"{base.path} has not finished round 0 (demonstrations, pre-training, evaluation)"
        )
    round0 = [
        e for e in read_journal(base.path / JOURNAL).events
        if e["event"] == "demo_saved"
        or (e["event"] in ("trained", "evaluated") and e["round"] == 0)
    ]

    def fill(tmp: Path) -> None:
        session = create_session(spec, tmp)
        for event in round0:
            relative = event.get("file") or event["checkpoint"]
            _link_or_copy(base.path / relative, tmp / relative)
            kept = event.get("kept_episodes", 0) if event["event"] == "evaluated" else 0
            if kept:
                os.mkdir(tmp / kept_eval_dir(0))
                for index in range(kept):
                    _link_or_copy(base.path / kept_eval_file(0, index), tmp / kept_eval_file(0, index))
                fsync_dir(tmp / kept_eval_dir(0))
        for sub in ("episodes", "checkpoints", "evals"):
            fsync_dir(tmp / sub)
        for event in round0:
            session.journal.append(**event)
        session.journal.append(SHARED_EVENT, base=os.path.relpath(base.path, Path(path)))

    return create_atomically(path, fill)


def _link_or_copy(source: Path, target: Path) -> None:
    """Files are never changed in place (every write renames a new file over the old), so a
    hard link is as safe as a copy and costs no space."""
    try:
        os.link(source, target)
    except OSError:
        write_bytes_atomic(target, read_regular(source))
