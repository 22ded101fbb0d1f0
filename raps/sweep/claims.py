"""Claims of the paper that a sweep tests, in a form a machine can check, with their uncertainty.

```yaml
claims:
  - claim: Primitives beat raw actions on most tasks   # the paper's statement
    metric: late_success             # a trial metric (below; default late_success)
    left: {control: primitives}      # grid values that pick the trials of each side; a side may name
    op: ">"                          #   its own `metric`, and `right` may be a number
    right: {control: raw}
    over: task                       # compared per value of this axis (default: task, if an axis);
    holds: most                      #   all | most (more than half) | any | N (at least N) | 0.8 (share)
```
`op` is one of > >= < <= or ~ (equal within `tolerance`, default 0.1).

Every comparison is a statistic with a 95% stratified-bootstrap interval (`raps.sweep.stats`, on
rliable): side against side, the probability of improvement P(left op right) (ties half), decided
against 0.5; side against a number, the side's mean; `~`, the mean difference against the tolerance.
A comparison **holds** when its interval lies on the claim's side, **does not hold** when it lies on the
other side (a tie excluded from a strict claim counts there), and is **inconclusive** otherwise. Per
group (`over`), the claim holds when at least the `holds` number of groups hold, does not hold when
too few could (holding plus inconclusive plus untested), and is inconclusive in between. Each result
also gives the aggregates over all cells it compares (tasks x seeds): mean and IQM of each side with
intervals and the overall probability of improvement. A group whose sides both never reached a
threshold (time to it: inf) is not tested. A grid axis with several values that the claim pins on
neither side (algo, under a claim about control) is compared value by value: each value's trials are
a cell of their own, never more runs of one cell.

Claims about how many tasks (`across: task`, the 50-task figure's "solve or make progress on N tasks",
over the tasks where the sweep runs every side): each task's value is the mean of its runs' metric (for
the 0/1 metrics progress and solved, the share of its runs that did) over the seeds every task has (a
later stage's seeds on the tasks its first seed chose would bias the mean over tasks; they count in the
claims per task), the statistic is the mean over tasks (left minus right for two sides, paired by task)
with a 95% percentile bootstrap interval that resamples the tasks: the tasks are the sample, so a task
with one run counts as one task (`holds` and MIN_RUNS do not apply); decided against the number on the
right, or 0 for two sides.

Metrics (per trial, see `raps.sweep.results.trial_metrics`): late_success (mean eval success over the
last fifth of the budget), held (share of those evaluations at >= 0.5), trained_best_success (the best
evaluation after the first update), progress (1 if that is above 0), solved (1 if late_success >=
0.8), late_return, final_success,
best_success, final_return, best_return, untrained_success,
{env_steps,wall_time,cpu_time,updates}_to_{0.5,0.9}
(from the running mean of 3 evaluations after the first update; inf if never reached),
final_env_steps, final_wall_time, final_cpu_time, final_updates, min_cpu_share, mean_cpu_share,
first_unique_primitives and final_unique_primitives (the evaluation policy's unique primitives per
episode, at the first evaluation after the first update and at the last), min_final_usage (the least
used primitive's share of the final evaluation's calls), final_usage:<primitive>,
final_usage_rank:<primitive> (1 = most used; equal counts share their mean rank), and
<evaluation>_success for each post-training evaluation. A comparison without finished trials on a side
is not tested."""

from __future__ import annotations

import functools
import math
import operator
from dataclasses import dataclass, field

import numpy as np

from raps.sweep import fields, stats

OPS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le, "~": None}
CLAIM_KEYS = ("claim", "metric", "left", "op", "right", "tolerance", "over", "holds", "across")
METRICS = (
    "late_success", "held", "late_return", "untrained_success", "late_evaluations",
    "trained_best_success", "progress", "solved",
    "min_cpu_share", "mean_cpu_share",
    "final_success", "best_success", "final_return", "best_return",
    "final_env_steps", "final_wall_time", "final_cpu_time", "final_updates",
    "first_unique_primitives", "final_unique_primitives", "min_final_usage",
    *(f"{x}_to_{t}" for t in (0.5, 0.9) for x in ("env_steps", "wall_time", "cpu_time", "updates")),
)  # fmt: skip
PREFIXED = ("final_usage:", "final_usage_rank:")


