"""Statistics with uncertainty over a sweep's trials, on rliable (Agarwal et al., NeurIPS 2021).

Scores come as one array per stratum (a task): the runs (seeds) of that task. Intervals are 95%
percentile intervals of rliable's stratified bootstrap: every resample draws each task's runs again,
with replacement, from that task's own runs, so that tasks with more seeds weigh no more than their
share and a missing seed does not shift the strata. Aggregates are over all runs of all tasks: the mean
and the interquartile mean (IQM, rliable's aggregate_iqm: the mean of the middle 50%), and the
probability of improvement P(X > Y) (rliable: the Mann-Whitney statistic per task, ties counted half,
averaged over the tasks).

Every bootstrap owns a generator seeded from the caller's seed: rliable 1.2 draws its resampling
indices from NumPy's global generator, so `_Resampler` draws them from the bootstrap's own generator
instead (an override of that one method), and a report regenerated from the same trials is
byte-identical."""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

#: Bootstrap resamples per interval. rliable's default is 50,000; 2,000 keep a 95% percentile bound
#: within about 0.01 on success rates here and a report of a few hundred intervals under a minute.
REPS = 2000
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Interval:
    point: float
    low: float
    high: float

    def text(self, digits: int = 2) -> str:
        return f"{_num(self.point, digits)} [{_num(self.low, digits)}, {_num(self.high, digits)}]"


def _num(value: float, digits: int) -> str:
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if abs(value) >= 1000:
        return f"{value:.0f}"
    return f"{value:.{digits}f}"


def seed_of(*parts) -> int:
    """A stable seed from text (a claim and its group): the same on every machine and Python run."""
    return zlib.crc32("\x1f".join(map(str, parts)).encode())


def _resampler_class():
    from rliable import library

    class _Resampler(library.StratifiedIndependentBootstrap):
        """rliable's stratified independent bootstrap, drawing from its own seeded generator."""

        def _get_indices(self, num_runs, array_shape, strata_indices):
            return (self.generator.integers(0, num_runs, size=array_shape), *strata_indices)

    return _Resampler


def interval(strata: list[np.ndarray], statistic, seed: int, reps: int | None = None) -> Interval:
    """`statistic(*strata)` and its 95% stratified-bootstrap interval. Each stratum is a 1-D array of
    one task's runs (resampled within itself); `statistic` takes them all and returns a float.
    `reps` defaults to the module's REPS, read at the call (tests lower it)."""
    reps = REPS if reps is None else reps
    arrays = [np.asarray(s, dtype=float).reshape(-1, 1) for s in strata]
    if not arrays or any(a.shape[0] == 0 for a in arrays):
        raise ValueError("every stratum needs at least one run")
    point = float(statistic(*arrays))
    if all(a.shape[0] == 1 for a in arrays):  # nothing to resample: the interval is the point
        return Interval(point, point, point)
    resampler = _resampler_class()(*arrays, seed=np.random.default_rng(seed))
    with np.errstate(invalid="ignore"):
        bounds = resampler.conf_int(
            lambda *xs: np.array([statistic(*xs)]), reps=reps, size=CONFIDENCE, method="percentile"
        )
    low, high = float(bounds[0, 0]), float(bounds[1, 0])
    # Percentiles interpolate between resamples; between two infinite ones (never reached) that is nan.
    low = -math.inf if math.isnan(low) else low
    high = math.inf if math.isnan(high) else high
    return Interval(point, min(low, point), max(high, point))


def _balanced(strata) -> bool:
    return len({np.size(s) for s in strata}) <= 1


def mean(*strata: np.ndarray) -> float:
    """The mean of all runs; where the tasks (strata) have different numbers of runs (a later stage's
    seeds on some tasks), the mean of the task means, so that every task weighs the same."""
    if _balanced(strata):
        return float(np.mean(np.concatenate([np.ravel(s) for s in strata])))
    return float(np.mean([np.mean(s) for s in strata]))


def iqm(*strata: np.ndarray) -> float:
    """The interquartile mean of all runs: rliable's aggregate_iqm (SciPy's trim_mean, 25% cut off
    each end), computed here with a sort because the bootstrap calls it thousands of times. Where the
    tasks have different numbers of runs, each run weighs 1 / its task's runs and the middle half of
    the weight is averaged (every task weighs the same, as in `mean`)."""
    if _balanced(strata):
        values = np.sort(np.concatenate([np.ravel(s) for s in strata]))
        cut = int(0.25 * len(values))
        return float(np.mean(values[cut : len(values) - cut]))
    values = np.concatenate([np.ravel(s) for s in strata])
    weights = np.concatenate([np.full(np.size(s), 1.0 / np.size(s)) for s in strata])
    order = np.argsort(values, kind="stable")
    values, weights = values[order], weights[order] / weights.sum()
    upper = np.cumsum(weights)
    lower = upper - weights
    kept = np.clip(np.minimum(upper, 0.75) - np.maximum(lower, 0.25), 0.0, None)  # each run's mass inside
    return float(np.sum(values * kept) / np.sum(kept))


def _improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) of one task, ties counted half: rliable's probability_of_improvement (SciPy's
    Mann-Whitney U over n*m), computed here with NumPy for the same reason as `iqm`; values equal
    within floating-point rounding tie (a late success of 0.2 is 0.20000000000000004 from one run's
    evaluations and 0.19999999999999998 from another's)."""
    from raps.sweep.results import EQUAL_WITHIN

    x, y = np.ravel(x)[:, None], np.ravel(y)[None, :]
    tie = np.isclose(x, y, rtol=EQUAL_WITHIN, atol=EQUAL_WITHIN)
    return float(np.mean((x > y) & ~tie) + 0.5 * np.mean(tie))


def improvement(pairs: int):
    """P(left > right) averaged over tasks; the first `pairs` strata are the left side's tasks, the
    next `pairs` the right side's, in the same task order."""

    def statistic(*strata: np.ndarray) -> float:
        left, right = strata[:pairs], strata[pairs:]
        return float(np.mean([_improvement(x, y) for x, y in zip(left, right)]))

    return statistic


def difference(pairs: int, location=None):
    """Mean over tasks of (left's location - right's location) per task; strata as in `improvement`."""
    location = location or (lambda s: float(np.mean(s)))

    def statistic(*strata: np.ndarray) -> float:
        left, right = strata[:pairs], strata[pairs:]
        with np.errstate(invalid="ignore"):
            return float(np.mean([location(x) - location(y) for x, y in zip(left, right)]))

    return statistic


def task_interval(values: np.ndarray, seed: int, reps: int | None = None) -> Interval:
    """The mean of per-task values and its 95% percentile bootstrap interval over the tasks (each
    resample draws the tasks again with replacement, from a generator seeded by `seed`): for claims
    about how many tasks, where the tasks are the sample (rliable's task bootstrap, without the
    within-task resampling that needs several runs per task)."""
    reps = REPS if reps is None else reps
    values = np.asarray(values, dtype=float).ravel()
    if values.size == 0:
        raise ValueError("task_interval needs at least one task")
    point = float(values.mean())
    if values.size == 1:
        return Interval(point, point, point)
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, values.size, size=(reps, values.size))].mean(axis=1)
    alpha = (1.0 - CONFIDENCE) / 2
    low, high = np.quantile(means, [alpha, 1.0 - alpha])
    return Interval(point, min(float(low), point), max(float(high), point))
