"""The six manipulation tasks, their oracles and the sub-stage metric."""

from aia_engine.tasks.base import CORRECT_TRAJECTORY, Command, Task
from aia_engine.tasks.registry import UnknownTaskError, make_task, task_class, task_names

__all__ = ["CORRECT_TRAJECTORY", "Command", "Task", "UnknownTaskError", "make_task", "task_class", "task_names"]
