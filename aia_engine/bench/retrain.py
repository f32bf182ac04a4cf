"""Retraining between rounds, and pre-training: is the studio's training budget long enough?

``measure_pretrain``: BC on 20 demonstrations, processed as a method processes its round-0 data,
for ``long_factor`` times the session's pre-training updates, scored every few updates on 6
held-out demonstrations processed the same way. The budget is long enough when the short
schedule's validation loss is within 5% of the long one's.

``measure_retrain``: fine-tune on 20 demonstrations + 10 new episodes, timed.

The previous round's policy is BC on the 20 demonstrations. The 10 new episodes stand in for a
round of teaching: the oracle taking over from perturbed states (recovery behaviour the
demonstrations lack). The short schedule is what the studio runs between rounds; the long one
(``long_factor`` times the epochs) says how much validation loss the short one leaves behind.
Both start from the same checkpoint and are scored on the same held-out episodes.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch

from aia_engine.policy.checkpoint import clone_policy
from aia_engine.policy.config import TrainConfig
from aia_engine.policy.dataset import SequenceDataset
from aia_engine.policy.fit import fit_policy
from aia_engine.policy.network import ConvLSTMPolicy
from aia_engine.policy.train import evaluate_loss, train
from aia_engine.tasks.env import TaskEnv
from aia_engine.teach.demos import record_oracle_episode
from aia_engine.teach.methods import method as method_named
from aia_engine.teach.processing import build_training_set, pretraining_set


def record(task: str, seeds, perturb: bool) -> list:
    env = TaskEnv(task)
    rng = np.random.default_rng(0)
    try:
        return [
            record_oracle_episode(env, s, perturb_steps=int(rng.integers(10, 41)) if perturb else 0)
            for s in seeds
        ]
    finally:
        env.close()


def measure_retrain(
    task: str = "pick_and_lift", short_epochs: int = 15, long_factor: int = 5, method: str | None = None
) -> dict:
    """``method`` (e.g. "aia") processes the episodes as that method does before training, so
    its standardisation sets how many frames a retrain sees."""
    demos = record(task, range(0, 20), perturb=False)
    teaching = record(task, range(100, 110), perturb=True)
    held_out = record(task, range(200, 203), perturb=False) + record(task, range(300, 303), perturb=True)

    previous, _ = fit_policy(demos, TrainConfig(epochs=60, seed=0), val_fraction=0.0)
    episodes, weights = demos + teaching, None
    if method:
        training = build_training_set(demos, teaching, method_named(method))
        episodes, weights = training.episodes, training.weights
    data = SequenceDataset(episodes, weights, proprio_norm=previous.proprio_norm, action_norm=previous.action_norm)
    val = SequenceDataset(held_out, proprio_norm=previous.proprio_norm, action_norm=previous.action_norm)
    before = evaluate_loss(previous.policy, val)

    runs = {}
    for name, epochs in (("short", short_epochs), ("long", short_epochs * long_factor)):
        policy = clone_policy(previous.policy)
        t0 = time.perf_counter()
        report = train(policy, data, TrainConfig(epochs=epochs, seed=1))
        seconds = time.perf_counter() - t0
        runs[name] = {"epochs": epochs, "seconds": round(seconds, 1), "val_loss": evaluate_loss(policy, val),
                      "frames_per_s": round(report.frames_per_second, 1)}
    return {
        "task": task,
        "method": method,
        "episodes": {"demos": len(demos), "teaching": len(teaching), "held_out": len(held_out)},
        "frames": data.total_frames,
        "val_loss_before": before,
        "runs": runs,
        "short_vs_long": runs["short"]["val_loss"] / runs["long"]["val_loss"],
    }


def measure_pretrain(
    task: str = "pick_and_lift", updates: int = 500, long_factor: int = 2, method: str = "ceil",
    every: int = 50, seed: int = 0, on_point: Callable[[dict], None] | None = None,
) -> dict:
    """Pre-training as a session runs it (all demonstrations, batches of the default size,
    constant learning rate) for ``updates * long_factor`` updates, the validation loss on the
    held-out demonstrations taken every ``every`` updates. With a constant learning rate and
    one seed, the first N updates of the long run are exactly an N-update run, so one run
    scores every shorter budget: ``budgets`` gives, for each N on the curve with 2N also on
    it, loss(N) / loss(2N). ``on_point`` gets each point of the curve as it is scored: a run of
    an hour says where it stands, and one stopped early leaves its curve so far."""
    processing = method_named(method)
    demos, weights = pretraining_set(record(task, range(0, 20), perturb=False), processing)
    held_out, _ = pretraining_set(record(task, range(200, 206), perturb=False), processing)
    batches = -(-len(demos) // TrainConfig().batch_size)
    epoch_of = lambda n: max(1, -(-n // batches))  # noqa: E731 - as the session rounds updates to epochs
    short_epochs, long_epochs = epoch_of(updates), epoch_of(updates * long_factor)
    marks = sorted({epoch_of(n) for n in range(every, updates * long_factor + 1, every)} | {short_epochs, long_epochs})
    data = SequenceDataset(demos, weights)
    val = SequenceDataset(held_out, proprio_norm=data.proprio_norm, action_norm=data.action_norm)
    torch.manual_seed(seed)
    policy = ConvLSTMPolicy()
    curve: dict[int, dict] = {}
    t0 = time.perf_counter()
    timing = {"train": 0.0, "validation": 0.0}

    def score(epoch: int, train_loss: float, _val: float | None) -> None:
        if epoch not in marks:
            return
        t = time.perf_counter()
        curve[epoch] = {"updates": epoch * batches, "train_loss": train_loss, "val_loss": evaluate_loss(policy, val),
                        "seconds": round(t - t0 - timing["validation"], 1)}
        timing["validation"] += time.perf_counter() - t
        if on_point:
            on_point(curve[epoch])

    report = train(policy, data, TrainConfig(epochs=long_epochs, seed=seed), progress=score)
    by_updates = {c["updates"]: c for c in curve.values()}
    budgets = [
        {"updates": n, "val_loss": c["val_loss"], "twice": 2 * n,
         "ratio": c["val_loss"] / by_updates[2 * n]["val_loss"], "seconds": c["seconds"]}
        for n, c in sorted(by_updates.items()) if 2 * n in by_updates
    ]
    short, long = curve[short_epochs], curve[long_epochs]
    return {
        "task": task,
        "method": method,
        "seed": seed,
        "episodes": {"demos": len(demos), "held_out": len(held_out)},
        "frames": int(sum(ep.length for ep in demos)),
        "batch_size": TrainConfig().batch_size,
        "frames_per_s": round(report.frames_per_second, 1),
        "runs": {"short": {**short, "epochs": short_epochs}, "long": {**long, "epochs": long_epochs}},
        "short_vs_long": short["val_loss"] / long["val_loss"],
        "curve": [curve[e] for e in sorted(curve)],
        "budgets": budgets,
    }