HOLDS, NOT_HOLDS, INCONCLUSIVE, NOT_TESTED = "holds", "does not hold", "inconclusive", "not tested"
#: How a claim's test says that it compares an axis it does not pin value by value.
SPLIT_MARK = "compared cell by cell"
#: The metric a claim compares unless it names one.
DEFAULT_METRIC = "late_success"
#: Trials whose CPU share (CPU time per CPU held over wall-clock) fell below this are left out of
#: claims on wall-clock metrics: a loaded CPU, not the method, made them slow.
LOW_CPU_SHARE = 0.8
#: Runs a side needs in every compared cell for a decided verdict: a bootstrap over one run per cell
#: has no seed-to-seed spread to resample, so its interval is a point and would decide from one run.
MIN_RUNS = 2


def cpu_share(record) -> float | None:
    """The run's CPU time per CPU held over its wall-clock (from its last metrics row), or the mean of
    its logged per-interval shares; None where the run logs neither."""
    from raps.sweep.results import _float

    if not record.rows:
        return None
    cpu, wall = _float(record.rows[-1].get("cpu_time")), _float(record.rows[-1].get("wall_time"))
    if cpu is not None and wall:
        return cpu / wall
    shares = [v for v in (_float(r.get("cpu_share")) for r in record.rows) if v is not None]
    return sum(shares) / len(shares) if shares else None


def _wall_clock(metric: str) -> bool:
    return metric.startswith(("wall_time_to_", "final_wall_time"))


@dataclass
class ClaimResult:
    claim: str
    test: str
    statistic: str
    """The statistic the verdict rests on with its 95% interval, and the aggregates of each side."""
    runs: str
    """How many runs stand behind each side (and over how many cells)."""
    holds: str
    """holds, does not hold, inconclusive, or not tested (no finished trials to compare)."""
    details: list[str] = field(default_factory=list)
    """One line per compared group (task): its statistic, interval, runs and verdict."""


def _check_metric(metric, evaluations, where: str) -> None:
    names = {f"{e.name}_success" for e in evaluations}
    if not isinstance(metric, str) or not (
        metric in METRICS or metric in names or (metric.startswith(PREFIXED) and metric.split(":", 1)[1])
    ):
        raise ValueError(
            f"{where}: unknown metric {metric!r}; metrics: {list(METRICS) + sorted(names)} or "
            f"final_usage:<primitive>, final_usage_rank:<primitive>"
        )


def _check_side(side, exp, where: str) -> None:
    if isinstance(side, (int, float)) and not isinstance(side, bool):
        return
    if not isinstance(side, dict):
        raise ValueError(f"{where} must be a number or a mapping of grid values, got {side!r}")
    for axis, value in side.items():
        if axis == "metric":
            _check_metric(value, exp.evaluations, f"{where}.metric")
            continue
        if axis not in exp.grid:
            raise ValueError(f"{where} names {axis!r}, not a grid axis; axes: {exp.axes}")
        if fields.check_axis_value(axis, value) not in exp.grid[axis]:
            raise ValueError(f"{where}: {axis}={value!r} is not in the grid: {exp.grid[axis]}")


def _check_holds(holds, where: str) -> None:
    if holds in ("all", "most", "any"):
        return
    if isinstance(holds, bool) or not isinstance(holds, (int, float)) or holds <= 0:
        raise ValueError(
            f"{where}: holds must be all, most, any, a count >= 1 or a share in (0, 1], got {holds!r}"
        )
    if isinstance(holds, float) and holds > 1:
        raise ValueError(f"{where}: a share in holds must be at most 1, got {holds}")


