"""A sweep's tables, read from its run directories (the source of truth, not Tune's copies):

- `results.csv`: tidy, one row per trial x metrics.csv row: the trial's id, status, error, node, its
  grid parameters, then every metric `raps train` logged (wall-clock included; a metric a trial does
  not log is blank).
- `summary.csv`: one row per cell (the grid without the replicate axes, e.g. seeds): trials, failures,
  final and best eval success mean and std over the replicates, the env steps / wall-clock / updates at
  which each first reached eval success 0.5 and 0.9 (mean and std over those that did, and how many did),
  the budget used, the success of each post-training evaluation, and the failed trials' errors.

Standard deviations are sample deviations (n - 1); blank for a single value."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

from raps.sweep import trial as trial_files

#: Columns that differ between two runs of the same sweep even when every trial is reproduced exactly.
VOLATILE_COLUMNS = ("wall_time", "cpu_time", "cpu_share", "node_id", "node_ip")
THRESHOLDS = (0.5, 0.9)
#: Controls other than primitives: each of their actions reports the control's own name as its
#: `primitive` (so a run logs e.g. `eval_usage_vices`), which is no primitive usage. The same as
#: `raps.suites.base.CONTROLS` without "primitives" (a test keeps them equal; that module loads MuJoCo).
LOW_LEVEL_CONTROLS = ("raw", "joint_velocity", "vices", "dmp", "spirl", "parrot")
#: The axes of time and experience a run logs; cpu_time (CPU seconds per CPU held) in runs since the
#: CPU-time budget, the "time" of a sweep that a loaded machine cannot shrink.
X_AXES = ("env_steps", "wall_time", "cpu_time", "updates")


@dataclass
class TrialRecord:
    id: str
    params: dict
    status: str
    """done, failed (its attempts ran out, or it failed and the sweep stopped), unfinished, pending."""
    error: str = ""
    launches: int = 0
    node_id: str = ""
    node_ip: str = ""
    machine: str = ""
    """CPU, cores, Python and OS of the trial's last launch; blank in records from before it was kept."""
    reproducible: bool | None = None
    """Whether the last launch ran in the reproducible-kernels mode (`raps.machine`); None before it."""
    machine_record: dict = field(default_factory=dict)
    """The last launch's structured machine record (`raps.machine.record`, without torch's part)."""
    rows: list[dict] = field(default_factory=list)
    evaluations: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    """The run's config.json (its budget and evaluation settings); empty where the run has none."""


def load_records(directory: Path) -> tuple[dict, list[TrialRecord]]:
    directory = Path(directory)
    sweep = trial_files.read_json(directory / "sweep.json")
    if sweep is None:
        raise ValueError(f"{directory} is not a sweep directory (no sweep.json)")
    records = []
    for tid, spec in sweep["trials"].items():
        state = directory / "trials" / tid
        done = trial_files.read_json(state / trial_files.DONE)
        failures = trial_files.read_json(state / trial_files.FAILURES, []) or []
        launches = (trial_files.read_json(state / trial_files.TRIAL, {}) or {}).get("launches", [])
        rows = trial_files.read_rows(directory / "runs" / tid / "metrics.csv")
        if done is not None:
            status = "done"
        elif failures:
            status = "failed"
        else:
            status = "unfinished" if launches else "pending"
        last = launches[-1] if launches else {}
        records.append(
            TrialRecord(
                id=tid,
                params=spec["params"],
                status=status,
                error=failures[-1]["error"] if failures and status != "done" else "",
                launches=len(launches),
                node_id=last.get("node_id", ""),
                node_ip=last.get("node_ip", ""),
                machine=last.get("machine", ""),
                reproducible=last.get("reproducible"),
                machine_record=last.get("machine_record", {}) or {},
                rows=rows,
                evaluations=(done or {}).get("evaluations", {}),
                config=trial_files.read_json(directory / "runs" / tid / "config.json", {}) or {},
            )
        )
    return sweep, records


def experiment_records(directory: str | Path, experiment) -> list[TrialRecord]:
    """The trial records of a sweep directory or archive that must be a sweep of `experiment` (a parsed
    experiment file) at its scale, with its trials: else a ValueError naming the mismatch."""
    sweep, records = load_records(directory)
    if (sweep.get("name"), sweep.get("scale")) != (experiment.name, experiment.scale):
        raise ValueError(
            f"{directory} is a sweep of {sweep.get('name')!r} at the {sweep.get('scale')!r} scale, not of "
            f"{experiment.name!r} at the {experiment.scale!r} scale"
        )
    if not experiment.matches(sweep):
        raise ValueError(f"{directory}: its trials are not this file's (the experiment changed since it ran)")
    return records


