"""Evaluation: the oracle as a policy scores 100%, seeds stay disjoint, workers agree."""

import pytest

from aia_engine.data.seeds import eval_seed
from aia_engine.policy.evaluate import SeedClashError, evaluate
from aia_engine.stats import mean_interval, wilson_interval


def test_oracle_as_policy_reaches_every_stage():
    report = evaluate("push_button", None, episodes=3, seed=0, workers=1)
    assert report.success_rate == 1.0
    assert report.stage_rates == [1.0, 1.0, 1.0]
    assert [o.seed for o in report.outcomes] == [eval_seed(0, i) for i in range(3)]


def test_two_workers_give_the_same_outcomes_in_seed_order():
    one = evaluate("push_button", None, episodes=4, seed=3, workers=1)
    two = evaluate("push_button", None, episodes=4, seed=3, workers=2)
    assert [o.__dict__ for o in one.outcomes] == [o.__dict__ for o in two.outcomes]


def test_evaluation_refuses_training_seeds():
    with pytest.raises(SeedClashError, match="were used for training"):
        evaluate("push_button", None, episodes=2, seed=0, exclude_seeds={eval_seed(0, 1)})


def test_wilson_interval_edges():
    lo, hi = wilson_interval(0, 50)
    assert lo == 0.0 and 0.05 < hi < 0.09
    lo, hi = wilson_interval(50, 50)
    assert hi == 1.0 and 0.91 < lo < 0.95
    lo, hi = wilson_interval(25, 50)
    assert lo < 0.5 < hi and abs((0.5 - lo) - (hi - 0.5)) < 1e-9


def test_mean_interval_uses_t_for_few_seeds():
    mean, lo, hi = mean_interval([0.2, 0.4, 0.6])
    assert mean == pytest.approx(0.4)
    assert hi - mean == pytest.approx(4.303 * 0.2 / 3**0.5)