def check_claims(exp) -> None:
    """Validate the experiment's claims against its grid (at load time, before anything runs)."""
    for i, claim in enumerate(exp.claims):
        where = f"claims[{i}]"
        if not isinstance(claim, dict):
            raise ValueError(f"{where} must be a mapping with keys {list(CLAIM_KEYS)}")
        unknown = [k for k in claim if k not in CLAIM_KEYS]
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {unknown}; allowed keys: {list(CLAIM_KEYS)}")
        if not isinstance(claim.get("claim"), str):
            raise ValueError(f"{where}: `claim` (the statement, as text) is required")
        _check_metric(claim.get("metric", DEFAULT_METRIC), exp.evaluations, f"{where}.metric")
        if claim.get("op") not in OPS:
            raise ValueError(f"{where}: op {claim.get('op')!r} is not allowed; choose one of {list(OPS)}")
        for side in ("left", "right"):
            if side not in claim:
                raise ValueError(f"{where}: `{side}` is required")
            _check_side(claim[side], exp, f"{where}.{side}")
        if "across" in claim:
            _check_across(claim, exp, where)
            continue
        over = _over(claim, exp.axes)
        if over is not None and over not in exp.grid:
            raise ValueError(f"{where}: over={over!r} is not a grid axis; axes: {exp.axes}")
        _check_holds(claim.get("holds", "most"), where)
        tolerance = claim.get("tolerance", 0.1)
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or tolerance < 0:
            raise ValueError(f"{where}: tolerance must be a number >= 0, got {tolerance!r}")


def _check_across(claim: dict, exp, where: str) -> None:
    if claim["across"] != "task":
        raise ValueError(
            f"{where}: across must be 'task' (a claim about how many tasks), got {claim['across']!r}"
        )
    if "task" not in exp.grid:
        raise ValueError(f"{where}: across: task needs a task axis in the grid; axes: {exp.axes}")
    clash = [k for k in ("over", "holds") if k in claim]
    if clash:
        raise ValueError(
            f"{where}: {clash} do not apply to a claim across tasks (its statistic is the mean over tasks, "
            "decided by its interval); remove them"
        )
    if any(isinstance(s, dict) and "task" in s for s in (claim["left"], claim["right"])):
        raise ValueError(f"{where}: a claim across tasks cannot pick a task on a side")
    tolerance = claim.get("tolerance", 0.1)
    if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or tolerance < 0:
        raise ValueError(f"{where}: tolerance must be a number >= 0, got {tolerance!r}")


def _over(claim: dict, axes: list[str]) -> str | None:
    if "over" in claim:
        return claim["over"]
    sides = [s for s in (claim["left"], claim["right"]) if isinstance(s, dict)]
    return "task" if "task" in axes and not any("task" in s for s in sides) else None


def _needed(holds, n: int) -> int:
    if holds == "all":
        return n
    if holds == "most":
        return n // 2 + 1
    if holds == "any":
        return 1
    if isinstance(holds, float) and holds <= 1:
        return math.ceil(holds * n)
    return int(holds)


def _describe(side, metric: str) -> str:
    """`metric[axis=value, ...]` for a side of trials, the number itself for a constant."""
    if not isinstance(side, dict):
        return f"{side:g}"
    selectors = ", ".join(f"{k}={fields.plain(v)}" for k, v in side.items() if k != "metric")
    return f"{side.get('metric', metric)}[{selectors or 'all trials'}]"


def _values(
    side, default_metric: str, trials, group: dict, split: tuple[str, ...] = ()
) -> tuple[dict[str, list[float]], str]:
    """The side's metric per stratum over the finished trials matching its selectors and the group: one
    stratum per task ("" where task is no axis), and per value of each `split` axis (the cell axes the
    claim pins on neither side, `_split_axes`: their trials are different cells, never one cell's runs)."""
    from raps.sweep.results import param_text

    metric = side.get("metric", default_metric)
    selectors = {k: param_text(fields.plain(v)) for k, v in {**side, **group}.items() if k != "metric"}
    strata: dict[str, list[float]] = {}
    for params, m in trials:
        if metric in m and all(param_text(params.get(k)) == v for k, v in selectors.items()):
            key = param_text(params.get("task"))
            key += "".join(f" {a}={param_text(params.get(a))}" for a in split)
            strata.setdefault(key, []).append(m[metric])
    return strata, metric


