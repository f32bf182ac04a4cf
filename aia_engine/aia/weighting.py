"""Per-step training weights and the feedback factor alpha (paper §III-D, §IV-C3).

Weight per step: good 1, bad 0, correction alpha, idle 0 (the teacher held control without
commanding anything: no action to learn).

The counts behind alpha are STEPS, cumulative over the session so far:
    N_pos  agent steps labelled good      N_neg  agent steps labelled bad
    N_cor  correction steps (exactly the steps alpha weights)
The paper calls N_pos and N_neg "autonomous successes and failures"; counted in steps, CEIL's
alpha = (N_pos+N_neg)/N_cor gives all corrections together the same total weight as all
other steps, which is what a per-step loss weight can balance, and it is what CEILing, the
reference implementation, counts. CEILing also counts every demonstration step as positive,
so Eq. 1 as CEIL runs it takes N_pos = demonstration steps + agent steps left good
(``feedback_counts(count_demos=True)``, or the session's demonstration steps added to N_pos);
Eq. 2 (AIA) measures corrections against autonomous executions, the agent's steps only.
The alpha functions take the counts, so either reading can be fed in.
"""

from __future__ import annotations

import math

import numpy as np

from aia_engine.data.labels import Feedback, Source

CEIL_MIN_CORRECTIONS = 10
SIRIUS_PRE_INTERVENTION_STEPS = 15
SIRIUS_PRE_INTERVENTION_FACTOR = 0.0


def alpha_constant(value: float) -> float:
    """A fixed feedback factor, whatever the counts."""
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"feedback factor must be a finite number >= 0, got {value}")
    return float(value)


def alpha_ceil(n_pos: int, n_neg: int, n_cor: int) -> float:
    """CEIL (paper Eq. 1): 1 while N_cor < 10, then (N_pos + N_neg) / N_cor."""
    _check_counts(n_pos, n_neg, n_cor)
    if n_cor < CEIL_MIN_CORRECTIONS:
        return 1.0
    return (n_pos + n_neg) / n_cor


def correction_frequency(n_pos: int, n_neg: int, n_cor: int) -> float:
    """F_cor = N_cor / (N_pos + N_neg).

    With no autonomous steps yet: 0 when there are no corrections either, infinite otherwise
    (the teacher corrected while the agent never acted on its own: corrections are frequent).
    """
    _check_counts(n_pos, n_neg, n_cor)
    autonomous = n_pos + n_neg
    if autonomous == 0:
        return math.inf if n_cor > 0 else 0.0
    return n_cor / autonomous


def alpha_correction_frequency(n_pos: int, n_neg: int, n_cor: int) -> float:
    """AIA (paper Eq. 2): 1.5 if F_cor < 0.1, 1.2 if F_cor < 0.3, else 0.8.

    Rare corrections are informative and get more weight; frequent ones are likely noisy.
    """
    frequency = correction_frequency(n_pos, n_neg, n_cor)
    if frequency < 0.1:
        return 1.5
    if frequency < 0.3:
        return 1.2
    return 0.8


def feedback_counts(
    feedback: np.ndarray, source: np.ndarray, count_demos: bool = False
) -> tuple[int, int, int]:
    """(N_pos, N_neg, N_cor) of one episode's labels as recorded (before delay compensation).

    ``count_demos`` counts demonstration steps as good too, as CEILing does.
    """
    feedback, source = np.asarray(feedback), np.asarray(source)
    counted = source == Source.AGENT
    if count_demos:
        counted |= source == Source.DEMO
    return (
        int(np.sum(counted & (feedback == Feedback.GOOD))),
        int(np.sum(counted & (feedback == Feedback.BAD))),
        int(np.sum(feedback == Feedback.CORRECTION)),
    )


def step_weights(feedback: np.ndarray, alpha: float) -> np.ndarray:
    """float32 weight per step: good 1, bad 0, correction ``alpha``, idle 0."""
    feedback = np.asarray(feedback)
    known = np.isin(feedback, [label.value for label in Feedback])
    if not known.all():
        raise ValueError(f"unknown feedback labels: {sorted(set(feedback[~known].tolist()))}")
    per_label = np.zeros(len(Feedback), np.float32)
    per_label[Feedback.GOOD] = 1.0
    per_label[Feedback.CORRECTION] = alpha
    return per_label[feedback.astype(np.int64)]


def sirius_downweight(
    weights: np.ndarray,
    source: np.ndarray,
    n: int = SIRIUS_PRE_INTERVENTION_STEPS,
    factor: float = SIRIUS_PRE_INTERVENTION_FACTOR,
) -> np.ndarray:
    """New float32 weights with the agent steps just before each take-over multiplied by ``factor``.

    As Sirius does: the agent was already going wrong when the teacher stepped in. A take-over
    is the first step of a run of teacher steps; up to ``n`` agent steps before it are affected,
    stopping early at a non-agent step or the start of the episode.
    """
    if n < 0:
        raise ValueError(f"pre-intervention window needs n >= 0, got {n}")
    out = np.array(weights, dtype=np.float32)
    source = np.asarray(source)
    if out.shape != source.shape:
        raise ValueError(f"weights have shape {out.shape}, source {source.shape}")
    is_teacher = source == Source.TEACHER
    takeovers = np.flatnonzero(is_teacher & ~np.r_[False, is_teacher[:-1]])
    for takeover in takeovers:
        step = takeover - 1
        while step >= max(takeover - n, 0) and source[step] == Source.AGENT:
            out[step] *= factor
            step -= 1
    return out


def _check_counts(*counts: int) -> None:
    if any(count < 0 for count in counts):
        raise ValueError(f"counts must be >= 0, got {counts}")
