"""Figures as the reports write them: "–" where a figure is not there (None)."""

from __future__ import annotations

import json


def percent(value) -> str:
    """0.4 -> "40%"."""
    return "–" if value is None else f"{value:.0%}"


def interval(bounds) -> str:
    """A (low, high) pair of rates as "20%–60%"."""
    lo, hi = bounds
    return "–" if lo is None else f"{lo:.0%}–{hi:.0%}"


def points(value: float) -> str:
    """A difference of rates in percentage points, signed: 0.3 -> "+30"; a difference that
    rounds to nothing is "+0", never "-0" (the mean of -0.18 and +0.18 in floating point)."""
    return f"{round(100 * value):+d}"


def number(value, digits: int = 2) -> str:
    """A float to ``digits`` decimals; a count as it is; a flag as yes or no."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def setting(value) -> str:
    """A setting's value: a float as short as it reads exactly, a list or table as JSON."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return number(value)