def _float(value) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _usage(row: dict) -> dict[str, float]:
    counts = {k.removeprefix("eval_usage_"): _float(v) for k, v in row.items() if k.startswith("eval_usage_")}
    return {k: v for k, v in counts.items() if v is not None}


def _rank(count: float, counts: list[float]) -> float:
    """1 = most used. Equal counts share the mean of the ranks they span, so a primitive the policy never
    calls is not ranked above or below another unused one by its column's position."""
    above = sum(c > count for c in counts)
    tied = sum(c == count for c in counts)
    return above + (tied + 1) / 2


def _usage_metrics(evals: list[dict]) -> dict[str, float]:
    """The evaluation policy's primitive usage: unique primitives per episode (at the first evaluation
    after learning began and at the final one) and each primitive's share and rank in the final
    evaluation's calls."""
    out = {}
    usage = _usage(evals[-1])
    if set(usage) & set(LOW_LEVEL_CONTROLS):  # a run without primitives
        return out
    # Evaluations during the random warm-up show the untrained network, whose deterministic choice is
    # one primitive on every step; "over training" starts with the first gradient update.
    learned = [r for r in evals if (_float(r.get("updates")) or 0) > 0] or evals
    unique = [_float(r.get("eval_unique_primitives")) for r in learned]
    unique = [u for u in unique if u is not None]
    if unique:
        out["first_unique_primitives"], out["final_unique_primitives"] = unique[0], unique[-1]
    total = sum(usage.values())
    if usage and total > 0:
        shares = {k: v / total for k, v in usage.items()}
        out["min_final_usage"] = min(shares.values())
        for name, share in shares.items():
            out[f"final_usage:{name}"] = share
            out[f"final_usage_rank:{name}"] = _rank(usage[name], list(usage.values()))
    return out


#: The share of a run's budget whose evaluations make its late statistics (`late_success`, `held`).
LATE_FRACTION = 0.2
#: Evaluations in the running mean that time/steps/updates to a threshold are read from.
WINDOW = 3
HELD_AT = 0.5
#: A run "solves" its task when its late_success reaches this (the 50-task figure's definition).
SOLVED_AT = 0.8
#: Below this, two means of success shares are equal: 3 evaluations of 0.4, 1.0, 1.0 average to
#: 0.7999999999999999 in floating point, which is 0.8 (solved) and must count as such.
EQUAL_WITHIN = 1e-9


def at_least(value: float, threshold: float) -> bool:
    """value >= threshold, with the rounding error of a mean of shares counted as equal."""
    return value >= threshold - EQUAL_WITHIN


#: summary.csv's late-window columns (mean and std over the replicates), before final and best success.
SUMMARY_LATE = ("late_success", "held", "late_return", "untrained_success")


def budget(record: TrialRecord) -> tuple[str, float | None]:
    """The axis of the run's budget and its size: CPU seconds (max_cpu_minutes), wall-clock seconds
    (max_minutes) or env steps (total_steps); None where the run's config is not at hand."""
    config = record.config.get("config", record.config)
    for key, axis in (("max_cpu_minutes", "cpu_time"), ("max_minutes", "wall_time")):
        if _float(config.get(key)) is not None:
            return axis, 60.0 * float(config[key])
    steps = _float(config.get("total_steps"))
    return "env_steps", steps


def late_evaluations(record: TrialRecord, evals: list[dict], fraction: float = LATE_FRACTION) -> list[dict]:
    """The evaluations in the last `fraction` of the run along its budget's axis: of the budget, or of
    the run where it stopped short of it (a step budget that a time budget cut); at least the last one."""
    axis, size = budget(record)
    xs = [_float(r.get(axis)) for r in evals]
    if any(x is None for x in xs):  # an older run without the axis (cpu_time): along env steps
        axis, size = "env_steps", None
        xs = [float(r["env_steps"]) for r in evals]
    end = _float(record.rows[-1].get(axis)) if record.rows else None
    end = min(v for v in (size, end) if v is not None) if size is not None or end is not None else xs[-1]
    late = [r for r, x in zip(evals, xs) if x >= (1.0 - fraction) * end]
    return late or evals[-1:]