def _split_axes(claim: dict, axes, grid: dict, replicates, over: str | None) -> tuple[str, ...]:
    """The grid axes with several values that a claim pins on neither side (nor groups by): comparing
    per value of each keeps, e.g., an unpinned algo axis from pooling Dreamer's, SAC's and PPO's runs
    into one cell whose spread is not a seed-to-seed one."""
    pinned = {k for side in (claim["left"], claim["right"]) if isinstance(side, dict) for k in side}
    return tuple(
        a
        for a in axes
        if a not in pinned and a not in replicates and a not in ("task", over) and len(grid.get(a, [])) > 1
    )


def _decide(low: float, high: float, op: str, target: float, tolerance: float) -> str:
    """holds when the interval lies on the claim's side of `target` (for `~`: within the tolerance),
    does not hold when it lies on the other side, otherwise inconclusive. An end within rounding error
    of the target is at it (a mean over tasks of 43 / 50 is 0.86)."""
    from raps.sweep.results import EQUAL_WITHIN

    low, high = (target if abs(x - target) < EQUAL_WITHIN else x for x in (low, high))
    if op == "~":
        if -tolerance <= low - target and high - target <= tolerance:
            return HOLDS
        return NOT_HOLDS if low - target > tolerance or high - target < -tolerance else INCONCLUSIVE
    claim_side = {">": low > target, ">=": low >= target, "<": high < target, "<=": high <= target}[op]
    other_side = {">": high <= target, ">=": high < target, "<": low >= target, "<=": low > target}[op]
    return HOLDS if claim_side else NOT_HOLDS if other_side else INCONCLUSIVE


@dataclass
class _Comparison:
    verdict: str
    statistic: str
    runs: tuple[int, int]
    tasks: int


def _compare_strata(left, right, op: str, tolerance: float, seed: int) -> _Comparison:
    """One comparison over paired strata (tasks), `_compare_intervals` with the verdict held at
    inconclusive where a cell has fewer than `MIN_RUNS` runs on a side."""
    result = _compare_intervals(left, right, op, tolerance, seed)
    cells = [v for side in (left, right) if isinstance(side, dict) for v in side.values()]
    if result.verdict in (HOLDS, NOT_HOLDS) and any(len(v) < MIN_RUNS for v in cells):
        result.verdict = INCONCLUSIVE
        result.statistic += f" (a cell with fewer than {MIN_RUNS} runs: no seed-to-seed spread)"
    return result


def _compare_intervals(left, right, op: str, tolerance: float, seed: int) -> _Comparison:
    """One comparison over paired strata (tasks). Side against side: for >, >=, <, <= the probability
    of improvement P(left op right) with its interval, decided against 0.5; for ~ the mean difference
    within the tolerance. Side against a number: the side's mean against it."""
    if not isinstance(right, dict):
        strata = [np.asarray(v) for v in left.values()]
        iv = stats.interval(strata, stats.mean, seed)
        n = sum(len(v) for v in strata)
        return _Comparison(
            _decide(iv.low, iv.high, op, float(right), tolerance), f"mean {iv.text()}", (n, 0), len(strata)
        )
    tasks = [t for t in left if t in right]
    lefts, rights = [np.asarray(left[t]) for t in tasks], [np.asarray(right[t]) for t in tasks]
    runs = (sum(map(len, lefts)), sum(map(len, rights)))
    if op == "~":
        iv = stats.interval(lefts + rights, stats.difference(len(tasks)), seed)
        return _Comparison(
            _decide(iv.low, iv.high, op, 0.0, tolerance), f"diff {iv.text()}", runs, len(tasks)
        )
    if all(np.isinf(v).all() for v in lefts + rights):
        return _Comparison(NOT_TESTED, "neither side reached it", runs, len(tasks))
    better, worse = (lefts, rights) if op in (">", ">=") else (rights, lefts)
    iv = stats.interval(better + worse, stats.improvement(len(tasks)), seed)
    strict = op in (">", "<")
    verdict = _decide(iv.low, iv.high, ">" if strict else ">=", 0.5, tolerance)
    return _Comparison(verdict, f"P({'<' if op[0] == '<' else '>'}) {iv.text()}", runs, len(tasks))


