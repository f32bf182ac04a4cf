"""Evaluation scaling: episodes per second with 1 and with 2 worker processes."""

from __future__ import annotations

from pathlib import Path

from aia_engine.policy.evaluate import evaluate


def measure_eval_scaling(task: str, checkpoint: Path, episodes: int = 8, seed: int = 0) -> dict:
    """The same episodes (same seeds) with 1 and 2 workers; process start-up included."""
    runs = {}
    for workers in (1, 2):
        report = evaluate(task, checkpoint, episodes, seed=seed, workers=workers)
        runs[workers] = {"seconds": report.seconds, "episodes_per_s": report.episodes / report.seconds,
                         "success_rate": report.success_rate}
    return {"task": task, "episodes": episodes, "runs": runs,
            "speedup": runs[2]["episodes_per_s"] / runs[1]["episodes_per_s"]}
