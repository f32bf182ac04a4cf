"""`aia bench pretrain`'s measurement: one long run scores every shorter budget, point by point."""

import pytest

from aia_engine.bench import retrain
from conftest import make_episode


@pytest.fixture
def two_demos(monkeypatch):
    """Two small synthetic demonstrations stand in for the oracle's (one batch per epoch)."""
    monkeypatch.setattr(retrain, "record", lambda task, seeds, perturb: [make_episode(12, seed=s) for s in range(2)])


def test_each_point_is_reported_as_scored_and_the_budgets_pair_n_with_2n(two_demos):
    points = []
    r = retrain.measure_pretrain("push_button", updates=2, long_factor=2, every=1, on_point=points.append)
    assert [p["updates"] for p in points] == [1, 2, 3, 4]
    assert [p["seconds"] for p in points] == sorted(p["seconds"] for p in points)
    assert r["curve"] == points
    assert [(b["updates"], b["twice"]) for b in r["budgets"]] == [(1, 2), (2, 4)]
    by_updates = {p["updates"]: p["val_loss"] for p in points}
    assert r["budgets"][1]["ratio"] == by_updates[2] / by_updates[4]
    assert r["short_vs_long"] == by_updates[2] / by_updates[4]
    assert (r["runs"]["short"]["updates"], r["runs"]["long"]["updates"]) == (2, 4)