def _aggregates(left: dict, right, seed: int, with_mean: bool = True) -> str:
    """Mean and IQM of each side over its tasks x seeds, with stratified-bootstrap intervals; for a
    metric with runs that never got there (time to a threshold: inf), how many did instead."""
    parts = []
    for name, side in (("left", left), ("right", right)):
        if not isinstance(side, dict):
            continue
        strata = [np.asarray(v) for v in side.values()]
        values = np.concatenate(strata)
        if np.isinf(values).any():
            parts.append(f"{name}: {int(np.isfinite(values).sum())}/{len(values)} runs reached it")
            continue
        text = []
        if with_mean:
            text.append(
                f"mean {stats.interval(strata, stats.mean, stats.seed_of(seed, name, 'mean')).text()}"
            )
        text.append(f"IQM {stats.interval(strata, stats.iqm, stats.seed_of(seed, name, 'iqm')).text()}")
        parts.append(f"{name} " + ", ".join(text))
    return "; ".join(parts)


def evaluate_claims(
    claims: list[dict],
    axes: list[str],
    grid: dict,
    records,
    late_fraction: float | None = None,
    replicates: tuple[str, ...] = ("seed",),
) -> list[ClaimResult]:
    """Each claim against the finished trials of a sweep (`records`: raps.sweep.results.TrialRecord, one
    for every trial of the sweep, pending ones too: a claim across tasks compares its sides on the tasks
    where some record is of every side, `_tasks_of_sides`); `replicates`: the experiment's replicate axes
    (claims across tasks use the values all tasks have)."""
    from raps.sweep.results import LATE_FRACTION, param_text, trial_metrics

    fraction = LATE_FRACTION if late_fraction is None else late_fraction
    done = [r for r in records if r.status == "done"]
    slow = {r.id for r in done if (share := cpu_share(r)) is not None and share < LOW_CPU_SHARE}
    metrics = {r.id: trial_metrics(r, fraction) for r in done}
    out = []
    for claim in claims:
        metric, op = claim.get("metric", DEFAULT_METRIC), claim["op"]
        if "across" in claim:
            tasks = _tasks_of_sides(claim, grid, records)
            waiting = [r.params for r in records if r.status in ("pending", "unfinished")]
            trials = [(r.params, metrics[r.id]) for r in done]
            every = [r.params for r in records]
            of_tasks = len(grid.get("task", []))
            out.append(_across_tasks(claim, trials, tasks, waiting, replicates, of_tasks, every))
            continue
        wall = _wall_clock(metric) or (
            isinstance(claim["right"], dict) and _wall_clock(claim["right"].get("metric", ""))
        )
        trials = [(r.params, metrics[r.id]) for r in done if not (wall and r.id in slow)]
        over, holds = _over(claim, axes), claim.get("holds", "most")
        split = _split_axes(claim, axes, grid, replicates, over)
        tolerance = claim.get("tolerance", 0.1)
        groups = [{over: param_text(fields.plain(v))} for v in grid[over]] if over else [{}]
        counts = dict.fromkeys((HOLDS, NOT_HOLDS, INCONCLUSIVE, NOT_TESTED), 0)
        details, compared = [], []
        all_left, all_right = {}, {} if isinstance(claim["right"], dict) else claim["right"]
        for group in groups:
            label = group.get(over, "") if over else "all"
            left, _ = _values(claim["left"], metric, trials, group, split)
            right = claim["right"]
            if isinstance(right, dict):
                right, _ = _values(right, metric, trials, group, split)
                if not right:
                    left = {}
            if not left:
                counts[NOT_TESTED] += 1
                details.append(f"{label}: not tested")
                continue
            for t, v in left.items():
                all_left.setdefault(f"{label}/{t}", []).extend(v)
            if isinstance(right, dict):
                for t, v in right.items():
                    all_right.setdefault(f"{label}/{t}", []).extend(v)
            c = _compare_strata(left, right, op, tolerance, stats.seed_of(claim["claim"], label))
            counts[c.verdict] += 1
            compared.append(c)
            runs = f"{c.runs[0]} vs {c.runs[1]}" if isinstance(right, dict) else f"{c.runs[0]}"
            details.append(f"{label}: {c.statistic}, {runs} runs: {c.verdict}")
        scope = f"{over}s" if over else "comparison"
        test = f"{_describe(claim['left'], metric)} {op} {_describe(claim['right'], metric)}"
        test += (f" (within {tolerance:g})" if op == "~" else "") + f" on {holds} of {len(groups)} {scope}"
        if split:
            test += f" (per {', '.join(split)}: {SPLIT_MARK})"
        if wall and slow:
            test += f" (without {len(slow)} trial(s) below CPU share {LOW_CPU_SHARE:g})"
        result = _result(claim, test, metric, over, holds, groups, counts, details, compared)
        out.append(result(all_left, all_right))
    return out


