"""From episodes to a checkpoint: validation split, normalisation, training, metadata."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch

from aia_engine.data.episode import Episode, episode_files, load_episode
from aia_engine.errors import AiaError
from aia_engine.policy.checkpoint import Checkpoint
from aia_engine.policy.config import TrainConfig
from aia_engine.policy.dataset import SequenceDataset
from aia_engine.policy.network import ConvLSTMPolicy
from aia_engine.policy.normalise import Normaliser
from aia_engine.policy.resume import Resume
from aia_engine.policy.train import TrainReport, train


class NoEpisodesError(AiaError):
    pass


def load_episode_dirs(dirs: Sequence[Path]) -> list[Episode]:
    """All episodes in ``dirs``; a missing directory or a damaged file raises, naming it."""
    episodes = []
    for d in dirs:
        if not Path(d).is_dir():
            raise NoEpisodesError(f"{d} is not a directory of episode files")
        files = episode_files(d)
        if not files:
            raise NoEpisodesError(f"{d} holds no episode files (episode_NNNNN.npz)")
        episodes.extend(load_episode(f) for f in files)
    return episodes


def split_validation(n: int, fraction: float, seed: int) -> tuple[list[int], list[int]]:
    """Indices of training and held-out episodes (at least one of each when possible)."""
    if fraction <= 0 or n < 2:
        return list(range(n)), []
    held = max(1, int(round(n * fraction)))
    order = np.random.default_rng(seed).permutation(n)
    return sorted(order[held:].tolist()), sorted(order[:held].tolist())


def fit_policy(
    episodes: Sequence[Episode],
    config: TrainConfig,
    weights: Sequence[np.ndarray] | None = None,
    init: ConvLSTMPolicy | None = None,
    norms: tuple[Normaliser, Normaliser] | None = None,
    val_fraction: float = 0.1,
    progress: Callable[[int, float, float | None], None] | None = None,
    info: dict | None = None,
    val_episodes: Sequence[Episode] | None = None,
    resume: Resume | None = None,
) -> tuple[Checkpoint, TrainReport]:
    """Train a policy (fine-tuning ``init`` when given) and wrap it as a checkpoint.

    Validation uses ``val_episodes`` when given (all of ``episodes`` then train), else holds out
    ``val_fraction`` of ``episodes``. Fine-tuning keeps the earlier normalisation (``norms``):
    the network's inputs and outputs must mean what they meant when it was trained. ``resume``:
    where a training stopped part-way is kept and taken up (aia_engine.policy.resume).
    """
    weights = list(weights) if weights is not None else [np.ones(ep.length, np.float32) for ep in episodes]
    if val_episodes is not None:
        train_idx, val_idx = list(range(len(episodes))), []
    else:
        train_idx, val_idx = split_validation(len(episodes), val_fraction, config.seed)
    proprio_norm, action_norm = norms if norms else (None, None)
    data = SequenceDataset(
        [episodes[i] for i in train_idx], [weights[i] for i in train_idx], proprio_norm, action_norm
    )
    held = list(val_episodes) if val_episodes is not None else [episodes[i] for i in val_idx]
    val = SequenceDataset(held, proprio_norm=data.proprio_norm, action_norm=data.action_norm) if held else None
    if init is None:
        torch.manual_seed(config.seed)  # the initial weights too, whatever the process ran before
    policy = init if init is not None else ConvLSTMPolicy()
    report = train(policy, data, config, val, progress, resume)
    meta = {
        "task": episodes[0].task,
        "training_seeds": sorted({int(episodes[i].seed) for i in train_idx}),
        "episodes": len(episodes),
        "train": config.as_dict(),
        "report": report.as_dict(),
        "fine_tuned": init is not None,
        **(info or {}),
    }
    return Checkpoint(policy, data.proprio_norm, data.action_norm, meta), report