def _reached(evals: list[dict], success: list[float], threshold: float) -> dict | None:
    """The evaluation at which the running mean of `WINDOW` evaluations first reaches `threshold`,
    counting only evaluations after the first gradient update: the middle evaluation of that first
    window (so that a step in the curve is dated at the first evaluation past it whatever the cadence,
    within one evaluation period), or None."""
    trained = [(r, s) for r, s in zip(evals, success) if (_float(r.get("updates")) or 0) > 0]
    for i in range(WINDOW - 1, len(trained)):
        window = trained[i - WINDOW + 1 : i + 1]
        if at_least(sum(s for _, s in window) / WINDOW, threshold):
            return window[WINDOW // 2][0]
    return None


def _evaluation_metrics(record: TrialRecord, evals: list[dict], late_fraction: float) -> dict[str, float]:
    out: dict[str, float] = {}
    success = [float(r["eval_success"]) for r in evals]
    out["final_success"], out["best_success"] = success[-1], max(success)
    late_rows = late_evaluations(record, evals, late_fraction)
    late = [float(r["eval_success"]) for r in late_rows]
    out["late_success"] = sum(late) / len(late)
    out["held"] = sum(at_least(s, HELD_AT) for s in late) / len(late)
    out["late_evaluations"] = float(len(late))
    untrained = [s for r, s in zip(evals, success) if not (_float(r.get("updates")) or 0) > 0]
    if untrained:
        out["untrained_success"] = sum(untrained) / len(untrained)
    trained = [s for r, s in zip(evals, success) if (_float(r.get("updates")) or 0) > 0]
    out["trained_best_success"] = max(trained, default=0.0)
    # The 50-task figure's per-run definitions: progress = some evaluation after the first update
    # succeeded at all; solved = late success at or above SOLVED_AT.
    out["progress"] = float(out["trained_best_success"] > 0)
    out["solved"] = float(at_least(out["late_success"], SOLVED_AT))
    returns = [_float(r.get("eval_return")) for r in evals]
    if returns[-1] is not None:
        out["final_return"] = returns[-1]
    if any(v is not None for v in returns):
        out["best_return"] = max(v for v in returns if v is not None)
    late_returns = [_float(r.get("eval_return")) for r in late_rows]
    late_returns = [v for v in late_returns if v is not None]
    if late_returns:
        out["late_return"] = sum(late_returns) / len(late_returns)
    for thr in THRESHOLDS:
        first = _reached(evals, success, thr)
        for x in X_AXES:
            value = _float(first.get(x)) if first is not None else math.inf
            if value is not None:
                out[f"{x}_to_{thr}"] = value
    out.update(_usage_metrics(evals))
    return out


def trial_metrics(record: TrialRecord, late_fraction: float = LATE_FRACTION) -> dict[str, float]:
    """Scalar results of one trial (what summary.csv averages and claims compare). Missing: absent.

    final_success is the last evaluation; late_success the mean over the evaluations in the last
    `late_fraction` of the budget, held the share of those at or above 0.5; untrained_success the mean
    of the evaluations before the first gradient update (the untrained policy, never counted as
    reaching a threshold); trained_best_success the best evaluation after the first update (0 if
    none); progress 1 where that is above 0, solved 1 where late_success >= SOLVED_AT (else 0);
    {x}_to_{t}: see `_reached` (inf if never reached)."""
    out: dict[str, float] = {}
    evals = [r for r in record.rows if _float(r.get("eval_success")) is not None]
    if evals:
        out.update(_evaluation_metrics(record, evals, late_fraction))
    shares = [_float(r.get("cpu_share")) for r in record.rows]
    shares = [v for v in shares if v is not None]
    if shares:
        out["min_cpu_share"] = min(shares)
        out["mean_cpu_share"] = sum(shares) / len(shares)
    if record.rows:
        for x in X_AXES:
            if _float(record.rows[-1].get(x)) is not None:
                out[f"final_{x}"] = float(record.rows[-1][x])
    for name, stats in record.evaluations.items():
        if _float(stats.get("success")) is not None:
            out[f"{name}_success"] = float(stats["success"])
    return out


def mean_std(values: list[float]) -> tuple[float, float | None]:
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, None
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))


def _fmt(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.10g}"
    return str(value)


def param_text(value) -> str:
    """A grid parameter as a table cell: lists comma-joined, None blank."""
    if isinstance(value, (list, tuple)):
        return ",".join(map(str, value))
    return "" if value is None else str(value)


def results_rows(sweep: dict, records: list[TrialRecord]) -> tuple[list[str], list[dict]]:
    axes = sweep["axes"]
    metric_columns: list[str] = []
    for record in records:
        for row in record.rows:
            metric_columns += [k for k in row if k not in metric_columns]
    head = ["trial_id", "status", "error", "node_id", "node_ip", *axes]
    columns = head + [c for c in metric_columns if c not in head]
    out = []
    for record in records:
        base = {
            "trial_id": record.id,
            "status": record.status,
            "error": _first_line(record.error),
            "node_id": record.node_id,
            "node_ip": record.node_ip,
            **{a: param_text(record.params.get(a)) for a in axes},
        }
        for row in record.rows or [{}]:
            out.append({**base, **row})
    return columns, out