def _result(claim, test, metric, over, holds, groups, counts, details, compared):
    """The claim's verdict from its groups' and the aggregates over all of them (given both sides)."""
    return functools.partial(_verdict, claim, test, metric, over, holds, groups, counts, details, compared)


def _verdict(claim, test, metric, over, holds, groups, counts, details, compared, left, right):  # noqa: C901
    tested = len(groups) - counts[NOT_TESTED]
    seed, op = stats.seed_of(claim["claim"], "aggregate"), claim["op"]
    if tested == 0:
        return ClaimResult(claim["claim"], test, "", "no finished trials", NOT_TESTED, details)
    n_left = sum(map(len, left.values()))
    n_right = sum(map(len, right.values())) if isinstance(right, dict) else 0
    runs = f"{n_left} vs {n_right}" if isinstance(right, dict) else f"{n_left}"
    runs += f" ({len(left)} cells)" if over else ""
    if not over:
        verdict, statistic = compared[0].verdict, compared[0].statistic
    else:
        need = _needed(holds, len(groups))
        if counts[HOLDS] >= need:
            verdict = HOLDS
        elif counts[HOLDS] + counts[INCONCLUSIVE] + counts[NOT_TESTED] < need:
            verdict = NOT_HOLDS
        else:
            verdict = INCONCLUSIVE  # the inconclusive or untested groups could still decide it
        statistic = (
            f"{over}s: {counts[HOLDS]} hold, {counts[INCONCLUSIVE]} inconclusive, {counts[NOT_HOLDS]} do not"
            + (f", {counts[NOT_TESTED]} not tested" if counts[NOT_TESTED] else "")
            + f" (needs {need} of {len(groups)})"
        )
        if isinstance(right, dict) and op != "~":
            # Tasks where neither side ever reached a threshold tell nothing about which is faster.
            tasks = [t for t in left if t in right and not np.isinf(left[t] + right[t]).all()]
            better, worse = (left, right) if op in (">", ">=") else (right, left)
            strata = [np.asarray(better[t]) for t in tasks] + [np.asarray(worse[t]) for t in tasks]
            if tasks:
                iv = stats.interval(strata, stats.improvement(len(tasks)), seed)
                statistic += f"; overall P({'<' if op[0] == '<' else '>'}) {iv.text()}"
    aggregates = _aggregates(left, right, seed, with_mean=bool(over) or isinstance(right, dict))
    if aggregates:
        statistic += f"; {aggregates}"
    return ClaimResult(claim["claim"], test, statistic, runs, verdict, details)


def _side_matches(side, params: dict) -> bool:
    from raps.sweep.results import param_text

    if not isinstance(side, dict):
        return False
    selectors = {k: param_text(fields.plain(v)) for k, v in side.items() if k != "metric"}
    return all(param_text(params.get(k)) == v for k, v in selectors.items())


