"""Creating a session: its directory name, and the method and teacher settings it records."""

from __future__ import annotations

import time
from pathlib import Path

from aia_engine.data.locations import sessions_dir
from aia_engine.data.session import Session, SessionSpec
from aia_engine.teach.keyboard import DEADMAN_S, KeyboardTeacher
from aia_engine.teach.methods import method
from aia_engine.teach.simulated import profile

KEYBOARD = KeyboardTeacher.name


def default_session_path(spec: SessionSpec, root: str | None = None) -> Path:
    return sessions_dir(root) / f"{time.strftime('%Y%m%d-%H%M%S')}-{spec.task}-{spec.method}-s{spec.seed}"


def spec_from_options(
    task: str, method: str, teacher: str, rounds: int, episodes_per_round: int, demos: int, seed: int,
    eval_episodes: int, workers: int, pretrain_updates: int, finetune_epochs: int,
) -> SessionSpec:
    """A spec from the options of `aia run` (and of the engine process, which takes the same)."""
    return SessionSpec(
        task=task, method=method, teacher=teacher, rounds=rounds, episodes_per_round=episodes_per_round,
        initial_demos=demos, seed=seed, eval_episodes=eval_episodes, eval_workers=workers,
        pretrain_updates=pretrain_updates, finetune_epochs=finetune_epochs,
    )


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
