"""How far a long phase (demonstrations, training, evaluation) has come and how long it has left.

The estimate is the rate so far: the units done since the phase began in this process (a
resumed phase does not count the units an earlier run did) over the time they took.
"""

from __future__ import annotations

import time
from collections.abc import Callable


def eta_seconds(done: int, total: int, done_at_start: int, elapsed: float) -> float | None:
    """Seconds left at the rate so far; None before the first unit of this run is done."""
    finished = done - done_at_start
    if finished <= 0 or elapsed <= 0 or total <= 0:
        return None
    return max(0, total - done) * elapsed / finished


class PhaseClock:
    """The progress fields of one phase: ``done``, ``total``, ``fraction``, ``eta_s``, ``elapsed_s``.

    The first ``report`` sets where this run started unless ``done_at_start`` is given (a
    phase that may resume part-way reports its count at once, before any new unit).
    """

    def __init__(self, total: int, done_at_start: int | None = 0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.total, self.clock = int(total), clock
        self.started = clock()
        self.done_at_start = done_at_start
        self.done = done_at_start or 0

    def report(self, done: int) -> dict:
        if self.done_at_start is None:
            self.done_at_start, self.started = done, self.clock()
        self.done = done
        return self.fields()

    def fields(self) -> dict:
        elapsed = self.clock() - self.started
        eta = eta_seconds(self.done, self.total, self.done_at_start or 0, elapsed)
        return {
            "done": self.done, "total": self.total,
            "fraction": round(min(1.0, self.done / self.total), 4) if self.total > 0 else None,
            "eta_s": round(eta, 1) if eta is not None else None,
            "elapsed_s": round(elapsed, 1),
        }
