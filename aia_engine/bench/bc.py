"""Behavioural-cloning baselines: BC with 10, 20 and 100 oracle demonstrations per task.

Each cell (task, demonstrations) is trained from scratch for a fixed number of gradient updates
(so small datasets are not under-trained) and evaluated on held-out seeds. Cells are stored as
they finish in ``OUT/cells/TASK-bcN.json``; a re-run skips finished cells. Demonstrations are
recorded once per task (the first N of the same demonstrations make the smaller datasets).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aia_engine.data.atomic import write_bytes_atomic
from aia_engine.data.episode import episode_files, episode_path, load_episode, save_episode
from aia_engine.policy.checkpoint import save_checkpoint
from aia_engine.policy.config import TrainConfig
from aia_engine.policy.evaluate import evaluate
from aia_engine.policy.fit import fit_policy
from aia_engine.tasks.env import TaskEnv
from aia_engine.teach.demos import record_oracle_episode

DEMO_COUNTS = (10, 20, 100)
VALIDATION_DEMOS = 4  # extra demonstrations on their own seeds, only for the validation loss
VALIDATION_SEED = 900_000
PAPER_COLUMNS = {10: "bc_10", 20: "bc_20", 100: "bc_100"}


@dataclass(frozen=True)
class BCProtocol:
    updates: int = 600  # gradient updates per cell, whatever the dataset size
    batch_size: int = 8
    eval_episodes: int = 50
    workers: int = 2
    seed: int = 0


def ensure_demos(task: str, n: int, directory: Path, log: Callable[[str], None], first_seed: int = 0) -> list:
    """The first ``n`` successful oracle demonstrations of ``task`` (recorded once, then reused)."""
    directory.mkdir(parents=True, exist_ok=True)
    files = episode_files(directory)
    if len(files) < n:
        env = TaskEnv(task)
        seed = int(load_episode(files[-1], frames=False).seed) + 1 if files else first_seed
        index = len(files)
        try:
            while index < n:
                episode = record_oracle_episode(env, seed)
                seed += 1
                if episode.success:
                    save_episode(episode, episode_path(directory, index))
                    index += 1
        finally:
            env.close()
        log(f"{task}: recorded demonstrations up to {n}")
        files = episode_files(directory)
    return [load_episode(f) for f in files[:n]]


def run_cell(
    task: str, n: int, cells: Path, work: Path, protocol: BCProtocol, log: Callable[[str], None]
) -> dict:
    """One (task, N) cell; ``cells`` holds the results, ``work`` the demonstrations and checkpoints."""
    cell_path = cells / f"{task}-bc{n}.json"
    if cell_path.exists():
        return json.loads(cell_path.read_text())
    episodes = ensure_demos(task, n, work / "demos" / task, log)
    validation = ensure_demos(task, VALIDATION_DEMOS, work / "validation" / task, log, first_seed=VALIDATION_SEED)
    frames_per_epoch = sum(ep.length for ep in episodes)
    batches_per_epoch = int(np.ceil(len(episodes) / protocol.batch_size))
    epochs = max(1, int(np.ceil(protocol.updates / batches_per_epoch)))
    config = TrainConfig(epochs=epochs, batch_size=protocol.batch_size, seed=protocol.seed)
    checkpoint, report = fit_policy(episodes, config, val_episodes=validation)
    ck_path = work / "checkpoints" / f"{task}-bc{n}.safetensors"
    ck_path.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(checkpoint, ck_path)
    result = evaluate(
        task, ck_path, protocol.eval_episodes, seed=protocol.seed, workers=protocol.workers,
        exclude_seeds=checkpoint.training_seeds,
    )
    cell = {
        "task": task,
        "demos": n,
        "protocol": protocol.__dict__,
        "epochs": epochs,
        "updates": epochs * batches_per_epoch,
        "frames_per_epoch": frames_per_epoch,
        "train_seconds": report.seconds,
        "final_train_loss": report.train_loss[-1],
        "final_val_loss": report.val_loss[-1] if report.val_loss else None,
        "eval": {k: v for k, v in result.as_dict().items() if k != "outcomes"},
    }
    cell_path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(cell_path, (json.dumps(cell, indent=2) + "\n").encode())
    log(f"{task} BC-{n}: success {result.success_rate:.0%} over {result.episodes} episodes")
    return cell


def write_report(cells: list[dict], paper: dict | None, path: Path, protocol: BCProtocol) -> None:
    """Markdown table: our BC-10/20/100 (success, 95% interval) beside the paper's Table I."""
    by = {(c["task"], c["demos"]): c for c in cells}
    tasks = list(dict.fromkeys(c["task"] for c in cells))
    lines = [
        "# Behavioural-cloning baselines",
        "",
        f"BC from N oracle demonstrations, trained from scratch for about {protocol.updates} "
        f"gradient updates (batch {protocol.batch_size} whole trajectories), evaluated on "
        f"{protocol.eval_episodes} held-out seeds per cell (`aia bench bc`). Success in percent "
        "with the 95% Wilson interval; the paper's Table I (RLBench, CoppeliaSim) beside it.",
        "",
        "| task | " + " | ".join(f"BC-{n} (ours)" for n in DEMO_COUNTS) + " | "
        + " | ".join(f"BC-{n} (paper)" for n in DEMO_COUNTS) + " |",
        "|---|" + "---|" * (2 * len(DEMO_COUNTS)),
    ]
    table = (paper or {}).get("table_I_baselines", {})
    columns = table.get("columns", [])
    for task in tasks:
        ours = []
        for n in DEMO_COUNTS:
            c = by.get((task, n))
            if c is None:
                ours.append("–")
                continue
            e = c["eval"]
            lo, hi = e["interval95"]
            ours.append(f"{e['success_rate']:.0%} ({lo:.0%}–{hi:.0%})")
        theirs = []
        for n in DEMO_COUNTS:
            row = table.get(task)
            theirs.append(f"{row[columns.index(PAPER_COLUMNS[n])]}%" if row and PAPER_COLUMNS[n] in columns else "–")
        lines.append(f"| {task} | " + " | ".join(ours) + " | " + " | ".join(theirs) + " |")
    lines += ["", "## Cumulative stage success (ours)", ""]
    for task in tasks:
        for n in DEMO_COUNTS:
            c = by.get((task, n))
            if c is None:
                continue
            e = c["eval"]
            stages = ", ".join(f"{name} {rate:.0%}" for name, rate in zip(e["stage_names"], e["stage_rates"]))
            lines.append(f"- {task} BC-{n}: {stages}; mean length {e['mean_length']:.0f} steps; "
                         f"{c['updates']} updates in {c['train_seconds']:.0f} s")
    write_bytes_atomic(path, ("\n".join(lines) + "\n").encode())