def _common_replicates(claim: dict, trials, replicates) -> tuple[list, str]:
    """The trials whose replicate values (seeds) every task has on every side of the claim, and a note
    of what was left out. A later stage that adds seeds only to the tasks whose first seed made progress
    picks those tasks by their results: averaging each task over all its runs would then weigh the
    chosen tasks' fresh (unselected) seeds against the others' single selected one and bias the mean
    over tasks low on both sides. The extra seeds still count in the claims per task."""
    if not replicates:
        return trials, ""
    metric = claim.get("metric", DEFAULT_METRIC)

    def has_metric(side, params: dict, m: dict) -> bool:
        return (side.get("metric", metric) if isinstance(side, dict) else metric) in m

    seen, common = _replicates_by_cell(claim, trials, replicates, has_metric)
    if common is None:
        return trials, ""
    kept = [(p, m) for p, m in trials if _replicate_key(p, replicates) in common]
    values = ", ".join("/".join(k) for k in sorted(common))
    left_out = sum(len(v - common) for v in seen.values())
    note = (
        f"; from {'/'.join(replicates)} {values}, which every task has ({left_out} later runs of some "
        "tasks left out here: chosen by their first results, they would bias the mean over tasks)"
    )
    return kept, note


def _replicate_key(params: dict, replicates) -> tuple[str, ...]:
    from raps.sweep.results import param_text

    return tuple(param_text(params.get(a)) for a in replicates)


def _replicates_by_cell(claim: dict, trials, replicates, counts) -> tuple[dict, set | None]:
    """{(side index, task): the replicate keys of its (params, metrics) `trials` that `counts(side,
    params, metrics)` accepts}, and the keys every cell has: None where they restrict nothing (no
    cells, none in common, or every cell alike), and every run is kept."""
    from raps.sweep.results import param_text

    seen: dict[tuple[int, str], set] = {}
    for i, side in enumerate((claim["left"], claim["right"])):
        for params, m in trials:
            if counts(side, params, m) and _side_matches(side, params):
                key = _replicate_key(params, replicates)
                seen.setdefault((i, param_text(params.get("task"))), set()).add(key)
    if not seen:
        return seen, None
    common = set.intersection(*seen.values())
    return seen, None if not common or all(v == common for v in seen.values()) else common


def _planned_common(claim: dict, planned: list[dict], replicates, tasks: list[str]) -> set | None:
    """`_replicates_by_cell`'s common keys once all of `planned` (the params of every trial of the
    sweep: finished, pending, unfinished, and failed, which a resume retries) has finished. A trial
    outside them can never enter a claim across tasks (`_common_replicates` keeps at most these), so
    a claim need not wait for it. Only the compared `tasks` count: a task that one side runs alone
    could fail and stop narrowing the set."""
    if not replicates:
        return None
    from raps.sweep.results import param_text

    def compared(side, params: dict, m) -> bool:
        return param_text(params.get("task")) in tasks

    return _replicates_by_cell(claim, [(p, None) for p in planned], replicates, compared)[1]


def _tasks_of_sides(claim: dict, grid: dict, records) -> list[str]:
    """The grid's tasks on which the sweep has trials (in any state) of every side of a claim: an arm
    that an extra grid runs on some tasks only (e.g. demonstrations where the planner found a plan) is
    compared with the others on those, and is not waited for on the rest."""
    from raps.sweep.results import param_text

    sides = [s for s in (claim["left"], claim["right"]) if isinstance(s, dict)]
    planned = [
        {param_text(r.params.get("task")) for r in records if _side_matches(s, r.params)} for s in sides
    ]
    tasks = [param_text(fields.plain(v)) for v in grid.get("task", [])]
    return [t for t in tasks if all(t in p for p in planned)]


