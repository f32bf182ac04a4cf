"""Timing for the benchmarks in bench/: medians over repeated runs, run side by side."""

from __future__ import annotations

import statistics
import time


def interleaved_medians(runs: list, repeats: int) -> list[float]:
    """Median seconds of each run, timed in turn within every repeat, so that a machine whose
    load changes while it runs slows each of them alike."""
    for run in runs:
        run()
    times = [[] for _ in runs]
    for _ in range(repeats):
        for run, spent in zip(runs, times):
            start = time.perf_counter()
            run()
            spent.append(time.perf_counter() - start)
    return [statistics.median(spent) for spent in times]
