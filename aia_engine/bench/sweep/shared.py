"""Work a sweep does once and shares: the round 0 of a (task, seed, round-0 settings).

Every method taught from the same seed starts from the same demonstrations and the same BC
policy; the methods differ only from round 1 on. So round 0 runs once, in a base session under
``shared/``, and each cell's session is created from it (``create_from_base``: files linked,
events repeated). A BC cell is a copy of its base that the loop then marks finished.
"""

from __future__ import annotations

from pathlib import Path

from aia_engine.bench.sweep.config import Base, Cell
from aia_engine.bench.sweep.store import SweepStore
from aia_engine.data.session import Session
from aia_engine.teach.loop import Progress, Resources, run_session
from aia_engine.teach.sessions import (
    create_atomically,
    create_from_base,
    create_session,
)
from aia_engine.teach.simulated import teacher_for


def base_session(store: SweepStore, base: Base, resources: Resources) -> Session:
    """The base session of ``base``, run (or resumed) until its round 0 is evaluated."""
    path = store.base_session_path(base)
    if not path.exists():
        create_atomically(
            path, lambda tmp: create_session(base.spec(resources.eval_workers or 1), tmp)
        )
    session = Session.open(path)
    if not session.state().finished:
        run_session(
            session,
            teacher_for(session.spec),
            logging_progress(store.base_dir(base)),
            resources=resources,
        )
    return session


def cell_session(store: SweepStore, cell: Cell, resources: Resources) -> Session:
    """The cell's session: the one already there (perhaps half done), else a new one that
    starts from its finished base."""
    path = store.session_path(cell.id)
    if path.exists():
        return Session.open(path)
    base = Session.open(store.base_session_path(cell.base))
    return create_from_base(cell.spec(resources.eval_workers or 1), path, base)


def base_finished(store: SweepStore, base: Base) -> bool:
    path = store.base_session_path(base)
    return path.exists() and Session.open(path).state().finished


def logging_progress(directory: Path) -> Progress:
    """The loop's messages and phases, appended to ``directory``/log.txt."""
    return Progress(
        message=lambda text: SweepStore.log(directory, text),
        phase=lambda name, round_, total: SweepStore.log(
            directory, f"round {round_}: {name} ({total})"
        ),
    )