def _across_tasks(
    claim: dict,
    trials,
    grid_tasks: list[str],
    waiting: list[dict] = (),
    replicates=("seed",),
    of_tasks: int | None = None,
    every: list[dict] = (),
) -> ClaimResult:
    """A claim about how many tasks (`across: task`): the mean over tasks of each task's mean metric
    (left minus right, paired by task, for two sides), its interval from resampling the tasks, over the
    replicates (seeds) every task has (`_common_replicates`). Decided only once every task of `grid_tasks`
    (those with trials of every side, `_tasks_of_sides`) has finished runs on each side and no trial of a
    side that could enter the statistic is still to run (`waiting`: the params of the pending and
    unfinished trials; `every`: the params of all the sweep's trials, without which everything
    waiting is waited for). A later stage's seeds on some tasks only never enter it
    (`_planned_common`), so they are not waited for; seeds planned on every task are. Until then the
    statistic is of the runs so far, the verdict inconclusive."""
    metric, op = claim.get("metric", DEFAULT_METRIC), claim["op"]
    planned = _planned_common(claim, list(every), replicates, grid_tasks)
    trials, common_note = _common_replicates(claim, trials, replicates)
    left, _ = _values(claim["left"], metric, trials, {})
    right = claim["right"]
    two_sides = isinstance(right, dict)
    if two_sides:
        right, _ = _values(right, metric, trials, {})
    tasks = sorted(t for t in left if not two_sides or t in right)
    test = f"{_describe(claim['left'], metric)} {op} {_describe(claim['right'], metric)}"
    test += (f" (within {claim.get('tolerance', 0.1):g})" if op == "~" else "") + ", mean over tasks"
    if not tasks:
        return ClaimResult(claim["claim"], test, "", "no finished trials", NOT_TESTED, [])
    left_means = np.array([np.mean(left[t]) for t in tasks])
    right_means = np.array([np.mean(right[t]) for t in tasks]) if two_sides else None
    values = left_means - right_means if two_sides else left_means
    target = 0.0 if two_sides else float(right)
    iv = stats.task_interval(values, stats.seed_of(claim["claim"], "across"))
    verdict = _decide(iv.low, iv.high, op, target, claim.get("tolerance", 0.1))
    n = len(tasks)
    subset = (
        f" (of the grid's {of_tasks}: those with trials of every side)"
        if (of_tasks or 0) > len(grid_tasks)
        else ""
    )
    statistic = f"{'difference' if two_sides else 'mean'} over {n} tasks{subset} {iv.text()}{common_note}"
    missing = [t for t in grid_tasks if t not in tasks]
    from raps.sweep.results import param_text

    of_sides = [
        p
        for p in waiting
        if param_text(p.get("task")) in grid_tasks
        and (_side_matches(claim["left"], p) or _side_matches(claim["right"], p))
    ]

    to_run = [p for p in of_sides if planned is None or _replicate_key(p, replicates) in planned]
    if len(to_run) < len(of_sides):
        statistic += (
            f" ({len(of_sides) - len(to_run)} trials of its sides still to run, outside the seeds every "
            "task has, cannot change it)"
        )
    if missing and verdict != INCONCLUSIVE:
        verdict = INCONCLUSIVE
        statistic += f" (so far: {len(missing)} of {len(grid_tasks)} tasks lack finished runs on a side)"
    elif to_run and verdict != INCONCLUSIVE:
        verdict = INCONCLUSIVE
        statistic += f" (so far: {len(to_run)} trials of its sides have not finished)"
    statistic += f"; left {left_means.mean():.2f} ({left_means.sum():.1f} of {n} tasks)"
    if two_sides:
        statistic += f", right {right_means.mean():.2f} ({right_means.sum():.1f} of {n} tasks)"
    runs_left = sum(len(left[t]) for t in tasks)
    runs = f"{runs_left} vs {sum(len(right[t]) for t in tasks)}" if two_sides else f"{runs_left}"
    runs += f" ({n} tasks)"
    details = [
        f"{t}: left {np.mean(left[t]):.2f} ({len(left[t])} runs)"
        + (f", right {np.mean(right[t]):.2f} ({len(right[t])} runs)" if two_sides else "")
        for t in tasks
    ]
    return ClaimResult(claim["claim"], test, statistic, runs, verdict, details)
