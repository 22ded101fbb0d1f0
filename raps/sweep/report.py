"""`raps report SWEEP_DIR`: the paper's kinds of figure (`raps.sweep.figures`) and a REPORT.md from any
sweep: the summary table, the failed trials with their errors, the claims table, the exact commands,
the machine and nodes, and, where the output directory holds a hand-written `READING.md`, that reading
(the report embeds it and never writes it)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from raps.sweep import results as tables
from raps.sweep.figures import (
    count_text,
    plot_aggregates,
    plot_curves,
    plot_final_bars,
    plot_task_counts,
    plot_unique,
    plot_usage,
    task_table,
)
from raps.sweep.results import TrialRecord


def _experiment(directory: Path, sweep: dict):
    """The sweep's experiment (for its claims), or None with the reason."""
    from raps.sweep.experiment import parse

    try:
        import yaml

        return parse(yaml.safe_load((directory / "experiment.yaml").read_text()), sweep["scale"]), ""
    except (OSError, ValueError) as e:
        return None, f"the experiment file could not be read back ({e}); claims not evaluated"


def md_table(columns: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    out += [
        "| " + " | ".join(str(c).replace("|", "\\|").replace("\n", " ") for c in row) + " |" for row in rows
    ]
    return out


def _pm(row: dict, name: str) -> str:
    mean, std = row.get(f"{name}_mean", ""), row.get(f"{name}_std", "")
    if mean == "":
        return "-"
    return f"{float(mean):.2f}" + (f" +- {float(std):.2f}" if std != "" else "")


def summary_table(sweep: dict, records: list[TrialRecord], late_fraction: float | None = None) -> list[str]:
    """The summary as a markdown table: one row per cell, seeds done, failures, late success (the
    claims' default), held, final and best success, final eval return, env steps to 0.5 and 0.9 (mean
    over the seeds that reached it, and how many did)."""
    columns, rows = tables.summary_rows(sweep, records, late_fraction)
    cell_axes = columns[: columns.index("trials")]
    head = [
        *cell_axes,
        "seeds done",
        "failures",
        "late success",
        "held",
        "final success",
        "best success",
        "final return",
        "env steps to 0.5",
        "to 0.9",
    ]
    body = []
    for r in rows:
        reach = []
        for thr in tables.THRESHOLDS:
            mean = r.get(f"env_steps_to_{thr}_mean", "")
            reach.append(
                f"{float(mean):.0f} ({r[f'reached_{thr}']})" if mean != "" else f"- ({r[f'reached_{thr}']})"
            )
        body.append(
            [
                *(r[a] for a in cell_axes),
                f"{r['finished']}/{r['trials']}",
                r["failures"],
                _pm(r, "late_success"),
                _pm(r, "held"),
                _pm(r, "final_success"),
                _pm(r, "best_success"),
                _pm(r, "final_return"),
                *reach,
            ]
        )
    return md_table(head, body)


def _summary_section(sweep: dict, records: list[TrialRecord], late_fraction: float) -> list[str]:
    return [
        "## Summary (summary.csv)",
        "",
        f"Mean +- std over the seeds. Late success: the mean evaluation success over the last "
        f"{late_fraction:.0%} of each run's budget (`raps report --late-fraction`); held: the share of those "
        "evaluations at or above 0.5. Env steps to a threshold: where the running mean of 3 evaluations "
        "after the first gradient update first reaches it (dated at the window's middle evaluation); "
        "evaluations of the untrained policy never count.",
        "",
        *summary_table(sweep, records, late_fraction),
        "",
    ]


def _seed_order(seed) -> tuple:
    try:
        return (0, float(seed), "")
    except (TypeError, ValueError):
        return (1, 0.0, tables.param_text(seed))


def evaluations_table(sweep: dict, records: list[TrialRecord]) -> list[str]:
    """The experiment's post-training evaluations (`evaluations:`, e.g. the final policy on other arms)
    as a markdown table with its caption: per cell, each evaluation's success as mean +- std over the
    seeds and each seed's value; no lines where the experiment has none."""
    names = list(dict.fromkeys(n for r in records for n in r.evaluations))  # the experiment's order
    if not names:
        return []
    cell_axes, cells = tables.cells_of(sweep, [r for r in records if r.status == "done"])
    rows = []
    for key, members in cells.items():
        members = sorted(members, key=lambda r: _seed_order(r.params.get("seed")))
        row = [*key, str(len(members))]
        for name in names:
            values = [float(r.evaluations[name]["success"]) for r in members if name in r.evaluations]
            if not values:
                row.append("-")
                continue
            mean, std = tables.mean_std(values)
            spread = f" +- {std:.2f}" if std is not None else ""
            row.append(f"{mean:.2f}{spread} ({', '.join(f'{v:.2f}' for v in values)})")
        rows.append(row)
    episodes = sorted({int(r.evaluations[n].get("episodes", 0)) for r in records for n in r.evaluations})
    return [
        "Each finished run's final policy, evaluated after training as the experiment's `evaluations:` "
        f"say ({'/'.join(map(str, episodes))} episodes each): success as mean +- std over the seeds, "
        "then each seed's value in seed order.",
        "",
        *md_table([*cell_axes, "seeds", *names], rows),
        "",
    ]


def _evaluations_section(sweep: dict, records: list[TrialRecord]) -> list[str]:
    table = evaluations_table(sweep, records)
    return ["## Post-training evaluations", "", *table] if table else []


def _machine_section(sweep: dict, records: list[TrialRecord]) -> list[str]:
    out = ["## Machine", ""]
    for inv in sweep.get("invocations", []):
        cluster = inv.get("cluster", {})
        nodes = cluster.get("nodes", [])
        where = "local Ray" if not inv.get("address") else f"Ray cluster at {inv['address']}"
        out.append(
            f"- {inv.get('time', '')}: driver {inv.get('driver', {}).get('host', '')} "
            f"({inv.get('driver', {}).get('machine', '')}), {where}, Ray {cluster.get('ray', '')}, "
            f"{len(nodes)} node(s)"
        )
        for n in nodes:
            ran = sum(1 for r in records if r.node_id == n["node_id"])
            out.append(
                f"  - node {n['host']} {n['ip']} ({n['node_id'][:8]}): {n['cpus']:g} CPUs, "
                f"{n['gpus']:g} GPUs, {ran} trial(s)"
            )
    mode = {True: "reproducible mode on", False: "reproducible mode off", None: "mode not recorded"}
    kinds: dict[tuple[str, bool | None], int] = {}
    for r in records:
        if r.launches:
            key = (r.machine or "not recorded", r.reproducible)
            kinds[key] = kinds.get(key, 0) + 1
    for (machine, reproducible), n in kinds.items():
        out.append(f"- {n} trial(s) last ran on {machine} ({mode[reproducible]})")
    return out + [""]


#: The budget flags a time budget is given by: an exact rerun replaces them with the steps reached.
TIME_BUDGETS = ("--max-minutes", "--max-cpu-minutes")


def exact_command(command: list[str], env_steps: int, eval_steps: list[int] | None = None) -> list[str]:
    """A time-budgeted trial's command that reproduces its metrics.csv exactly (timing columns aside):
    the env steps it reached as `--total-steps` and no time budget (`TIME_BUDGETS`), into a new run
    directory beside the trial's. A time budget stops a run at a step that depends on the machine and
    its load; a step budget does not. An `--eval-count` grid laid on that time budget fell at steps that
    depend on them too: given the steps its evaluations fell at (`eval_steps`), the rerun evaluates
    there (`--eval-at`)."""
    timed = any(flag in command for flag in TIME_BUDGETS)
    out, i = [], 0
    while i < len(command):
        if command[i] in TIME_BUDGETS:
            i += 2
            continue
        if command[i] == "--eval-count" and timed and eval_steps:
            out += ["--eval-at", *map(str, eval_steps)]
            i += 2
            continue
        out.append(command[i])
        if command[i] == "--total-steps":
            out.append(str(env_steps))
            i += 1
        elif command[i] == "--run-dir" and i + 1 < len(command):
            out.append(command[i + 1] + "-exact")
            i += 1
        i += 1
    if "--total-steps" not in out:
        out += ["--total-steps", str(env_steps)]
    return out


def _threads_prefix(spec: dict) -> str:
    from raps.sweep.trial import child_env

    env = child_env(spec.get("cpus", 1))
    return " ".join(f"{k}={env[k]}" for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")) + " "


def _what_must_match(record: TrialRecord) -> str:
    """The machines on which a trial's exact rerun matches, in words: in the reproducible mode any
    x86-64 CPU with AVX2 of the same vendor with the same torch build; otherwise the CPU kind it ran on
    with its thread count."""
    if record.reproducible:
        cpu = record.machine_record.get("cpu", {})
        torch = record.machine_record.get("torch", {}).get("torch", "")
        vendor = cpu.get("vendor") or "the same vendor"
        return (
            f"reproducible mode: any x86-64 CPU with AVX2 from {vendor}, torch {torch or 'as recorded'} "
            f"(ran on {record.machine or 'not recorded'})"
        )
    return (
        f"same CPU kind and thread count as it ran on: {record.machine or 'not recorded (see Machine below)'}"
    )


def _exact_rerun(record: TrialRecord, command: list[str]) -> list[str]:
    """`exact_command` of a finished trial, in the kernel mode it ran in: a trial that ran without the
    reproducible mode (before it existed, or with --no-reproducible) reruns with --no-reproducible, as
    `raps train` now pins the kernels by default."""
    evaluated = [int(float(r["env_steps"])) for r in record.rows if r.get("eval_success") not in (None, "")]
    out = exact_command(command, int(float(record.rows[-1]["env_steps"])), evaluated)
    if not record.reproducible and "--no-reproducible" not in out:
        out.append("--no-reproducible")
    return out


def _commands_section(sweep: dict, records: list[TrialRecord]) -> list[str]:
    import shlex

    out = ["## Commands", ""]
    for inv in sweep.get("invocations", []):
        out.append(f"- `{inv.get('command') or '(programmatic)'}` ({inv.get('time', '')})")
    out += ["", "<details><summary>The raps train command of every trial</summary>", "", "```"]
    out += [shlex.join(spec["command"]) for spec in sweep["trials"].values()]
    out += ["```", "", "</details>", ""]
    timed = [
        (r, sweep["trials"][r.id]["command"])
        for r in records
        if r.status == "done" and r.rows and any(f in sweep["trials"][r.id]["command"] for f in TIME_BUDGETS)
    ]
    if timed:
        out += [
            "<details><summary>To reproduce a finished trial's metrics.csv exactly (timing columns aside): "
            "its command with the env steps it reached instead of the time budget, grouped by what the "
            "machine must match (torch's floating-point results differ between kernel paths, and runs part "
            "from the first gradient update; a run outside the reproducible mode also needs its thread "
            "count)</summary>",
            "",
            "```",
        ]
        groups = list(dict.fromkeys(_what_must_match(r) for r, _ in timed))
        for group in groups:
            out.append(f"# {group}")
            out += [
                ("" if r.reproducible else _threads_prefix(sweep["trials"][r.id]))
                + shlex.join(_exact_rerun(r, c))
                for r, c in timed
                if _what_must_match(r) == group
            ]
        out += ["```", "", "</details>", ""]
    return out


def claim_results(
    directory: Path, sweep: dict, records: list[TrialRecord], late_fraction: float | None = None
):
    """The experiment file's claims evaluated (raps.sweep.claims.ClaimResult), or none and why."""
    from raps.sweep.claims import evaluate_claims

    exp, problem = _experiment(directory, sweep)
    if exp is None:
        return [], problem
    if not exp.claims:
        return [], "The experiment file lists no claims."
    return evaluate_claims(exp.claims, exp.axes, exp.grid, records, late_fraction, exp.replicates), ""


CLAIM_COLUMNS = ["claim", "test", "statistic [95% interval]", "runs", "verdict"]


def claim_rows(
    directory: Path, sweep: dict, records: list[TrialRecord], late_fraction: float | None = None
) -> tuple[list[list[str]], str]:
    """The experiment file's claims as table rows (CLAIM_COLUMNS), or no rows and why."""
    results, problem = claim_results(directory, sweep, records, late_fraction)
    return [[r.claim, f"`{r.test}`", r.statistic, r.runs, f"**{r.holds}**"] for r in results], problem


CLAIMS_NOTE = (
    "Each verdict rests on a statistic with its 95% stratified-bootstrap interval (rliable; {reps} "
    "resamples, seeded, so a regenerated report is identical): side against side, the probability of "
    "improvement P(left op right) (ties count half) against 0.5; side against a number, the side's mean. "
    "**holds**: the interval lies on the claim's side; **does not hold**: on the other side (for a strict "
    "claim, a certain tie counts there); **inconclusive**: the interval allows either. Per task, the claim "
    "holds on enough tasks, cannot, or is inconclusive in between; the aggregates are over all its cells "
    "(tasks x seeds). A claim without a `metric` compares late_success."
)
SPLIT_NOTE = (
    " A grid axis with several values that a claim pins on neither side is compared value by value "
    "(its test says so): each value's trials are a cell of their own."
)


ACROSS_NOTE = (
    " A claim *across tasks* is about how many tasks: each task's value is the share of its runs (the "
    "mean of their metric) among the seeds every task has (seeds added later to the tasks a first seed "
    "chose count in the claims per task, not here: they would bias the mean over tasks), the statistic "
    "the mean over tasks (left minus right, paired by task), and its "
    "interval resamples the tasks (a percentile bootstrap, seeded); a task with one run counts as one task. "
    "It compares its sides on the tasks where the sweep runs every side (an arm run on some tasks only: "
    "on those), and is decided once every trial that could enter it has finished (not those seeds)."
)


def _claims_section(
    directory: Path, sweep: dict, records: list[TrialRecord], late_fraction: float
) -> list[str]:
    from raps.sweep.claims import SPLIT_MARK
    from raps.sweep.stats import REPS

    results, problem = claim_results(directory, sweep, records, late_fraction)
    out = ["## Claims", ""]
    if not results:
        return out + [problem, ""]
    rows = [[r.claim, f"`{r.test}`", r.statistic, r.runs, f"**{r.holds}**"] for r in results]
    experiment, _ = _experiment(directory, sweep)
    across = experiment is not None and any("across" in c for c in experiment.claims)
    split = any(SPLIT_MARK in r.test for r in results)
    note = CLAIMS_NOTE.format(reps=REPS) + (ACROSS_NOTE if across else "") + (SPLIT_NOTE if split else "")
    out += [
        f"At the `{sweep['scale']}` scale. " + note,
        "",
        *md_table(CLAIM_COLUMNS, rows),
    ]
    out += ["", "<details><summary>Each claim per task: statistic, interval, runs, verdict</summary>", ""]
    for r in results:
        out += [f"- {r.claim}"] + [f"  - {d}" for d in r.details]
    return out + ["", "</details>", ""]


def _failures_section(records: list[TrialRecord]) -> list[str]:
    counts = {s: sum(r.status == s for r in records) for s in ("done", "failed", "unfinished", "pending")}
    out = [
        "## Trials",
        "",
        ", ".join(f"{n} {s}" for s, n in counts.items() if n) + f" of {len(records)}.",
        "",
    ]
    failed = [r for r in records if r.status in ("failed", "unfinished")]
    if failed:
        rows = [
            [r.id, r.status, r.launches, (r.error.strip().splitlines() or [""])[-1][:200]] for r in failed
        ]
        out += md_table(["trial", "status", "launches", "last error line"], rows) + [""]
    return out


READING = "READING.md"
_HEADING = re.compile(r"#{1,5}\s")
_FENCE = re.compile(r"\s{0,3}(`{3,}|~{3,})")


def _demoted(lines: list[str]) -> list[str]:
    """Markdown headings one level down (h1-h5; h6 stays), leaving fenced code blocks as written."""
    out, fence = [], None
    for line in lines:
        opener = _FENCE.match(line)
        if fence is None and opener:
            fence = opener.group(1)
        elif (
            fence is not None
            and opener
            and opener.group(1)[0] == fence[0]
            and len(opener.group(1)) >= len(fence)
        ):
            fence = None
        elif fence is None and _HEADING.match(line):
            line = "#" + line
        out.append(line)
    return out


def reading_section(out: Path) -> list[str]:
    """The hand-written reading beside the report (`READING.md`), embedded under its own heading (its
    title dropped, its headings one level down); the report only reads that file."""
    path = out / READING
    if not path.is_file():
        return []
    text = path.read_text().strip().splitlines()
    if text and text[0].startswith("# "):
        text = text[1:]
    while text and not text[0].strip():
        text = text[1:]
    if not text:
        return []
    return [f"## Reading (written by hand: {READING})", "", *_demoted(text), ""]


def _claims_use_return(directory: Path, sweep: dict) -> bool:
    """Whether a claim of the sweep's experiment compares returns (then its return curves are drawn)."""
    experiment, _ = _experiment(directory, sweep)
    if experiment is None:
        return False
    metrics = [c.get("metric", "") for c in experiment.claims]
    metrics += [c["right"].get("metric", "") for c in experiment.claims if isinstance(c.get("right"), dict)]
    return any(str(m).endswith("_return") for m in metrics)


def _protocol(config: dict) -> str:
    config = config.get("config", config)
    if config.get("max_cpu_minutes") is not None:
        budget = f"{config['max_cpu_minutes']:g} CPU minutes"
    elif config.get("max_minutes") is not None:
        budget = f"{config['max_minutes']:g} wall-clock minutes"
    else:
        budget = f"{config.get('total_steps', '?')} env steps"
    if config.get("eval_count"):
        cadence = f"{config['eval_count']} evaluations evenly over the budget"
    else:
        cadence = f"an evaluation every {config.get('eval_every', '?')} env steps"
    starts = config.get("eval_starts", "reset")
    starts = "seeded hand offsets (the same for every arm)" if starts == "offsets" else "the task's reset"
    return f"{budget}; {cadence} of {config.get('eval_episodes', '?')} episodes from {starts}"


def protocol_section(sweep: dict, records: list[TrialRecord]) -> list[str]:
    """How each arm was trained and evaluated (its budget, evaluation cadence, episodes and starts),
    and the trials whose CPU share fell below `LOW_CPU_SHARE` (left out of wall-clock claims)."""
    from raps.sweep.claims import LOW_CPU_SHARE, cpu_share
    from raps.sweep.figures import layout, line_label

    _, lines = layout(sweep)
    arms: dict[str, set[str]] = {}
    for r in records:
        if r.status == "done" and r.config:
            arms.setdefault(line_label(r.params, lines), set()).add(_protocol(r.config))
    out = ["## Evaluation protocol", ""]
    for arm, protocols in arms.items():
        out += [f"- {arm}: {p}" for p in sorted(protocols)]
    if len({p for ps in arms.values() for p in ps}) > 1:
        out += [
            "",
            "The arms differ in budget or evaluation cadence: final and late success compare different "
            "amounts of experience, and time to a threshold is dated within one evaluation period of the "
            "arm's own cadence.",
        ]
    done = [r for r in records if r.status == "done"]
    shares = {r.id: cpu_share(r) for r in done}
    unknown = [t for t, v in shares.items() if v is None]
    low = sorted((v, t) for t, v in shares.items() if v is not None and v < LOW_CPU_SHARE)
    out.append("")
    if len(unknown) == len(done):
        out.append(
            "CPU share (CPU time per CPU held over wall-clock) is not recorded for these runs (they "
            "predate it): wall-clock comparisons cannot tell a loaded CPU from a slow arm."
        )
    else:
        out.append(
            f"CPU share (CPU time per CPU held over wall-clock): {len(low)} of {len(done) - len(unknown)} "
            f"trials ran below {LOW_CPU_SHARE:g}"
            + (": " + ", ".join(f"{t} ({v:.2f})" for v, t in low) if low else "")
            + (", left out of wall-clock claims (kept in the others)." if low else ".")
            + (f" Not recorded for {len(unknown)}." if unknown else "")
        )
    return out + [""]


def write_report(
    directory: Path, out: Path | None = None, late_fraction: float | None = None, ceiling: Path | None = None
) -> Path:
    """Figures, REPORT.md and a copy of summary.csv for a sweep directory, in `out` (results.csv /
    summary.csv are refreshed first). `late_fraction`: the share of each run's budget whose evaluations
    make late_success and held (default `raps.sweep.results.LATE_FRACTION`). `ceiling`: a directory of
    plan files (`raps plan --save`) whose solved tasks the per-task figure and table show beside the
    arms."""
    return write_report_with_figures(directory, out, late_fraction, ceiling)[0]


def _trial_config(record: TrialRecord) -> dict:
    return record.config.get("config", record.config)


def _ceiling_by_task(records: list[TrialRecord], ceiling: Path | None) -> tuple[dict[str, int], int | None]:
    """task -> decisions of the planner's plan at the trials' task seed; and the trials' horizon."""
    if ceiling is None:
        return {}, None
    from raps.sweep.ceiling import DEFAULT_HORIZON, load_ceiling

    plans = load_ceiling(ceiling)
    out, horizons = {}, set()
    for r in records:
        config = _trial_config(r)
        task, task_seed = config.get("task"), config.get("task_seed")
        horizons.add(config.get("horizon") or DEFAULT_HORIZON)
        if task is not None and task_seed is not None and (task, int(task_seed)) in plans:
            out[tables.param_text(r.params.get("task", task))] = plans[(task, int(task_seed))].horizon
    return out, (horizons.pop() if len(horizons) == 1 else None)


def _tasks_section(sweep, records, late_fraction, ceiling_dir, ceiling, horizon) -> list[str]:
    """Counts of tasks each arm solved or made progress on (the 50-task figure's), and the planner's."""
    table = task_table(sweep, records, late_fraction)
    tasks = {t for cells in table.values() for t in cells}
    if len(tasks) < 8:
        return []
    out = [
        "## Tasks solved and with progress",
        "",
        "Per run: **solved** = late success >= 0.8; **progress** = some evaluation after the first "
        "gradient update succeeded (success > 0). A task counts for an arm where any of its runs did (a "
        "task given more seeds has more chances); the claims across tasks weigh each task by the share "
        "of its runs among the seeds every task has instead.",
        "",
    ]
    rows = [[arm, str(len(cells)), count_text(cells)] for arm, cells in table.items()]
    out += md_table(["arm", "tasks with finished runs", "tasks"], rows)
    if ceiling_dir is not None:
        fits = sum(1 for d in ceiling.values() if horizon is None or d <= horizon)
        out += [
            "",
            f"Ceiling: the privileged planner (`raps plan`, plans in `{ceiling_dir}`) solves {fits} of "
            f"these tasks within {f'{horizon} decisions' if horizon else 'the runs horizon'}"
            + (f" and {len(ceiling) - fits} more only with longer plans" if len(ceiling) > fits else "")
            + f" ({len(tasks)} tasks with finished runs).",
        ]
    return out + [""]


def write_report_with_figures(
    directory: Path, out: Path | None = None, late_fraction: float | None = None, ceiling: Path | None = None
) -> tuple[Path, list[Path]]:
    """`write_report`, also returning the figures it drew (in the report's order)."""
    directory = Path(directory)
    late_fraction = tables.check_late_fraction(late_fraction)
    if (directory / "runs").is_dir():
        tables.write_results(directory, late_fraction)
    sweep, records = tables.load_records(directory)
    out = Path(out) if out is not None else directory / "report"
    out.mkdir(parents=True, exist_ok=True)
    if (directory / "summary.csv").is_file() and out.resolve() != directory.resolve():
        shutil.copyfile(directory / "summary.csv", out / "summary.csv")  # the report's table, beside it
    figures = plot_curves(sweep, records, out)
    if _claims_use_return(directory, sweep):
        figures += plot_curves(sweep, records, out, y="eval_return", stem="return")
    usage = plot_usage(sweep, records, out)
    unique = plot_unique(sweep, records, out)
    figures += usage + ([unique] if unique else []) + [plot_final_bars(sweep, records, out)]
    figures += plot_aggregates(sweep, records, out, late_fraction)  # several tasks only
    ceiling_tasks, horizon = _ceiling_by_task(records, ceiling)
    counts = plot_task_counts(sweep, records, out, late_fraction, ceiling_tasks, horizon)  # many tasks
    figures += [counts] if counts else []
    lines = [f"# Sweep {sweep['name']} ({sweep['scale']} scale)", ""]
    lines += reading_section(out)
    lines += (
        _failures_section(records)
        + _summary_section(sweep, records, late_fraction)
        + protocol_section(sweep, records)
        + _evaluations_section(sweep, records)
        + _tasks_section(sweep, records, late_fraction, ceiling, ceiling_tasks, horizon)
        + _claims_section(directory, sweep, records, late_fraction)
    )
    lines += ["## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures]
    if not usage:
        lines.append(
            "\nNo primitive-usage figures: the runs log no `eval_usage_*` columns (or only raw control)."
        )
    lines += [""] + _commands_section(sweep, records) + _machine_section(sweep, records)
    report = out / "REPORT.md"
    report.write_text("\n".join(lines) + "\n")
    return report, figures
