"""Seeded placement of objects over the workspace (about 30 x 30 cm, as in RLBench)."""

from __future__ import annotations

import numpy as np

WORKSPACE_CENTRE = np.array([0.5, 0.0])
WORKSPACE_HALF = 0.15


def scatter(
    rng: np.random.Generator,
    n: int,
    min_distance: float,
    centre=WORKSPACE_CENTRE,
    half: float = WORKSPACE_HALF,
) -> list[np.ndarray]:
    """``n`` xy positions in the square around ``centre``, pairwise ``min_distance`` apart."""
    for _ in range(1000):
        points = [np.asarray(centre) + rng.uniform(-half, half, size=2) for _ in range(n)]
        if all(
            np.linalg.norm(a - b) >= min_distance
            for i, a in enumerate(points)
            for b in points[i + 1 :]
        ):
            return points
    raise RuntimeError(f"could not place {n} objects {min_distance} m apart")
