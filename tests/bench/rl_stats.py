"""The estimators of rliable (Agarwal et al. 2021, "Deep Reinforcement Learning at the Edge of the
Statistical Precipice") in numpy and scipy, for the benchmark's report.

Scores come per task: a sequence of 1-D arrays, one per task, one value per run (seed); tasks may
have different numbers of runs. Every aggregate statistic also takes arrays with leading batch
dimensions (shape ``(..., runs)``, the same batch shape for every task) and returns that batch
shape, which is how the bootstrap evaluates all its resamples at once.

- ``aggregate_iqm``: the interquartile mean of the pooled scores of every task
  (``scipy.stats.trim_mean(pooled, 0.25)``: sort, drop ``int(0.25 * n)`` from each end, mean of
  the rest), rliable's ``aggregate_iqm``;
- ``aggregate_mean``: the mean over tasks of each task's mean over runs (rliable's
  ``aggregate_mean``; the pooled mean when every task has the same number of runs);
- ``probability_of_improvement``: P(X > Y), per task the Mann-Whitney statistic U / (n m) (the
  fraction of pairs (x, y) with x > y, a tie counting 0.5), averaged over tasks;
- ``stratified_bootstrap_ci``: a percentile confidence interval from resampling the runs with
  replacement within each task, independently per task (and per group, for P(X > Y)), with a
  seeded ``numpy.random.Generator`` so that the same inputs give the same interval;
- ``standard_error``: the sample standard deviation (ddof 1) over runs divided by sqrt(n), the
  band for learning curves.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

DEFAULT_RESAMPLES = 2000
DEFAULT_CONFIDENCE = 0.95

TaskScores = Sequence[np.ndarray] | Sequence[Sequence[float]]


@dataclass(frozen=True)
class Interval:
    """A point estimate and its confidence interval [low, high]."""

    estimate: float
    low: float
    high: float

    def contains(self, value: float) -> bool:
        return self.low <= value <= self.high


def _tasks(scores: TaskScores, name: str = "scores") -> list[np.ndarray]:
    """Per-task float arrays of shape (..., runs), checked: at least one task, one run each,
    finite values, one batch shape."""
    if isinstance(scores, np.ndarray) and scores.ndim == 1:
        raise ValueError(
            f"{name}: a sequence of per-task arrays is expected, got one 1-D array "
            "(wrap a single task's runs in a list)"
        )
    tasks = [np.asarray(task, dtype=np.float64) for task in scores]
    if not tasks:
        raise ValueError(f"{name}: no tasks")
    for index, task in enumerate(tasks):
        if task.ndim == 0 or task.shape[-1] == 0:
            raise ValueError(f"{name}: task {index} has no runs")
        if not np.all(np.isfinite(task)):
            raise ValueError(f"{name}: task {index} has a value that is not finite")
    batch = {task.shape[:-1] for task in tasks}
    if len(batch) > 1:
        raise ValueError(f"{name}: tasks have different batch shapes {sorted(batch)}")
    return tasks


def aggregate_iqm(scores: TaskScores) -> np.ndarray | float:
    """Interquartile mean of every task's runs pooled together (over the last axis)."""
    tasks = _tasks(scores)
    pooled = np.concatenate(tasks, axis=-1)
    result = stats.trim_mean(pooled, 0.25, axis=-1)
    return float(result) if np.ndim(result) == 0 else result


def aggregate_mean(scores: TaskScores) -> np.ndarray | float:
    """Mean over tasks of each task's mean over runs."""
    tasks = _tasks(scores)
    result = np.mean([task.mean(axis=-1) for task in tasks], axis=0)
    return float(result) if np.ndim(result) == 0 else result


def mann_whitney_u(x: np.ndarray, y: np.ndarray) -> np.ndarray | float:
    """U of X over Y: the number of pairs (x_i, y_j) with x_i > y_j, plus half the ties (over
    the last axes, with the same batch shape)."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    greater = x[..., :, None] > y[..., None, :]
    ties = x[..., :, None] == y[..., None, :]
    result = greater.sum(axis=(-2, -1)) + 0.5 * ties.sum(axis=(-2, -1))
    return float(result) if np.ndim(result) == 0 else result


def probability_of_improvement(
    scores_x: TaskScores, scores_y: TaskScores
) -> np.ndarray | float:
    """P(X > Y): per task U / (n m) of X's runs over Y's, averaged over tasks."""
    tasks_x, tasks_y = _tasks(scores_x, "scores_x"), _tasks(scores_y, "scores_y")
    if len(tasks_x) != len(tasks_y):
        raise ValueError(
            f"scores_x has {len(tasks_x)} tasks, scores_y {len(tasks_y)}: one pair per task"
        )
    per_task = [
        np.asarray(mann_whitney_u(x, y)) / (x.shape[-1] * y.shape[-1])
        for x, y in zip(tasks_x, tasks_y, strict=True)
    ]
    result = np.mean(per_task, axis=0)
    return float(result) if np.ndim(result) == 0 else result


def stratified_resample(
    tasks: Sequence[np.ndarray], resamples: int, rng: np.random.Generator
) -> list[np.ndarray]:
    """Each task's runs drawn with replacement, `resamples` times: shape (resamples, runs)."""
    drawn = []
    for task in tasks:
        runs = task.shape[-1]
        drawn.append(task[rng.integers(0, runs, size=(resamples, runs))])
    return drawn


def stratified_bootstrap_ci(
    statistic: Callable[..., np.ndarray | float],
    *groups: TaskScores,
    resamples: int = DEFAULT_RESAMPLES,
    confidence: float = DEFAULT_CONFIDENCE,
    seed: int = 0,
) -> Interval:
    """`statistic(*groups)` and its percentile bootstrap interval: each resample draws every
    task's runs with replacement, independently per task and per group (groups in order, tasks
    in order within each), `statistic` evaluated on all resamples at once."""
    if resamples < 1:
        raise ValueError(f"resamples: {resamples}, at least 1 is needed")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: {confidence} is not in (0, 1)")
    if not groups:
        raise ValueError("no scores to bootstrap")
    checked = [_tasks(group, f"group {index}") for index, group in enumerate(groups)]
    for index, tasks in enumerate(checked):
        if tasks[0].ndim != 1:
            raise ValueError(f"group {index}: per-task scores must be 1-D")
    estimate = float(statistic(*checked))
    rng = np.random.default_rng(seed)
    drawn = [stratified_resample(tasks, resamples, rng) for tasks in checked]
    values = np.asarray(statistic(*drawn), dtype=np.float64).reshape(resamples)
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(values, [tail, 100.0 - tail])
    return Interval(estimate, float(low), float(high))


def standard_error(values: np.ndarray, axis: int = 0) -> np.ndarray:
    """Sample standard deviation (ddof 1) over `axis` divided by sqrt(n); NaN where n is 1 (no
    spread can be estimated from one run)."""
    values = np.asarray(values, dtype=np.float64)
    runs = values.shape[axis]
    if runs == 0:
        raise ValueError("standard_error: no runs")
    if runs == 1:
        shape = tuple(n for i, n in enumerate(values.shape) if i != axis % values.ndim)
        return np.full(shape, np.nan)
    return values.std(axis=axis, ddof=1) / np.sqrt(runs)
