"""Evaluation: the oracle as a policy scores 100%, seeds stay disjoint, workers agree."""

import pytest

from aia_engine import limits
from aia_engine.data.seeds import eval_seed
from aia_engine.policy.evaluate import SeedClashError, evaluate, worker_count
from aia_engine.stats import (
    clipped_interval,
    mean_interval,
    paired_interval,
    rate_difference_se,
    rate_se,
    wilson_interval,
)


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


def test_a_rate_difference_has_an_error_even_at_0_and_100_percent():
    # 0 of 48 and 48 of 48, one success and one failure added to each: 1/50 and 49/50.
    assert rate_difference_se(0.0, 48, 1.0, 48) == pytest.approx((2 * 0.02 * 0.98 / 50) ** 0.5)
    assert rate_difference_se(0.5, 48, 0.5, 48) == pytest.approx((2 * 0.25 / 50) ** 0.5)


def test_paired_interval_is_no_narrower_than_the_seeds_sampling_error():
    # Two seeds that agree by chance: the spread is the root mean square of their errors.
    mean, lo, hi = paired_interval([0.04, 0.04], [0.1, 0.1])
    assert mean == pytest.approx(0.04) and hi - mean == pytest.approx(12.706 * 0.1 / 2**0.5)
    assert mean - lo == pytest.approx(hi - mean)
    # Seeds that spread more than their errors: the plain t interval.
    assert paired_interval([0.1, 0.3], [0.01, 0.03]) == pytest.approx(mean_interval([0.1, 0.3]))
    # One seed: no interval to draw a verdict from.
    assert paired_interval([0.2], [0.05]) == (0.2, 0.2, 0.2)


def test_a_rate_over_seeds_that_agree_by_chance_keeps_its_sampling_error():
    # 1 of 48 at both seeds: (1 + 1) / 50 = 0.04 with one success and one failure added.
    se = (0.04 * 0.96 / 50) ** 0.5
    assert rate_se(1 / 48, 48) == pytest.approx(se)
    mean, lo, hi = clipped_interval([1 / 48, 1 / 48], [48, 48])
    assert mean == pytest.approx(1 / 48) and lo == 0.0  # clipped at 0
    assert hi == pytest.approx(1 / 48 + 12.706 * se / 2**0.5)
    # Without episode counts, and where seeds spread more than their errors: the plain interval.
    assert clipped_interval([1 / 48, 1 / 48]) == pytest.approx((1 / 48,) * 3)
    assert clipped_interval([0.5, 0.7, 0.6], [50, 50, 50]) == pytest.approx(
        (0.6, 0.6 - 4.303 * 0.1 / 3**0.5, 0.6 + 4.303 * 0.1 / 3**0.5))
    with pytest.raises(ValueError):
        clipped_interval([0.2, 0.4], [50])


def test_workers_never_exceed_the_episodes_nor_the_bound():
    assert worker_count(8, 1) == 1
    assert worker_count(8, 3) == 3
    assert worker_count(2, 50) == 2
    assert worker_count(1000, 10_000) == limits.MAX_WORKERS
    assert worker_count(0, 5) == 1


def test_eight_workers_for_one_episode_start_one(monkeypatch):
    """`aia eval --workers 8` with one episode runs it in this process: no pool is started."""
    import multiprocessing

    def no_pool(*args, **kwargs):
        raise AssertionError("a pool of workers was started for one episode")

    monkeypatch.setattr(multiprocessing.context.SpawnContext, "Pool", no_pool)
    report = evaluate("push_button", None, episodes=1, seed=0, workers=8)
    assert report.workers == 1 and report.episodes == 1


def test_evaluate_refuses_more_episodes_than_the_bound():
    with pytest.raises(ValueError, match=f"from 1 to {limits.MAX_EVAL_EPISODES}"):
        evaluate("push_button", None, episodes=limits.MAX_EVAL_EPISODES + 1)
