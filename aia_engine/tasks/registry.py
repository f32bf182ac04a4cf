"""The registry of tasks by name."""

from __future__ import annotations

from aia_engine.tasks.base import Task

_TASKS: dict[str, type[Task]] = {}


def register(cls: type[Task]) -> type[Task]:
    _TASKS[cls.name] = cls
    return cls


# DESIGN §4's order.
ORDER = (
    "pick_and_lift",
    "push_button",
    "close_microwave",
    "take_lid_off_saucepan",
    "unplug_charger",
    "put_rubbish_in_bin",
)


def task_names() -> list[str]:
    _load_all()
    return [name for name in ORDER if name in _TASKS] + sorted(set(_TASKS) - set(ORDER))


def task_class(name: str) -> type[Task]:
    _load_all()
    try:
        return _TASKS[name]
    except KeyError:
        raise UnknownTaskError(name) from None


def make_task(name: str) -> Task:
    return task_class(name)()


class UnknownTaskError(KeyError):
    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.name = name

    def __str__(self) -> str:
        return f"unknown task {self.name!r}; valid tasks: {', '.join(task_names())}"


def _load_all() -> None:
    # Importing the modules registers their tasks.
    from aia_engine.tasks import (  # noqa: F401
        close_microwave,
        pick_and_lift,
        push_button,
        put_rubbish_in_bin,
        take_lid_off_saucepan,
        unplug_charger,
    )
