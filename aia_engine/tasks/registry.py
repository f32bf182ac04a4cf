"""The registry of tasks: a table of names and where each task's class lives.

The table is plain data, so listing the tasks imports none of them (nor pybullet); a task's
module is imported the first time its class is asked for. Task modules do not import this
one. Adding a task is its module and one entry here (docs/architecture.md, Tasks).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from aia_engine.tasks.base import Task

# name -> "module:Class", in the order the paper lists the tasks.
TASKS: dict[str, str] = {
    "pick_and_lift": "aia_engine.tasks.pick_and_lift:PickAndLift",
    "push_button": "aia_engine.tasks.push_button:PushButton",
    "close_microwave": "aia_engine.tasks.close_microwave:CloseMicrowave",
    "take_lid_off_saucepan": "aia_engine.tasks.take_lid_off_saucepan:TakeLidOffSaucepan",
    "unplug_charger": "aia_engine.tasks.unplug_charger:UnplugCharger",
    "put_rubbish_in_bin": "aia_engine.tasks.put_rubbish_in_bin:PutRubbishInBin",
}


class UnknownTaskError(KeyError):
    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.name = name

    def __str__(self) -> str:
        return f"unknown task {self.name!r}; valid tasks: {', '.join(task_names())}"


def task_names() -> list[str]:
    return list(TASKS)


def task_class(name: str) -> type[Task]:
    try:
        where = TASKS[name]
    except KeyError:
        raise UnknownTaskError(name) from None
    module, _, attribute = where.partition(":")
    cls = getattr(import_module(module), attribute)
    if cls.name != name:
        raise RuntimeError(
            f"the registry names {where} {name!r}, but the class is named {cls.name!r}"
        )
    return cls


def make_task(name: str) -> Task:
    return task_class(name)()
