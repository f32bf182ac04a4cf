"""The training step's shift augmentation: slice copies (aia_engine.policy.train.random_shift)
against the gather along the last two axes that it replaced, side by side in one process, on a
pre-training batch (8 trajectories of 150 steps, 128x128 frames, one thread as a sweep cell
trains). Prints the medians of the shift alone and of a whole training update with each, and
checks that both give the same frames.

    .venv/bin/python bench/random_shift.py [--repeats 7]
"""

from __future__ import annotations

import argparse

import torch

from aia_engine.policy.config import TrainConfig
from aia_engine.policy.dataset import Batch
from aia_engine.policy.network import ConvLSTMPolicy
from aia_engine.policy.train import forward_batch, random_shift, weighted_loss
from timing import interleaved_medians  # bench/ is the path of a script run from it


def random_shift_by_gather(images: torch.Tensor, max_shift: int, generator: torch.Generator) -> torch.Tensor:
    """The earlier implementation: one gather of rows, then one of columns, per sequence."""
    b, _, _, h, w = images.shape
    offsets = torch.randint(-max_shift, max_shift + 1, (b, 2), generator=generator)
    out = torch.empty_like(images)
    for i, (dy, dx) in enumerate(offsets.tolist()):
        rows = (torch.arange(h) + dy).clamp_(0, h - 1)
        cols = (torch.arange(w) + dx).clamp_(0, w - 1)
        out[i] = images[i][:, :, rows][:, :, :, cols]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    repeats = parser.parse_args().repeats
    torch.set_num_threads(1)
    torch.manual_seed(0)
    config = TrainConfig()
    b, t = 8, 150
    images = torch.randint(0, 256, (b, t, 3, 128, 128), dtype=torch.uint8)
    for seed in range(3):
        same = torch.equal(random_shift(images, 4, torch.Generator().manual_seed(seed)),
                           random_shift_by_gather(images, 4, torch.Generator().manual_seed(seed)))
        assert same, "the two shifts differ"
    policy = ConvLSTMPolicy()
    optimiser = torch.optim.Adam(policy.parameters(), lr=config.lr)

    def update(shift) -> None:
        batch = Batch(images, torch.randn(b, t, 8), torch.randn(b, t, 8), torch.ones(b, t),
                      torch.ones(b, t, dtype=torch.bool))
        batch.images = shift(batch.images, config.augment_shift, torch.Generator().manual_seed(0))
        loss = weighted_loss(forward_batch(policy, batch), batch.actions, batch.weights, batch.mask)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()

    rows = []
    for name, shift in (("gather", random_shift_by_gather), ("slices", random_shift)):
        [alone] = interleaved_medians([lambda: shift(images, 4, torch.Generator().manual_seed(0))], repeats)
        [whole] = interleaved_medians([lambda: update(shift)], repeats)
        rows.append((name, alone, whole))
        print(f"{name:7s} shift {alone:6.3f} s   training update {whole:6.3f} s   (medians of {repeats})")
    (_, gather_alone, gather_whole), (_, slices_alone, slices_whole) = rows
    print(f"shift {gather_alone / slices_alone:.1f}x faster; update {gather_whole / slices_whole:.2f}x faster; "
          "the same frames")


if __name__ == "__main__":
    main()
