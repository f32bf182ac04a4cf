"""Training on per-step weighted loss, from scratch or fine-tuning an earlier policy.

The loss is a weighted mean squared error on normalised actions (the Gaussian likelihood with a
fixed sigma that CEILing uses, up to a constant and a factor), normalised as CEILing's: the mean
over the batch's real steps, sum_t w_t * |a_t - pi(s_t)|^2 / #steps. A weight therefore scales
its step's pull on the update (alpha included), rather than only its share of the batch.
Whole sequences are trained (no truncated backpropagation); the convolution runs only on real
steps, not on padding.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from aia_engine.errors import AiaError
from aia_engine.policy.config import TrainConfig
from aia_engine.policy.dataset import Batch, SequenceDataset
from aia_engine.policy.network import ConvLSTMPolicy
from aia_engine.policy.resume import Resume, restore_state, save_state


@dataclass
class TrainReport:
    epochs: int = 0
    train_loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    seconds: float = 0.0
    frames: int = 0

    @property
    def frames_per_second(self) -> float:
        return self.frames / self.seconds if self.seconds else 0.0

    def as_dict(self) -> dict:
        return {
            "epochs": self.epochs,
            "train_loss": self.train_loss,
            "val_loss": self.val_loss,
            "seconds": round(self.seconds, 3),
            "frames_per_second": round(self.frames_per_second, 1),
        }


# Frames per encoder call: small enough that a chunk's activations stay in cache, large
# enough to keep the convolution kernels busy (64 measured fastest, ~1.3x whole-batch calls).
ENCODER_CHUNK = 64


def forward_batch(policy: ConvLSTMPolicy, batch: Batch) -> torch.Tensor:
    """Predicted normalised actions (B, T, A); the encoder sees only real (unpadded) steps."""
    b, t = batch.mask.shape
    # Frames selected in (N, H, W, 3) memory, whole frames at a time, and handed on as the
    # channels-last view the encoder runs in: no transpose on the way (one, if given NCHW).
    frames = batch.images.reshape(b * t, *batch.images.shape[2:]).permute(0, 2, 3, 1).contiguous()
    real = batch.mask.reshape(-1).nonzero().squeeze(1)
    features = torch.cat([
        policy.encoder(frames.index_select(0, real[i : i + ENCODER_CHUNK]).permute(0, 3, 1, 2))
        for i in range(0, len(real), ENCODER_CHUNK)
    ])
    sequence = features.new_zeros(b * t, features.shape[-1]).index_copy(0, real, features)
    out, _ = policy.lstm(torch.cat([sequence.reshape(b, t, -1), batch.proprio], dim=-1))
    return policy.head(out)


def random_shift(images: torch.Tensor, max_shift: int, generator: torch.Generator) -> torch.Tensor:
    """Shift each sequence's frames by one random offset of up to ``max_shift`` pixels, edges
    repeated: like a slightly different camera mount per episode (DrQ-style augmentation,
    which keeps a few demonstrations from being memorised pixel by pixel)."""
    if max_shift <= 0:
        return images
    b, _, _, h, w = images.shape
    if max_shift >= min(h, w):
        raise ValueError(f"a shift of up to {max_shift} pixels does not fit a {h}x{w} frame")
    offsets = torch.randint(-max_shift, max_shift + 1, (b, 2), generator=generator)
    out = torch.empty_like(images)
    for i, (dy, dx) in enumerate(offsets.tolist()):
        # out[y, x] = images[clamp(y + dy), clamp(x + dx)], as slice copies (a gather along the
        # last two axes is several times slower): the part of the frame that moves, then the
        # repeated edge columns and rows, each a copy of the moved part's edge.
        y0, y1, x0, x1 = max(0, -dy), min(h, h - dy), max(0, -dx), min(w, w - dx)
        o = out[i]
        o[:, :, y0:y1, x0:x1] = images[i][:, :, y0 + dy : y1 + dy, x0 + dx : x1 + dx]
        o[:, :, y0:y1, :x0] = o[:, :, y0:y1, x0 : x0 + 1]
        o[:, :, y0:y1, x1:] = o[:, :, y0:y1, x1 - 1 : x1]
        o[:, :, :y0] = o[:, :, y0 : y0 + 1]
        o[:, :, y1:] = o[:, :, y1 - 1 : y1]
    return out


def weighted_loss(
    pred: torch.Tensor, target: torch.Tensor, weights: torch.Tensor, mask: torch.Tensor | None = None
) -> torch.Tensor:
    """Mean over steps of w_t * |a_t - pi(s_t)|^2 (mean over the action's dimensions), as
    CEILing's ``torch.cat(losses).mean()``; ``mask`` marks the real steps (padding is not a
    step; its weight must be 0), all steps when None."""
    per_step = (pred - target).pow(2).mean(dim=-1)
    steps = mask.sum() if mask is not None else torch.tensor(per_step.numel())
    return (per_step * weights).sum() / steps.clamp_min(1)


def evaluate_loss(policy: ConvLSTMPolicy, data: SequenceDataset, batch_size: int = 16) -> float:
    """The loss over every real step of ``data`` (the same mean over steps as training)."""
    policy.eval()
    total, steps = 0.0, 0
    with torch.no_grad():
        for i in range(0, len(data), batch_size):
            batch = data.batch(range(i, min(i + batch_size, len(data))))
            loss = weighted_loss(forward_batch(policy, batch), batch.actions, batch.weights, batch.mask)
            total += float(loss) * batch.frames
            steps += batch.frames
    policy.train()
    return total / steps if steps else float("nan")


def train(
    policy: ConvLSTMPolicy,
    data: SequenceDataset,
    config: TrainConfig = TrainConfig(),
    val: SequenceDataset | None = None,
    progress: Callable[[int, float, float | None], None] | None = None,
    resume: Resume | None = None,
) -> TrainReport:
    """Train ``policy`` in place; ``progress(epoch, train_loss, val_loss)`` after each epoch.

    With ``resume``, a state kept there by this training stopped part-way is taken up (its last
    epoch is reported at once), and the state is kept there as the training goes (aia_engine.
    policy.resume); a state that cannot be used raises ``CheckpointError`` before anything is
    changed.
    """
    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    shifts = torch.Generator().manual_seed(config.seed)
    optimiser = torch.optim.Adam(policy.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    report = TrainReport()
    first = 0
    restored = restore_state(resume, policy, optimiser, rng, shifts) if resume is not None else None
    if restored is not None:
        first, report.epochs, report.frames = restored.epoch, restored.epoch, restored.frames
        report.train_loss, report.val_loss = restored.train_loss, restored.val_loss
        if progress and first:
            progress(first, report.train_loss[-1], report.val_loss[-1] if report.val_loss else None)
    policy.train()
    start = time.perf_counter()
    earlier = restored.seconds if restored is not None else 0.0
    saved = start
    for epoch in range(first, config.epochs):
        losses, steps = [], []
        for batch in data.batches(config.batch_size, rng):
            if float(batch.weights.sum()) <= 0:
                continue
            batch.images = random_shift(batch.images, config.augment_shift, shifts)
            loss = weighted_loss(forward_batch(policy, batch), batch.actions, batch.weights, batch.mask)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), config.grad_clip)
            optimiser.step()
            losses.append(loss.item())
            steps.append(batch.frames)
            report.frames += batch.frames
        train_loss = float(np.average(losses, weights=steps)) if losses else float("nan")
        val_loss = evaluate_loss(policy, val) if val is not None else None
        report.train_loss.append(train_loss)
        if val_loss is not None:
            report.val_loss.append(val_loss)
        report.epochs = epoch + 1
        report.seconds = earlier + time.perf_counter() - start
        if resume is not None and epoch + 1 < config.epochs and time.perf_counter() - saved >= resume.every_s:
            save_state(resume, epoch + 1, policy, optimiser, rng, shifts, report)
            saved = time.perf_counter()
        if progress:
            try:
                progress(epoch + 1, train_loss, val_loss)
            except BaseException:  # a stop asked for between epochs keeps every epoch done
                if resume is not None and epoch + 1 < config.epochs:
                    with contextlib.suppress(OSError, AiaError):  # the stop's own reason is what is raised
                        save_state(resume, epoch + 1, policy, optimiser, rng, shifts, report)
                raise
    report.seconds = earlier + time.perf_counter() - start
    policy.eval()
    return report
