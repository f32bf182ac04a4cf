"""Per-step labels: who acted (source) and what the teacher said about it (feedback).

Training weights follow from them: good 1, bad 0, correction alpha; idle steps (the teacher
holds control without commanding anything) are not training data.
"""

from __future__ import annotations

from enum import IntEnum


class Source(IntEnum):
    DEMO = 0
    AGENT = 1
    TEACHER = 2


class Feedback(IntEnum):
    GOOD = 0
    BAD = 1
    CORRECTION = 2
    IDLE = 3
