"""The task commands' parsers: `aia tasks`, `demos`, `frames` and `show` (run by
aia_engine.cli.tasks_commands)."""

from __future__ import annotations

import argparse

from aia_engine import limits
from aia_engine.cli.common import Command, count, output_dir, seed_int, task_name


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add `show`, `tasks`, `demos` and `frames`."""
    show = sub.add_parser("show", help="watch the oracle perform the tasks (the default without a terminal)")
    show.add_argument("--task", type=task_name, action="append", help="task to show (repeatable; default all)")
    show.add_argument("--seed", type=seed_int, default=0)
    show.set_defaults(func=Command("aia_engine.cli.tasks_commands:cmd_show"))

    tasks = sub.add_parser("tasks", help="list the tasks and their stages")
    tasks.set_defaults(func=Command("aia_engine.cli.tasks_commands:cmd_tasks"))

    demos = sub.add_parser("demos", help="record oracle demonstrations as episode files")
    demos.add_argument("--task", type=task_name, required=True)
    demos.add_argument("--n", type=count(limits.MAX_DEMOS), required=True,
                       help=f"number of demonstrations (1-{limits.MAX_DEMOS})")
    demos.add_argument("--seed", type=seed_int, default=0, help="seed of the first episode (then +1 each)")
    demos.add_argument("--out", type=output_dir, required=True, help="directory for episode_NNNNN.npz files")
    demos.add_argument("--append", action="store_true", help="add to episodes already in --out")
    demos.add_argument("--no-scene", action="store_true", help="do not record scene-camera frames")
    demos.set_defaults(func=Command("aia_engine.cli.tasks_commands:cmd_demos"))

    frames = sub.add_parser("frames", help="save the wrist and scene views at reset as PNG files")
    frames.add_argument("--task", type=task_name, action="append", help="task (repeatable; default all)")
    frames.add_argument("--seed", type=seed_int, default=0)
    frames.add_argument("--out", type=output_dir, default="docs/images", help="directory for the PNG files")
    frames.set_defaults(func=Command("aia_engine.cli.tasks_commands:cmd_frames"))
