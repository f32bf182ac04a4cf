"""From recorded episodes to a weighted training set, as a method's configuration says.

For every teaching episode, in this order (the order of aia_engine.aia):
labels -> per-step weights (good 1, bad 0, correction alpha, idle 0) -> the method's filters
(agent steps, bad labels, corrections) -> delay compensation (first k steps of each correction
segment) -> optional Sirius down-weighting -> standardisation to the fixed length. Alpha comes
from the session's cumulative counts over all teaching episodes so far (and, for Eq. 1, the
demonstration steps, as CEILing counts them). Demonstration steps weigh 1 and are standardised
like the rest, for pre-training (round 0) as for every later round.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from aia_engine.aia import (
    alpha_ceil,
    alpha_constant,
    alpha_correction_frequency,
    compensate_delay,
    correction_frequency,
    feedback_counts,
    sirius_downweight,
    standardise,
    step_weights,
)
from aia_engine.data.episode import Episode
from aia_engine.data.labels import Feedback, Source
from aia_engine.teach.methods import Method


@dataclass(frozen=True)
class FeedbackCounts:
    """Steps of teaching episodes, cumulative: agent steps left good, agent steps marked bad,
    correction steps (demonstration steps are added where a rule counts them: ``alpha_for``)."""

    n_pos: int = 0
    n_neg: int = 0
    n_cor: int = 0

    @classmethod
    def of(cls, episode: Episode) -> "FeedbackCounts":
        return cls(*feedback_counts(episode.feedback, episode.source))

    def __add__(self, other: "FeedbackCounts") -> "FeedbackCounts":
        return FeedbackCounts(self.n_pos + other.n_pos, self.n_neg + other.n_neg, self.n_cor + other.n_cor)

    @property
    def f_cor(self) -> float:
        return correction_frequency(self.n_pos, self.n_neg, self.n_cor)

    def as_dict(self) -> dict:
        f = self.f_cor
        return {"n_pos": self.n_pos, "n_neg": self.n_neg, "n_cor": self.n_cor,
                "f_cor": None if not np.isfinite(f) else round(f, 4)}


@dataclass
class TrainingSet:
    episodes: list[Episode]
    weights: list[np.ndarray]
    alpha: float
    counts: FeedbackCounts


def alpha_for(method: Method, counts: FeedbackCounts, demo_steps: int) -> float:
    """The method's feedback factor from the teaching episodes' ``counts`` and the number of
    recorded demonstration steps.

    Eq. 1 counts as CEILing's code does: every demonstration step is a positive step (its
    dataset counts each step it adds, demonstrations first). Eq. 2 is AIA's, and the paper
    defines F_cor against autonomous executions: the agent's steps only.
    """
    if method.alpha == "constant":
        return alpha_constant(method.alpha_value)
    if method.alpha == "ceil":
        return alpha_ceil(demo_steps + counts.n_pos, counts.n_neg, counts.n_cor)
    if method.alpha == "correction_frequency":
        return alpha_correction_frequency(counts.n_pos, counts.n_neg, counts.n_cor)
    raise ValueError(f"unknown alpha rule {method.alpha!r}")


def episode_weights(episode: Episode, method: Method, alpha: float) -> np.ndarray:
    feedback = episode.feedback.copy()
    if not method.use_bad_labels:
        feedback[(episode.source == Source.AGENT) & (feedback == Feedback.BAD)] = Feedback.GOOD
    weights = step_weights(feedback, alpha)
    if not method.use_agent_steps:
        weights[episode.source == Source.AGENT] = 0.0
    if not method.use_corrections:
        weights[feedback == Feedback.CORRECTION] = 0.0
    weights = compensate_delay(weights, feedback, method.delay_truncation)
    if method.sirius:
        weights = sirius_downweight(weights, episode.source)
    return weights


def standard_length(method: Method, demos: Sequence[Episode]) -> int:
    """The length every trajectory is resampled to: the method's, or the demonstrations' median."""
    if method.length_from_demos and demos:
        return max(2, int(round(float(np.median([ep.length for ep in demos])))))
    return method.length


def standardised(
    episode: Episode, weights: np.ndarray, method: Method, length: int
) -> tuple[Episode, np.ndarray]:
    if method.standardise is None:
        return episode, weights
    arrays = {name: getattr(episode, name) for name in ("frames", "proprio", "actions", "source", "feedback", "stages")}
    arrays["weights"] = weights
    out = standardise(arrays, length, method.standardise, method.rescale_deltas).arrays
    resampled = replace(
        episode, scene_frames=None, **{k: out[k] for k in ("frames", "proprio", "actions", "source", "feedback", "stages")}
    )
    return resampled, out["weights"]


def pretraining_set(demos: Sequence[Episode], method: Method) -> tuple[list[Episode], list[np.ndarray]]:
    """Round 0's data: the demonstrations, weight 1, standardised as the method standardises
    everything it trains on."""
    length = standard_length(method, demos)
    pairs = [standardised(ep, np.ones(ep.length, np.float32), method, length) for ep in demos]
    return [e for e, _ in pairs], [w for _, w in pairs]


def build_training_set(demos: Sequence[Episode], teaching: Sequence[Episode], method: Method) -> TrainingSet:
    counts = sum((FeedbackCounts.of(ep) for ep in teaching), FeedbackCounts())
    alpha = alpha_for(method, counts, sum(ep.length for ep in demos))
    length = standard_length(method, demos)
    episodes, weights = pretraining_set(demos, method)
    for ep in teaching:
        e, w = standardised(ep, episode_weights(ep, method, alpha), method, length)
        episodes.append(e)
        weights.append(w)
    return TrainingSet(episodes, weights, alpha, counts)
