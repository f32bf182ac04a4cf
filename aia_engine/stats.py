"""Small statistics used in reports: binomial intervals, means with intervals over seeds."""

from __future__ import annotations

import math

import numpy as np

Z95 = 1.959964


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """95% Wilson score interval for a success rate (well behaved at 0% and 100%)."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (lo, hi)


# Student's t, two-sided 95%, by degrees of freedom (few seeds need it: z would be too narrow).
T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
       9: 2.262, 10: 2.228, 15: 2.131, 20: 2.086, 30: 2.042}


def t95(df: int) -> float:
    """Critical value for ``df`` degrees of freedom, rounded toward the wider interval."""
    return T95[max(k for k in T95 if k <= max(df, 1))]


def mean_interval(values, spread_floor: float = 0.0) -> tuple[float, float, float]:
    """Mean and 95% t interval of the mean, the values' spread taken as at least
    ``spread_floor``; a single value has a zero-width interval."""
    v = np.asarray(values, dtype=float)
    mean = float(v.mean())
    if len(v) < 2:
        return mean, mean, mean
    half = t95(len(v) - 1) * max(float(v.std(ddof=1)), spread_floor) / math.sqrt(len(v))
    return mean, mean - half, mean + half


def rate_se(rate: float, n: int) -> float:
    """Standard error of one run's success rate over ``n`` episodes, with one success and one
    failure added (Agresti-Caffo), so a rate of 0% or 100% still has an error."""
    p = (rate * n + 1) / (n + 2)
    return math.sqrt(p * (1 - p) / (n + 2))


def rate_difference_se(a: float, n_a: int, b: float, n_b: int) -> float:
    """Standard error of one run's difference of two success rates ``a - b`` over ``n_a`` and
    ``n_b`` episodes (``rate_se`` of each)."""
    return math.hypot(rate_se(a, n_a), rate_se(b, n_b))


def _rms(values) -> float:
    values = list(values)
    return math.sqrt(float(np.mean(np.square(values)))) if values else 0.0


def paired_interval(differences, standard_errors) -> tuple[float, float, float]:
    """Mean and 95% t interval of per-seed differences whose spread is taken as at least the
    seeds' own sampling error (root mean square of ``standard_errors``): a few seeds that agree
    by chance (+4 and +4 over 50 episodes each) would otherwise give a zero-width interval and
    a confident verdict. A single seed has a zero-width interval (no verdict is drawn from it)."""
    return mean_interval(differences, _rms(standard_errors))


def clipped_interval(values, episodes=()) -> tuple[float, float, float]:
    """``mean_interval`` of rates, the interval kept within 0..1 (a t interval over few seeds
    easily runs past both ends). Given each seed's evaluation ``episodes``, the spread is at
    least the seeds' own sampling error (root mean square of ``rate_se``), so seeds that agree
    by chance (2% and 2%) do not read as a zero-width interval."""
    floor = _rms(rate_se(v, n) for v, n in zip(values, episodes, strict=True)) if episodes else 0.0
    mean, lo, hi = mean_interval(values, floor)
    return mean, max(0.0, lo), min(1.0, hi)
