"""Claims of the paper that a sweep tests, in a form a machine can check.

```yaml
claims:
  - claim: Primitives beat raw actions in final success on most tasks   # the paper's statement
    metric: final_success            # a trial metric (below), averaged over the matching trials
    left: {control: primitives}      # grid values that pick the trials of each side; a side may name
    op: ">"                          #   its own `metric`, and `right` may be a number
    right: {control: raw}
    over: task                       # compared per value of this axis (default: task, if an axis);
    holds: most                      #   all | most (more than half) | any | N (at least N) | 0.8 (share)
```
`op` is one of > >= < <= or ~ (equal within `tolerance`, default 0.1). Metrics (per trial, see
`raps.sweep.results.trial_metrics`): final_success, best_success, final_return, best_return,
{env_steps,wall_time,updates}_to_{0.5,0.9} (inf if never reached), final_env_steps, final_wall_time,
final_updates, first_unique_primitives and final_unique_primitives (the evaluation policy's unique
primitives per episode, at the first evaluation after the first update and at the last), min_final_usage
(the least used primitive's share of the final evaluation's calls), final_usage:<primitive>,
final_usage_rank:<primitive> (1 = most used; equal counts share their mean rank), and
<evaluation>_success for each post-training evaluation. A comparison without finished trials on a side
is not tested."""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass

from raps.sweep import fields

OPS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le, "~": None}
CLAIM_KEYS = ("claim", "metric", "left", "op", "right", "tolerance", "over", "holds")
METRICS = (
    "final_success", "best_success", "final_return", "best_return",
    "final_env_steps", "final_wall_time", "final_updates",
    "first_unique_primitives", "final_unique_primitives", "min_final_usage",
    *(f"{x}_to_{t}" for t in (0.5, 0.9) for x in ("env_steps", "wall_time", "updates")),
)  # fmt: skip
PREFIXED = ("final_usage:", "final_usage_rank:")


@dataclass
class ClaimResult:
    claim: str
    test: str
    measured: str
    holds: str
    """yes, no, or 'not tested' (no finished trials to compare)."""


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
        _check_metric(claim.get("metric", "final_success"), exp.evaluations, f"{where}.metric")
        if claim.get("op") not in OPS:
            raise ValueError(f"{where}: op {claim.get('op')!r} is not allowed; choose one of {list(OPS)}")
        for side in ("left", "right"):
            if side not in claim:
                raise ValueError(f"{where}: `{side}` is required")
            _check_side(claim[side], exp, f"{where}.{side}")
        over = _over(claim, exp.axes)
        if over is not None and over not in exp.grid:
            raise ValueError(f"{where}: over={over!r} is not a grid axis; axes: {exp.axes}")
        _check_holds(claim.get("holds", "most"), where)
        tolerance = claim.get("tolerance", 0.1)
        if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) or tolerance < 0:
            raise ValueError(f"{where}: tolerance must be a number >= 0, got {tolerance!r}")


def _over(claim: dict, axes: list[str]) -> str | None:
    if "over" in claim:
        return claim["over"]
    sides = [s for s in (claim["left"], claim["right"]) if isinstance(s, dict)]
    return "task" if "task" in axes and not any("task" in s for s in sides) else None


def _side_value(side, default_metric: str, trials, group: dict) -> tuple[float | None, str]:
    """Mean of the side's metric over the finished trials matching its selectors and the group."""
    from raps.sweep.results import param_text

    if not isinstance(side, dict):
        return float(side), f"{side:g}"
    metric = side.get("metric", default_metric)
    selectors = {k: param_text(fields.plain(v)) for k, v in {**side, **group}.items() if k != "metric"}
    values = [
        m[metric]
        for params, m in trials
        if all(param_text(params.get(k)) == v for k, v in selectors.items()) and metric in m
    ]
    if not values:
        return None, metric
    return sum(values) / len(values), metric


def _compare(op: str, left: float, right: float, tolerance: float) -> bool:
    if op == "~":
        return abs(left - right) <= tolerance or (math.isinf(left) and left == right)
    return OPS[op](left, right)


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


def evaluate_claims(claims: list[dict], axes: list[str], grid: dict, records) -> list[ClaimResult]:
    """Each claim against the finished trials of a sweep (`records`: raps.sweep.results.TrialRecord)."""
    from raps.sweep.results import param_text, trial_metrics

    trials = [(r.params, trial_metrics(r)) for r in records if r.status == "done"]
    out = []
    for claim in claims:
        metric, op = claim.get("metric", "final_success"), claim["op"]
        over, holds = _over(claim, axes), claim.get("holds", "most")
        groups = [{over: param_text(fields.plain(v))} for v in grid[over]] if over else [{}]
        tested, passed, details = 0, 0, []
        for group in groups:
            left, lname = _side_value(claim["left"], metric, trials, group)
            right, rname = _side_value(claim["right"], metric, trials, group)
            label = group.get(over, "") if over else "all"
            if left is None or right is None:
                details.append(f"{label}: not tested")
                continue
            tested += 1
            ok = _compare(op, left, right, claim.get("tolerance", 0.1))
            passed += ok
            details.append(f"{label}: {left:.3g} {op} {right:.3g} {'yes' if ok else 'no'}")
        scope = f"{over}s" if over else "comparison"
        test = f"{_describe(claim['left'], metric)} {op} {_describe(claim['right'], metric)}"
        test += f" on {holds} of {len(groups)} {scope}"
        if tested == 0:
            verdict = "not tested"
        else:
            need = _needed(holds, len(groups))
            verdict = "yes" if passed >= need else "no"
            if tested < len(groups) and verdict == "no" and passed + (len(groups) - tested) >= need:
                verdict = "not tested"  # the missing groups could still decide it
        measured = f"{passed}/{tested} hold" + (
            f" ({len(groups) - tested} not tested)" if tested < len(groups) else ""
        )
        measured += "; " + "; ".join(details[:12]) + (" ..." if len(details) > 12 else "")
        out.append(ClaimResult(claim["claim"], test, measured, verdict))
    return out
