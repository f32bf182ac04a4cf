"""Policy benchmarks. Training throughput: the project's training step against a naive loop of the same network.

The naive reference trains as CEILing does: trajectories stored as float32, a batch of 16
whole 150-step trajectories, and a Python loop over time that runs the encoder on one time step
of the batch and an ``LSTMCell`` (NCHW convolutions). The project's step keeps frames uint8,
runs the encoder once over every frame of the batch in channels-last layout and the fused
``nn.LSTM`` over the sequence. Both have the same layers and parameters and see the same data;
they are timed alternately in one process, and the medians compared.

The convolutions bound what any training step of this network can reach: ``conv_bound`` times
the three convolutions alone (forward and backward, channels-last, the same frames) on two
threads, and on one thread with half the frames, doubled, as two single-threaded processes
would run them at best. Their ratio to the naive loop is the most a better step could gain
without faster convolution kernels.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from aia_engine.policy.actor import PolicyActor
from aia_engine.policy.checkpoint import Checkpoint
from aia_engine.policy.dataset import Batch
from aia_engine.policy.network import ConvLSTMPolicy, PolicyConfig
from aia_engine.policy.normalise import Normaliser
from aia_engine.policy.train import forward_batch, weighted_loss
from aia_engine.tasks.env import Observation


class NaivePolicy(nn.Module):
    """The same network, stepped through time one step at a time (CEILing's training loop)."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        reference = ConvLSTMPolicy(config)
        self.conv = nn.Sequential(*[m for m in reference.encoder.conv]).to(memory_format=torch.contiguous_format)
        self.project = reference.encoder.project
        self.cell = nn.LSTMCell(config.embedding + config.proprio_dim, config.hidden)
        self.head = reference.head

    def forward(self, images: torch.Tensor, proprio: torch.Tensor) -> torch.Tensor:
        state, outputs = None, []
        for t in range(images.shape[1]):
            features = self.project(self.conv(images[:, t]))
            state = self.cell(torch.cat([features, proprio[:, t]], dim=-1), state)
            outputs.append(self.head(state[0]))
        return torch.stack(outputs, dim=1)


@dataclass
class ThroughputResult:
    batch: tuple[int, int]
    repeats: int
    naive_frames_per_s: float
    project_frames_per_s: float
    conv_bound_frames_per_s: dict[str, float]

    @property
    def ratio(self) -> float:
        return self.project_frames_per_s / self.naive_frames_per_s

    @property
    def bound_ratio(self) -> float:
        return max(self.conv_bound_frames_per_s.values()) / self.naive_frames_per_s

    def as_dict(self) -> dict:
        return {**self.__dict__, "ratio": round(self.ratio, 2), "bound_ratio": round(self.bound_ratio, 2)}


def conv_bound(frames: torch.Tensor, repeats: int, threads: int = 2) -> dict[str, float]:
    """Frames/s of the encoder's convolutions alone, forward and backward (see the module doc)."""
    conv = ConvLSTMPolicy().encoder.conv
    images = frames.reshape(-1, *frames.shape[2:]).contiguous(memory_format=torch.channels_last).float()

    def rate(x: torch.Tensor, n_threads: int) -> float:
        torch.set_num_threads(n_threads)

        def step() -> None:
            conv.zero_grad(set_to_none=True)
            conv(x).sum().backward()

        step()
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            step()
            times.append(time.perf_counter() - t0)
        return len(x) / float(np.median(times))

    out = {
        f"{threads}_threads": rate(images, threads),
        f"{threads}_processes_of_1_thread": threads * rate(images[: len(images) // threads], 1),
    }
    torch.set_num_threads(threads)
    return out


def measure_throughput(batch_size: int = 16, steps: int = 150, repeats: int = 5, threads: int = 2, seed: int = 0) -> ThroughputResult:
    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    config = PolicyConfig()
    frames = torch.randint(0, 256, (batch_size, steps, 3, config.image_size, config.image_size), dtype=torch.uint8)
    proprio = torch.randn(batch_size, steps, config.proprio_dim)
    actions = torch.randn(batch_size, steps, config.action_dim)
    weights = torch.ones(batch_size, steps)

    naive = NaivePolicy(config)
    naive_opt = torch.optim.Adam(naive.parameters(), lr=3e-4)
    naive_data = frames.float().div_(255.0).sub_(0.5)  # stored as float32, as CEILing does

    ours = ConvLSTMPolicy(config)
    ours_opt = torch.optim.Adam(ours.parameters(), lr=3e-4)
    mask = torch.ones(batch_size, steps, dtype=torch.bool)

    def naive_step() -> None:
        images = naive_data.clone()  # a batch drawn from float32 storage
        loss = weighted_loss(naive(images, proprio), actions, weights)
        naive_opt.zero_grad()
        loss.backward()
        naive_opt.step()

    def our_step() -> None:
        batch = Batch(frames.clone(), proprio, actions, weights, mask)
        loss = weighted_loss(forward_batch(ours, batch), batch.actions, batch.weights)
        ours_opt.zero_grad()
        loss.backward()
        ours_opt.step()

    timings = {"naive": [], "ours": []}
    for fn in (naive_step, our_step):  # warm-up
        fn()
    for _ in range(repeats):
        for name, fn in (("naive", naive_step), ("ours", our_step)):
            t0 = time.perf_counter()
            fn()
            timings[name].append(time.perf_counter() - t0)
    n = batch_size * steps
    return ThroughputResult(
        batch=(batch_size, steps),
        repeats=repeats,
        naive_frames_per_s=n / float(np.median(timings["naive"])),
        project_frames_per_s=n / float(np.median(timings["ours"])),
        conv_bound_frames_per_s=conv_bound(frames, repeats, threads),
    )


def measure_inference(steps: int = 300, seed: int = 0) -> dict:
    """Median time of one control step's policy call (one thread, as evaluation workers run)."""
    torch.set_num_threads(1)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    identity = Normaliser(np.zeros(8, np.float32), np.ones(8, np.float32))
    actor = PolicyActor(Checkpoint(ConvLSTMPolicy(), identity, identity))
    observations = [
        Observation(rng.integers(0, 256, (128, 128, 3), dtype=np.uint8), rng.normal(size=8).astype(np.float32))
        for _ in range(16)
    ]
    times = []
    for i in range(steps + 10):
        t0 = time.perf_counter()
        actor.act(observations[i % len(observations)])
        if i >= 10:
            times.append(time.perf_counter() - t0)
    return {"steps": steps, "median_ms": float(np.median(times) * 1000), "p90_ms": float(np.percentile(times, 90) * 1000)}
