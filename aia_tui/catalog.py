"""What a new session can be made of: tasks (with their stages), methods, teacher profiles.

The engine's registries import the simulator, which this process never loads; a short-lived
child interpreter reads them and prints them as JSON (about half a second, in a worker).
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass

from aia_engine.errors import AiaError

_READ_REGISTRIES = """
import json
from aia_engine.tasks.registry import task_class, task_names
from aia_engine.teach.methods import methods
from aia_engine.teach.simulated import PROFILES
tasks = {n: {"description": task_class(n).description, "stages": list(task_class(n).stage_names)} for n in task_names()}
print(json.dumps({
    "tasks": tasks,
    "methods": {n: m.description for n, m in methods().items()},
    "profiles": {n: p.description for n, p in PROFILES.items()},
}))
"""


class CatalogError(AiaError):
    pass


@dataclass(frozen=True)
class Catalog:
    tasks: dict[str, dict]  # name -> {"description": str, "stages": [str, ...]}
    methods: dict[str, str]  # name -> description
    profiles: dict[str, str]  # simulated teacher profile -> description


def load_catalog(timeout: float = 60.0) -> Catalog:
    try:
        done = subprocess.run(
            [sys.executable, "-c", _READ_REGISTRIES], capture_output=True, text=True, timeout=timeout, check=False
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CatalogError(f"could not list tasks and methods: {exc}") from None
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines:
        tail = done.stderr.strip().splitlines()[-1:] or ["no output"]
        raise CatalogError(f"could not list tasks and methods: {tail[0]}")
    try:
        data = json.loads(lines[-1])  # the simulator prints a banner before it
        return Catalog(data["tasks"], data["methods"], data["profiles"])
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise CatalogError(f"could not list tasks and methods: unexpected output ({exc})") from None
