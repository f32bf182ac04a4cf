"""Training batches with frames kept channels last in memory (as recorded, and as the
convolutions run) against the NCHW copy they were held in before, side by side in one process (timed in turn),
on a pre-training epoch's data (20 trajectories of 150 steps, 128x128 frames, batches of 8, one
thread as a sweep cell trains). Prints the medians of making a batch and of a whole training
update each way, and checks that both give the same batch, loss and gradients, bit for bit.

    .venv/bin/python bench/frame_layout.py [--repeats 5]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from aia_engine.data.episode import Episode
from aia_engine.policy.config import TrainConfig
from aia_engine.policy.dataset import Batch, SequenceDataset
from aia_engine.policy.network import ConvLSTMPolicy
from aia_engine.policy.train import ENCODER_CHUNK, forward_batch, random_shift, weighted_loss
from timing import interleaved_medians  # bench/ is the path of a script run from it


def batch_from_nchw(data: SequenceDataset, nchw: torch.Tensor, indices: list[int]) -> Batch:
    """The earlier SequenceDataset.batch: frames indexed with a (B, T) tensor out of an
    (N, 3, H, W) copy."""
    t = int(data.lengths[indices].max())
    steps = np.arange(t)
    rows = data.starts[indices, None] + np.minimum(steps, data.lengths[indices, None] - 1)
    valid = torch.from_numpy(steps[None, :] < data.lengths[indices, None])
    idx = torch.from_numpy(rows)
    return Batch(images=nchw[idx], proprio=data.proprio[idx], actions=data.actions[idx],
                 weights=data.weights[idx] * valid, mask=valid)


def forward_from_nchw(policy: ConvLSTMPolicy, batch: Batch) -> torch.Tensor:
    """The earlier forward_batch: real steps selected in NCHW, turned channels last per chunk."""
    b, t = batch.mask.shape
    flat = batch.images.reshape(b * t, *batch.images.shape[2:])
    real = batch.mask.reshape(-1).nonzero().squeeze(1)
    features = torch.cat([
        policy.encoder(flat.index_select(0, real[i : i + ENCODER_CHUNK]))
        for i in range(0, len(real), ENCODER_CHUNK)
    ])
    sequence = features.new_zeros(b * t, features.shape[-1]).index_copy(0, real, features)
    out, _ = policy.lstm(torch.cat([sequence.reshape(b, t, -1), batch.proprio], dim=-1))
    return policy.head(out)


def episodes(n: int, length: int, rng: np.random.Generator) -> list[Episode]:
    return [
        Episode(
            task="push_button", seed=i,
            frames=rng.integers(0, 256, (length, 128, 128, 3), dtype=np.uint8),
            proprio=rng.standard_normal((length, 8)).astype(np.float32),
            actions=rng.standard_normal((length, 8)).astype(np.float32),
            source=np.zeros(length, np.uint8), feedback=np.zeros(length, np.uint8),
            stages=np.zeros((length, 1), bool), stage_names=("press",), success=True,
        )
        for i in range(n)
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    repeats = parser.parse_args().repeats
    torch.set_num_threads(1)
    torch.manual_seed(0)
    config = TrainConfig()
    data = SequenceDataset(episodes(20, 150, np.random.default_rng(0)))
    nchw = data.frames.permute(0, 3, 1, 2).contiguous()
    indices = [3, 17, 0, 9, 12, 5, 19, 8]
    start = ConvLSTMPolicy().state_dict()

    def update(make, forward) -> tuple[float, list[torch.Tensor]]:
        policy = ConvLSTMPolicy()
        policy.load_state_dict(start)
        batch = make()
        batch.images = random_shift(batch.images, config.augment_shift, torch.Generator().manual_seed(0))
        loss = weighted_loss(forward(policy, batch), batch.actions, batch.weights, batch.mask)
        loss.backward()
        torch.optim.Adam(policy.parameters(), lr=config.lr).step()
        return loss.item(), [p.detach().clone() for p in policy.parameters()]

    ways = {
        "NCHW copy": (lambda: batch_from_nchw(data, nchw, indices), forward_from_nchw),
        "channels last": (lambda: data.batch(indices), forward_batch),
    }
    (before_batch, _), (after_batch, _) = ways.values()
    before, after = before_batch(), after_batch()
    assert all(torch.equal(getattr(before, name), getattr(after, name))
               for name in ("images", "proprio", "actions", "weights", "mask")), "the batches differ"
    (loss_a, weights_a), (loss_b, weights_b) = (update(*way) for way in ways.values())
    assert loss_a == loss_b and all(torch.equal(a, b) for a, b in zip(weights_a, weights_b)), \
        "the two updates differ"
    batches = interleaved_medians([make for make, _ in ways.values()], repeats)
    updates = interleaved_medians([lambda way=way: update(*way) for way in ways.values()], repeats)
    for name, batch, whole in zip(ways, batches, updates):
        print(f"{name:14s} batch {batch:6.3f} s   training update {whole:6.3f} s   (medians of {repeats})")
    print(f"batch {batches[0] / batches[1]:.1f}x faster; update {updates[0] / updates[1]:.2f}x faster; "
          "the same batch, loss and weights after the update")

if __name__ == "__main__":
    main()
