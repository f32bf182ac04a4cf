"""Feedback delay compensation (paper §III-C, §IV-C2).

A teacher takes over some time after the agent went wrong, and the first commands after a
take-over are still a reaction to what the agent did. Those steps pair failure-inducing states
with recovery actions, so the first k steps of every correction segment get weight 0 (k = 10 was
best in the paper). Works on the steps as recorded, before standardisation changes the time
scale.
"""

from __future__ import annotations

import numpy as np

from aia_engine.data.labels import Feedback

DEFAULT_DELAY_STEPS = 10


def correction_segments(feedback: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs of correction steps as (start, end) with ``end`` exclusive."""
    is_correction = (np.asarray(feedback) == Feedback.CORRECTION).astype(np.int8)
    edges = np.diff(np.concatenate([[0], is_correction, [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(int(start), int(end)) for start, end in zip(starts, ends)]


def compensate_delay(
    weights: np.ndarray, feedback: np.ndarray, k: int = DEFAULT_DELAY_STEPS
) -> np.ndarray:
    """New float32 weights with the first ``k`` steps of every correction segment set to 0.

    A segment of k steps or fewer is dropped entirely.
    """
    if k < 0:
        raise ValueError(f"delay compensation needs k >= 0, got {k}")
    out = np.array(weights, dtype=np.float32)
    if out.shape != np.shape(feedback):
        raise ValueError(f"weights have shape {out.shape}, feedback {np.shape(feedback)}")
    for start, end in correction_segments(feedback):
        out[start : min(start + k, end)] = 0.0
    return out
