"""What a new session can be made of, as the engine serves it to the app (``--catalog``)."""

from __future__ import annotations

from aia_engine.cli.common import spec_settings
from aia_engine.protocol import Catalog, TaskInfo
from aia_engine.tasks.registry import task_class, task_names
from aia_engine.teach.methods import methods
from aia_engine.teach.simulated import PROFILES


def catalog() -> Catalog:
    """The tasks (with their stages), methods, teacher profiles and session settings."""
    settings = spec_settings()
    return Catalog(
        tasks={n: TaskInfo(task_class(n).description, tuple(task_class(n).stage_names)) for n in task_names()},
        methods={n: m.description for n, m in methods().items()},
        profiles={n: p.description for n, p in PROFILES.items()},
        settings=settings,
    )
