"""rl_stats against hand-computed cases (the hand computation in the comments) and properties."""

from __future__ import annotations

import numpy as np
import pytest
import rl_stats
from rl_stats import (
    aggregate_iqm,
    aggregate_mean,
    mann_whitney_u,
    probability_of_improvement,
    standard_error,
    stratified_bootstrap_ci,
)
from scipy import stats


def test_iqm_by_hand():
    # 8 values: int(0.25 * 8) = 2 cut from each end of 1..8, leaving 3, 4, 5, 6: mean 4.5.
    assert aggregate_iqm([np.arange(1.0, 9.0)]) == 4.5
    # 5 values, unsorted: sorted 0, 1, 2, 3, 10; int(1.25) = 1 cut from each end: (1+2+3)/3 = 2,
    # so the outlier 10 does not count (the mean would be 3.2).
    assert aggregate_iqm([[10.0, 0.0, 1.0, 2.0, 3.0]]) == 2.0
    # 3 values: int(0.75) = 0 cut, the plain mean (1 + 2 + 6) / 3 = 3.
    assert aggregate_iqm([[6.0, 1.0, 2.0]]) == 3.0
    # Pooled over tasks, not averaged per task: 0, 0, 0, 0 and 4, 8 pool to 0, 0, 0, 0, 4, 8;
    # int(1.5) = 1 cut from each end leaves 0, 0, 0, 4: mean 1 (per-task IQMs 0 and 6 would
    # average 3).
    assert aggregate_iqm([[0.0, 0.0, 0.0, 0.0], [4.0, 8.0]]) == 1.0


def test_iqm_is_scipys_trim_mean_of_the_pooled_scores():
    rng = np.random.default_rng(7)
    tasks = [rng.normal(size=n) for n in (5, 3, 9)]
    pooled = np.concatenate(tasks)
    assert aggregate_iqm(tasks) == pytest.approx(stats.trim_mean(pooled, 0.25))
    # Batched: each row of a (2, runs) array is one resample.
    batched = [np.stack([t, t[::-1] * 2]) for t in tasks]
    np.testing.assert_allclose(
        aggregate_iqm(batched),
        [stats.trim_mean(pooled, 0.25), stats.trim_mean(2 * pooled, 0.25)],
    )


def test_mean_is_the_mean_over_tasks_of_each_tasks_mean():
    # Task means 2 (of 1, 3) and 10 (of 10, 10, 10, 10): (2 + 10) / 2 = 6; the pooled mean of
    # the six values would be 44 / 6.
    assert aggregate_mean([[1.0, 3.0], [10.0, 10.0, 10.0, 10.0]]) == 6.0
    assert aggregate_mean([[2.0, 4.0, 9.0]]) == 5.0


def test_mann_whitney_u_by_hand_with_ties():
    # x = 1, 2, 3 against y = 0, 2, 5: 1 beats 0 (1); 2 beats 0 and ties 2 (1.5); 3 beats 0 and
    # 2 (2). U = 4.5 of 9 pairs, P(X > Y) = 0.5.
    x, y = np.array([1.0, 2.0, 3.0]), np.array([0.0, 2.0, 5.0])
    assert mann_whitney_u(x, y) == 4.5
    assert mann_whitney_u(y, x) == 4.5  # U(x, y) + U(y, x) = n m
    assert probability_of_improvement([x], [y]) == 0.5
    # Against 0, 0: every pair is a win, U = 6 of 6.
    assert probability_of_improvement([x], [[0.0, 0.0]]) == 1.0
    # All ties: 0.5 each.
    assert probability_of_improvement([[4.0, 4.0]], [[4.0]]) == 0.5
    # scipy's U statistic is the same count.
    rng = np.random.default_rng(3)
    a, b = rng.integers(0, 4, 7).astype(float), rng.integers(0, 4, 5).astype(float)
    assert mann_whitney_u(a, b) == stats.mannwhitneyu(a, b).statistic


def test_probability_of_improvement_averages_tasks():
    # Task 1: x = 5 against y = 1, 2: both pairs wins, 2 / 2 = 1. Task 2: x = 0, 3 against
    # y = 3, 4: pairs (0, 3) 0, (0, 4) 0, (3, 3) a tie 0.5, (3, 4) 0: 0.5 / 4 = 0.125.
    # Mean over tasks (not over the 6 pairs pooled): (1 + 0.125) / 2 = 0.5625.
    value = probability_of_improvement([[5.0], [0.0, 3.0]], [[1.0, 2.0], [3.0, 4.0]])
    assert value == pytest.approx(0.5625)
    with pytest.raises(ValueError, match="one pair per task"):
        probability_of_improvement([[1.0]], [[1.0], [2.0]])


def test_a_shift_moves_probability_of_improvement_to_one():
    rng = np.random.default_rng(11)
    x, y = (
        [rng.normal(size=5), rng.normal(size=4)],
        [rng.normal(size=6), rng.normal(size=5)],
    )
    shift = max(np.ptp(np.concatenate([*x, *y])), 1.0) + 1.0
    shifted = [task + shift for task in x]
    assert probability_of_improvement(shifted, y) == 1.0
    assert probability_of_improvement(y, shifted) == 0.0
    interval = stratified_bootstrap_ci(probability_of_improvement, shifted, y)
    assert (interval.estimate, interval.low, interval.high) == (1.0, 1.0, 1.0)


