"""A sweep: tasks × methods × seeds × settings, read from a TOML file or a named preset.

A sweep file holds ``description``, ``tasks`` (a list, or ``"all"``), ``methods``, ``seeds``,
a ``[settings]`` table and any number of ``[[grid]]`` tables; each grid may set its own tasks,
methods, seeds and settings, and inherits the rest from the top. A setting given as a list
means each of its values. The cells are the union over grids of the cartesian products
(without grids, the top level is the one grid). An optional ``[report]`` table says how the
report lays the sweep out (``columns = "final"`` or ``"rounds"``, ``stages = true``).

Settings are the session settings of `aia run`, spelled with underscores; a cell's session
gets the protocol (docs/sweeps.md: 20 demonstrations, 3 rounds of 10 teaching episodes,
typical teacher, 50 evaluation episodes) except where the sweep says otherwise, and command-line
overrides win over the file. A method that never teaches (BC) ignores the teaching settings,
so they are left out of its cell.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from aia_engine.data.session import KEYBOARD_TEACHER, SessionSpec, registry_names
from aia_engine.errors import AiaError
from aia_engine.tasks.registry import task_names
from aia_engine.teach.methods import method, methods, round0_method

# Where cells can run (executors.py) and what `aia bench scaling` times by default (its --runs is
# read by parse_runs, below): here, so that the command line can name them without importing torch.
EXECUTORS = ("local", "ray")
DEFAULT_SCALING_RUNS = (("local", 1), ("local", 2), ("ray", 2))

# Setting name in a sweep file -> SessionSpec field.
SETTINGS = {
    "demos": "initial_demos",
    "rounds": "rounds",
    "episodes_per_round": "episodes_per_round",
    "eval_episodes": "eval_episodes",
    "teacher": "teacher",
    "pretrain_updates": "pretrain_updates",
    "finetune_epochs": "finetune_epochs",
}
PROTOCOL = {name: getattr(SessionSpec(task="", method=""), key) for name, key in SETTINGS.items()}
ROUND0_SETTINGS = ("demos", "pretrain_updates", "eval_episodes")
TOP_KEYS = {"description", "tasks", "methods", "seeds", "settings", "grid", "report"}
GRID_KEYS = {"tasks", "methods", "seeds", *SETTINGS}
REPORT_KEYS = {"columns": ("final", "rounds"), "stages": (True, False)}
MAX_SEED = 2**31


class SweepConfigError(AiaError):
    """A sweep that cannot be read or names something that does not exist (usage: exit 2)."""


@dataclass(frozen=True)
class Base:
    """The shared start of every cell of a (task, seed, round-0 settings, round-0 method):
    demonstrations, BC pre-training and its evaluation. ``method`` is the first method that
    standardises the demonstrations as the cells do (``round0_method``): the baselines share
    BC's round 0, AIA and its ablations that keep its standardisation share AIA's."""

    task: str
    seed: int
    demos: int
    pretrain_updates: int
    eval_episodes: int
    method: str = "bc"

    @property
    def id(self) -> str:
        digest = _digest({k: getattr(self, k) for k in ROUND0_SETTINGS})
        stem = f"{self.task}/s{self.seed}-d{self.demos}-{digest}"
        return stem if self.method == "bc" else f"{stem}-{self.method}"

    def spec(self, eval_workers: int) -> SessionSpec:
        return SessionSpec(
            task=self.task,
            method=self.method,
            rounds=0,
            initial_demos=self.demos,
            seed=self.seed,
            eval_episodes=self.eval_episodes,
            eval_workers=eval_workers,
            pretrain_updates=self.pretrain_updates,
        )


@dataclass(frozen=True)
class Cell:
    """One session of the sweep: a task, a method, a seed and its settings."""

    task: str
    method: str
    seed: int
    settings: tuple[tuple[str, object], ...]  # sorted (name, value): only what the method uses

    @property
    def setting(self) -> dict:
        return dict(self.settings)

    @property
    def overrides(self) -> dict:
        """The settings that differ from the protocol."""
        return {k: v for k, v in self.settings if PROTOCOL[k] != v}

    @property
    def id(self) -> str:
        """Stable across sweeps and presets, so the same cell is never computed twice in one
        directory (``cell_id``)."""
        return cell_id(self.task, self.method, self.seed, self.overrides)

    @property
    def base(self) -> Base:
        s = self.setting
        return Base(
            self.task, self.seed, s["demos"], s["pretrain_updates"], s["eval_episodes"],
            round0_method(self.method),
        )

    def spec(self, eval_workers: int) -> SessionSpec:
        s = {**PROTOCOL, **self.setting}
        teaches = _teaches(self.method)
        return SessionSpec(
            task=self.task,
            method=self.method,
            teacher=s["teacher"],
            rounds=s["rounds"] if teaches else 0,
            episodes_per_round=s["episodes_per_round"],
            initial_demos=s["demos"],
            seed=self.seed,
            eval_episodes=s["eval_episodes"],
            eval_workers=eval_workers,
            pretrain_updates=s["pretrain_updates"],
            finetune_epochs=s["finetune_epochs"],
        )

    def work_key(self) -> str:
        """What the cell computes, whatever its method is called: methods that are the same
        configuration under two names (``aia`` and ``aia-trunc-10``) share one computation."""
        config = {
            k: v
            for k, v in method(self.method).as_dict().items()
            if k not in ("name", "description")
        }
        return _digest(
            {"task": self.task, "seed": self.seed, "method": config, "settings": self.setting}, 16
        )

    def as_dict(self) -> dict:
        return {
            "id": self.id,
            "task": self.task,
            "method": self.method,
            "seed": self.seed,
            "settings": self.setting,
        }


@dataclass(frozen=True)
class Sweep:
    name: str
    description: str
    source: str  # "preset NAME" or the file's path
    cells: tuple[Cell, ...]
    report: dict = field(default_factory=dict)

    @property
    def bases(self) -> list[Base]:
        return list(dict.fromkeys(c.base for c in self.cells))

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "source": self.source,
            "report": self.report,
            "cells": [c.as_dict() for c in self.cells],
        }


@dataclass(frozen=True)
class Overrides:
    """What the command line changes: tasks and seeds replace the sweep's, ``methods`` keeps
    only those cells, ``settings`` win over every value in the file."""

    tasks: tuple[str, ...] | None = None
    methods: tuple[str, ...] | None = None
    seeds: tuple[int, ...] | None = None
    settings: dict = field(default_factory=dict)


# -- reading -------------------------------------------------------------------------------


def preset_names() -> list[str]:
    return sorted(
        p.name.removesuffix(".toml") for p in _presets_dir().iterdir() if p.name.endswith(".toml")
    )


def load_sweep(preset_or_path: str, overrides: Overrides = Overrides()) -> Sweep:
    """A preset by name, or a TOML file by path; errors name the file, the line, the valid values."""
    path = Path(preset_or_path)
    if preset_or_path in preset_names():
        text, name, source = (
            (_presets_dir() / f"{preset_or_path}.toml").read_text(),
            preset_or_path,
            f"preset {preset_or_path}",
        )
    elif path.suffix == ".toml" or path.is_file():
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise SweepConfigError(f"cannot read {path}: {exc}") from None
        name, source = path.stem, str(path)
    else:
        raise SweepConfigError(
            f"unknown preset {preset_or_path!r} (and no such TOML file); valid presets: {', '.join(preset_names())}"
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepConfigError(f"{source}: not valid TOML: {exc}") from None
    return parse_sweep(data, name, source, overrides)


def preset_size(source: str) -> int | None:
    """How many cells the whole preset of ``source`` ("preset NAME") has as this code defines
    it, so a run limited to some tasks or seeds says so; None for a file or an unknown preset."""
    if not source.startswith("preset "):
        return None
    try:
        return len(load_sweep(source.removeprefix("preset ")).cells)
    except SweepConfigError:
        return None


def parse_sweep(data: dict, name: str, source: str, overrides: Overrides = Overrides()) -> Sweep:
    _check_keys(data, TOP_KEYS, source, "the top level")
    top = {k: data[k] for k in ("tasks", "methods", "seeds") if k in data}
    settings = data.get("settings", {})
    if not isinstance(settings, dict):
        raise SweepConfigError(f"{source}: [settings] must be a table")
    _check_keys(settings, set(SETTINGS), source, "[settings]")
    grids = data.get("grid", [{}])
    if not isinstance(grids, list) or not all(isinstance(g, dict) for g in grids):
        raise SweepConfigError(f"{source}: grid must be an array of tables ([[grid]])")
    cells: dict[str, Cell] = {}
    for number, grid in enumerate(grids, start=1):
        where = f"[[grid]] number {number}" if "grid" in data else "the top level"
        _check_keys(grid, GRID_KEYS, source, where)
        merged = {**top, **settings, **grid}
        for cell in _expand(merged, overrides, source, where):
            cells.setdefault(cell.id, cell)
    if overrides.methods is not None:
        present = {c.method for c in cells.values()}
        missing = [m for m in overrides.methods if m not in present]
        if missing:
            raise SweepConfigError(
                f"{source} has no cells for method(s) {', '.join(missing)}; it has {', '.join(sorted(present))}"
            )
        cells = {k: c for k, c in cells.items() if c.method in overrides.methods}
    report = data.get("report", {})
    _check_report(report, source)
    description = data.get("description", "")
    if not isinstance(description, str):
        raise SweepConfigError(f"{source}: description must be a string")
    return Sweep(name, description, source, tuple(cells.values()), report)


def _expand(grid: dict, overrides: Overrides, source: str, where: str) -> list[Cell]:
    tasks = (
        list(overrides.tasks)
        if overrides.tasks is not None
        else _tasks(grid.get("tasks"), source, where)
    )
    seeds = (
        list(overrides.seeds)
        if overrides.seeds is not None
        else _seeds(grid.get("seeds"), source, where)
    )
    names = _strings(grid.get("methods"), "methods", source, where)
    for task in tasks:
        if task not in task_names():
            raise SweepConfigError(
                f"{source}: {where}: unknown task {task!r}; valid tasks: {', '.join(task_names())}"
            )
    for m in names:
        if m not in methods():
            raise SweepConfigError(
                f"{source}: {where}: unknown method {m!r}; valid methods: {', '.join(methods())}"
            )
    values = {}
    for key in SETTINGS:
        given = (
            overrides.settings[key] if key in overrides.settings else grid.get(key, PROTOCOL[key])
        )
        values[key] = [
            _setting(key, v, source, where) for v in (given if isinstance(given, list) else [given])
        ]
        if not values[key]:
            raise SweepConfigError(f"{source}: {where}: {key} is an empty list")
    cells = []
    for task, m, seed in itertools.product(tasks, names, seeds):
        used = ROUND0_SETTINGS if not _teaches(m) else tuple(SETTINGS)
        for combo in itertools.product(*(values[k] for k in used)):
            cells.append(Cell(task, m, seed, tuple(sorted(zip(used, combo)))))
    return cells


def _tasks(value, source: str, where: str) -> list[str]:
    if value is None or value == "all":
        return task_names()
    return _strings(value, "tasks", source, where)


def _strings(value, key: str, source: str, where: str) -> list[str]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise SweepConfigError(f"{source}: {where}: {key} must be a non-empty list of names")
    return value


def _seeds(value, source: str, where: str) -> list[int]:
    value = [0] if value is None else value
    if (
        not isinstance(value, list)
        or not value
        or not all(_is_int(v) and 0 <= v < MAX_SEED for v in value)
    ):
        raise SweepConfigError(
            f"{source}: {where}: seeds must be a non-empty list of whole numbers from 0"
        )
    return value


def _setting(key: str, value, source: str, where: str):
    if key == "teacher":
        profiles = [name for name in registry_names("teacher") if name != KEYBOARD_TEACHER]
        if value not in profiles:
            raise SweepConfigError(
                f"{source}: {where}: unknown teacher profile {value!r}; valid profiles: {', '.join(profiles)}"
            )
        return value
    if not _is_int(value) or value < 1:
        raise SweepConfigError(
            f"{source}: {where}: {key} must be a whole number >= 1, got {value!r}"
        )
    return value


def _check_keys(table: dict, valid: set[str], source: str, where: str) -> None:
    unknown = sorted(set(table) - valid)
    if unknown:
        raise SweepConfigError(
            f"{source}: {where}: unknown key(s) {', '.join(unknown)}; valid keys: {', '.join(sorted(valid))}"
        )


def _check_report(report, source: str) -> None:
    if not isinstance(report, dict):
        raise SweepConfigError(f"{source}: [report] must be a table")
    _check_keys(report, set(REPORT_KEYS), source, "[report]")
    for key, valid in REPORT_KEYS.items():
        if key in report and report[key] not in valid:
            raise SweepConfigError(
                f"{source}: [report] {key} must be one of {', '.join(map(repr, valid))}"
            )


def _teaches(method_name: str) -> bool:
    return method(method_name).protocol != "none"


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def cell_id(task: str, method: str, seed: int, overrides: dict | None = None) -> str:
    """``task/method/sSEED``, with a short hash of the settings that differ from the protocol
    when there are any."""
    stem = f"{task}/{method}/s{seed}"
    return f"{stem}-{_digest(overrides)}" if overrides else stem


def _digest(data: dict, length: int = 8) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:length]


def _presets_dir():
    return resources.files("aia_engine.bench.sweep") / "presets"


def parse_runs(text: str) -> list[tuple[str, int]]:
    """``local:1,local:2,ray:2`` -> [("local", 1), ...]."""
    runs = []
    for part in text.split(","):
        name, _, workers = part.strip().partition(":")
        if name not in EXECUTORS or not workers.isdigit() or int(workers) < 1:
            raise ValueError(
                f"{part!r} is not EXECUTOR:WORKERS (EXECUTOR one of {', '.join(EXECUTORS)}, "
                "WORKERS a whole number >= 1)"
            )
        if (name, int(workers)) in runs:
            raise ValueError(f"{part.strip()!r} is named twice")
        runs.append((name, int(workers)))
    return runs