def cell_key(params: dict, cell_axes: list[str]) -> tuple:
    return tuple(param_text(params.get(a)) for a in cell_axes)


def cells_of(sweep: dict, records: list[TrialRecord]) -> tuple[list[str], dict[tuple, list[TrialRecord]]]:
    """The sweep's cell axes (every axis but the replicates) and its records by cell, in record order."""
    cell_axes = [a for a in sweep["axes"] if a not in sweep.get("replicates", ["seed"])]
    cells: dict[tuple, list[TrialRecord]] = {}
    for record in records:
        cells.setdefault(cell_key(record.params, cell_axes), []).append(record)
    return cell_axes, cells


def summary_rows(
    sweep: dict, records: list[TrialRecord], late_fraction: float | None = None
) -> tuple[list[str], list[dict]]:
    cell_axes, cells = cells_of(sweep, records)
    eval_names = sorted({n for r in records for n in r.evaluations})
    columns = [*cell_axes, "trials", "finished", "failures"]
    columns += [f"{name}_{s}" for name in SUMMARY_LATE for s in ("mean", "std")]
    columns += ["final_success_mean", "final_success_std", "best_success_mean", "best_success_std"]
    # The return is the measure where success is all-or-nothing over several subtasks (Kitchen
    # multi-task: return out of 4) or the reward is dense.
    columns += ["final_return_mean", "final_return_std", "best_return_mean", "best_return_std"]
    for thr in THRESHOLDS:
        columns.append(f"reached_{thr}")
        for x in X_AXES:
            columns += [f"{x}_to_{thr}_mean", f"{x}_to_{thr}_std"]
    columns += [f"final_{x}_mean" for x in X_AXES]
    columns += [c for n in eval_names for c in (f"{n}_success_mean", f"{n}_success_std")]
    columns.append("errors")
    out = []
    for key, members in cells.items():
        finished = [r for r in members if r.status == "done"]
        metrics = [trial_metrics(r, check_late_fraction(late_fraction)) for r in finished]
        row = dict(zip(cell_axes, key))
        # Pending and unfinished trials of a sweep in progress are not failures.
        row["trials"], row["failures"] = len(members), sum(r.status == "failed" for r in members)
        row["finished"] = len(finished)
        for name in (*SUMMARY_LATE, "final_success", "best_success", "final_return", "best_return"):
            _put(row, name, [m[name] for m in metrics if name in m])
        for thr in THRESHOLDS:
            reached = [m for m in metrics if math.isfinite(m.get(f"env_steps_to_{thr}", math.inf))]
            row[f"reached_{thr}"] = f"{len(reached)}/{len(metrics)}"
            for x in X_AXES:
                _put(row, f"{x}_to_{thr}", [m[f"{x}_to_{thr}"] for m in reached if f"{x}_to_{thr}" in m])
        for x in X_AXES:
            values = [m[f"final_{x}"] for m in metrics if f"final_{x}" in m]
            row[f"final_{x}_mean"] = _fmt(mean_std(values)[0]) if values else ""
        for n in eval_names:
            _put(row, f"{n}_success", [m[f"{n}_success"] for m in metrics if f"{n}_success" in m])
        row["errors"] = "; ".join(f"{r.id}: {_first_line(r.error)}" for r in members if r.error)
        out.append(row)
    return columns, out


def _first_line(error: str) -> str:
    lines = error.strip().splitlines()
    return lines[0] if lines else ""


def _put(row: dict, name: str, values: list[float]) -> None:
    if values:
        mean, std = mean_std(values)
        row[f"{name}_mean"], row[f"{name}_std"] = _fmt(mean), _fmt(std)
    else:
        row[f"{name}_mean"] = row[f"{name}_std"] = ""


def _write(path: Path, columns: list[str], rows: list[dict]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows({c: r.get(c, "") for c in columns} for r in rows)
    tmp.replace(path)


def check_late_fraction(value: float | None) -> float:
    """The late window's share of the budget: LATE_FRACTION for None, else a number in (0, 1]."""
    if value is None:
        return LATE_FRACTION
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1:
        raise ValueError(f"late fraction must be a number in (0, 1] (a share of the budget), got {value!r}")
    return float(value)


def write_results(directory: Path, late_fraction: float | None = None) -> tuple[Path, Path]:
    """(Re)write results.csv and summary.csv of a sweep directory from its run directories."""
    directory = Path(directory)
    sweep, records = load_records(directory)
    _write(directory / "results.csv", *results_rows(sweep, records))
    _write(directory / "summary.csv", *summary_rows(sweep, records, late_fraction))
    return directory / "results.csv", directory / "summary.csv"
