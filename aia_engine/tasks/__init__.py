"""The six manipulation tasks, their oracles and the sub-stage metric.

The registry (``aia_engine.tasks.registry``) lists the tasks without importing them.
"""

from aia_engine.tasks.registry import UnknownTaskError, make_task, task_class, task_names

__all__ = ["UnknownTaskError", "make_task", "task_class", "task_names"]
