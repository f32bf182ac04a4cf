"""Environment seeds by purpose, so evaluation never replays a scene used for training.

Demonstrations use the seeds the user asks for (``--seed S`` gives S, S+1, ...). Teaching
episodes and evaluation episodes draw from their own ranges, far above any demonstration seed a
person types; a checkpoint records its training seeds and evaluation refuses any overlap.
"""

from __future__ import annotations

TEACH_BASE = 1_000_000_000
EVAL_BASE = 2_000_000_000
RANGE = 100_000_000


def teach_seed(session_seed: int, index: int) -> int:
    return TEACH_BASE + (session_seed * 100_000 + index) % RANGE


def eval_seed(seed: int, index: int) -> int:
    return EVAL_BASE + (seed * 100_000 + index) % RANGE