def test_bootstrap_degenerate_cases_by_hand():
    # Every run the same: every resample is the same, the interval is the point.
    same = stratified_bootstrap_ci(aggregate_mean, [[7.0, 7.0, 7.0]])
    assert (same.estimate, same.low, same.high) == (7.0, 7.0, 7.0)
    # Two tasks, constant within each: a stratified resample keeps three 0s and three 1s, so
    # the pooled IQM (0, 0, 0, 1, 1, 1 -> cut one each end -> 0, 0, 1, 1 -> 0.5) never moves.
    # A bootstrap that pooled the runs before resampling would draw 0s and 1s in any mix.
    stratified = stratified_bootstrap_ci(
        aggregate_iqm, [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]
    )
    assert (stratified.estimate, stratified.low, stratified.high) == (0.5, 0.5, 0.5)
    # One task of two runs 0 and 1: a resample's mean is 0 (both draws 0, probability 1/4),
    # 0.5 (1/2) or 1 (1/4). With 2000 resamples ~500 are 0 and ~500 are 1, far more than the
    # 2.5 % (50) in each tail, so the percentile interval is exactly [0, 1].
    two = stratified_bootstrap_ci(aggregate_mean, [[0.0, 1.0]])
    assert (two.estimate, two.low, two.high) == (0.5, 0.0, 1.0)


def test_bootstrap_resamples_within_each_task_independently():
    rng = np.random.default_rng(0)
    tasks = [np.array([0.0, 1.0, 2.0]), np.array([10.0, 20.0])]
    drawn = rl_stats.stratified_resample(tasks, 500, rng)
    assert [d.shape for d in drawn] == [(500, 3), (500, 2)]
    # Each task's resamples hold only its own values, drawn with replacement (repeats occur).
    assert set(np.unique(drawn[0])) == {0.0, 1.0, 2.0}
    assert set(np.unique(drawn[1])) == {10.0, 20.0}
    assert any(len(set(row)) < 3 for row in drawn[0])
    # Independently: task 2's first draw is not a function of task 1's.
    first = drawn[0][:, 0]
    assert len({(a, b) for a, b in zip(first, drawn[1][:, 0], strict=True)}) == 6


def test_bootstrap_is_reproducible_and_the_seed_matters():
    rng = np.random.default_rng(5)
    tasks = [rng.normal(size=6), rng.normal(size=4)]
    first = stratified_bootstrap_ci(aggregate_iqm, tasks, seed=1)
    assert stratified_bootstrap_ci(aggregate_iqm, tasks, seed=1) == first
    assert stratified_bootstrap_ci(aggregate_iqm, tasks, seed=2) != first
    # A wider confidence gives a wider interval from the same resamples.
    wide = stratified_bootstrap_ci(aggregate_iqm, tasks, seed=1, confidence=0.99)
    assert wide.low <= first.low and wide.high >= first.high


@pytest.mark.parametrize("seed", range(5))
def test_interval_contains_the_point_estimate(seed):
    rng = np.random.default_rng(100 + seed)
    x = [rng.normal(loc, 1.0, size=n) for loc, n in ((0.0, 5), (2.0, 7), (-1.0, 10))]
    y = [rng.normal(loc, 1.0, size=n) for loc, n in ((0.5, 5), (1.0, 6), (0.0, 10))]
    for statistic, groups in (
        (aggregate_iqm, (x,)),
        (aggregate_mean, (x,)),
        (probability_of_improvement, (x, y)),
    ):
        interval = stratified_bootstrap_ci(statistic, *groups, seed=seed)
        assert interval.contains(interval.estimate), (statistic.__name__, interval)
        assert interval.low < interval.high
    # The mean's interval lies within the range of the data.
    interval = stratified_bootstrap_ci(aggregate_mean, x, seed=seed)
    assert min(map(min, x)) <= interval.low and interval.high <= max(map(max, x))


def test_the_interval_narrows_with_more_runs():
    rng = np.random.default_rng(9)
    few = stratified_bootstrap_ci(aggregate_mean, [rng.normal(size=5)])
    many = stratified_bootstrap_ci(aggregate_mean, [rng.normal(size=500)])
    assert many.high - many.low < (few.high - few.low) / 3


def test_standard_error_by_hand():
    # Columns 1, 3 and 2, 6: sample std (ddof 1) sqrt(2) and sqrt(8), over sqrt(2): 1 and 2.
    np.testing.assert_allclose(
        standard_error(np.array([[1.0, 2.0], [3.0, 6.0]])), [1.0, 2.0]
    )
    # 2, 4, 4, 4, 5, 5, 7, 9: mean 5, squares sum 32, sample variance 32 / 7, / 8 runs.
    values = np.array([2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0])
    assert standard_error(values) == pytest.approx(np.sqrt(32 / 7 / 8))
    # One run: no spread to estimate.
    assert np.isnan(standard_error(np.array([[1.0, 2.0]]))).all()
    assert standard_error(np.ones((3, 4)), axis=1).tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: aggregate_iqm([]), "no tasks"),
        (lambda: aggregate_iqm([[1.0], []]), "task 1 has no runs"),
        (
            lambda: aggregate_mean([[1.0, np.nan]]),
            "task 0 has a value that is not finite",
        ),
        (lambda: aggregate_iqm(np.array([1.0, 2.0])), "sequence of per-task arrays"),
        (
            lambda: stratified_bootstrap_ci(aggregate_mean, [[1.0]], resamples=0),
            "resamples: 0",
        ),
        (
            lambda: stratified_bootstrap_ci(aggregate_mean, [[1.0]], confidence=1.0),
            "confidence: 1.0",
        ),
        (lambda: standard_error(np.zeros((0, 3))), "no runs"),
    ],
    ids=[
        "no-tasks",
        "empty-task",
        "nan",
        "one-array",
        "resamples",
        "confidence",
        "sem",
    ],
)
def test_bad_input_is_a_clear_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()
