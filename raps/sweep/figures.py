"""The sweep report's figures (PNG): eval success vs env steps, vs wall-clock and vs gradient updates
(`curves_<x>.png`: one panel per task, one line per value of the axes that are neither the task nor a
replicate, e.g. control, algo, dummy, primitive_set: mean +- std band over the replicates); the
evaluation policy's primitive usage over training (`usage_<line>.png`, share of each primitive's calls,
all tasks averaged and per task) and its unique primitives per episode (`unique_primitives.png`), when
the runs log `eval_usage_*` / `eval_unique_primitives`; final success per task as bars
(`final_success.png`, for many tasks the 50-task Meta-World figure).

Curves over seeds are averaged on a common grid from the earliest first point up to the shortest
seed's last point (linear interpolation between logged evaluations; a seed's first value is held before
its first point), so that a band never extrapolates a seed past its end."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from raps.sweep import results as tables
from raps.sweep import stats
from raps.sweep.results import TrialRecord, param_text

X_LABELS = {
    "env_steps": "environment steps",
    "wall_time": "wall-clock (s)",
    "cpu_time": "CPU time per CPU held (s)",
    "updates": "gradient updates",
}
GRID_POINTS = 40


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def layout(sweep: dict) -> tuple[str | None, list[str]]:
    """The panel axis (task, if an axis) and the line axes (every other axis but the replicates)."""
    axes = sweep["axes"]
    panel = "task" if "task" in axes else None
    lines = [a for a in axes if a != panel and a not in sweep.get("replicates", ["seed"])]
    return panel, lines


def line_label(params: dict, lines: list[str]) -> str:
    if not lines:
        return "all"
    return ", ".join(
        param_text(params.get(a)) if len(lines) < 3 else f"{a}={param_text(params.get(a))}" for a in lines
    )


def _series(record: TrialRecord, x: str, y: str) -> tuple[list[float], list[float]]:
    xs, ys = [], []
    for row in record.rows:
        try:
            xv, yv = float(row[x]), float(row[y])
        except (KeyError, TypeError, ValueError):
            continue
        xs.append(xv)
        ys.append(yv)
    return xs, ys


def band(series: list[tuple[list[float], list[float]]]):
    """Mean and std over seeds on a common x grid (up to the shortest seed's last x): the usage
    figures' shares; success curves are drawn with `curve`."""
    series = [(x, y) for x, y in series if x]
    if not series:
        return None
    if len(series) == 1:
        x, y = series[0]
        return np.asarray(x), np.asarray(y), np.zeros(len(y))
    start, end = min(x[0] for x, _ in series), min(x[-1] for x, _ in series)
    if end <= start:  # a seed that ends before another starts: hold last values rather than draw a dot
        end = max(x[-1] for x, _ in series)
    grid = np.linspace(start, end, GRID_POINTS)
    values = np.stack([np.interp(grid, x, y) for x, y in series])
    return grid, values.mean(0), values.std(0, ddof=1)


def _panels(records: list[TrialRecord], panel: str | None) -> dict[str, list[TrialRecord]]:
    out: dict[str, list[TrialRecord]] = {}
    for r in records:
        out.setdefault(param_text(r.params.get(panel)) if panel else "all", []).append(r)
    return out


def _figure(n: int, width: float = 3.4, height: float = 2.7):
    plt = _plt()
    cols = min(n, 8 if n > 20 else 5)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, height * rows), squeeze=False, sharey=True)
    flat = list(axes.flat)
    for ax in flat[n:]:
        ax.set_visible(False)
    return plt, fig, flat[:n]


#: Matplotlib's ten default colours, then ten more that none of them resembles: Kitchen has 12
#: primitives, and a usage figure must tell each apart.
PALETTE = [f"C{i}" for i in range(10)] + [
    "black",
    "magenta",
    "navy",
    "lime",
    "gold",
    "teal",
    "maroon",
    "darkgray",
    "orchid",
    "darkkhaki",
]


def _colors(labels: list[str]) -> dict[str, str]:
    return {label: PALETTE[i % len(PALETTE)] for i, label in enumerate(labels)}


def _save(plt, fig, path: Path, title: str) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    # No "Software" entry (it names matplotlib's version): a redrawn figure is byte-identical.
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)
    return path


def _thousands(ax) -> None:
    """At most five x ticks, thousands as "10k": 50 narrow panels' labels stay apart."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(5))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v / 1000:g}k" if abs(v) >= 1000 else f"{v:g}"))


def _curve_legend(axes) -> None:
    """The first panel's legend, with a key to the dashed stretches where some line has one."""
    from matplotlib.lines import Line2D

    handles, labels = axes[0].get_legend_handles_labels()
    if any(line.get_linestyle() == "--" for ax in axes for line in ax.get_lines()):
        handles.append(Line2D([], [], color="gray", linestyle="--", marker="o", fillstyle="none", ms=4))
        labels.append("dashed from o: fewer seeds\n(a seed's run ended there)")
    axes[0].legend(handles, labels, fontsize=7)


@dataclass(frozen=True)
class Curve:
    """The mean over seeds on a grid, its 95% bootstrap band and the seeds behind each point."""

    grid: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    seeds: np.ndarray
    """How many seeds have run that far at each grid point (a seed ends at its last logged x)."""


def curve(series: list[tuple[list[float], list[float]]], seed: int) -> Curve | None:
    """Mean over seeds from the earliest first x to the longest seed's last x (each seed's end on the
    grid), over the seeds that have run that far (a seed's first value held before its first point),
    with the pointwise 95% percentile interval of a bootstrap over those seeds (`stats.REPS` resamples,
    from `seed`): the band stays inside the values' range, where mean +- std need not."""
    series = [(np.asarray(x, float), np.asarray(y, float)) for x, y in series if len(x)]
    if not series:
        return None
    ends = np.array([x[-1] for x, _ in series])
    start = min(x[0] for x, _ in series)
    grid = np.unique(np.concatenate([np.linspace(start, ends.max(), GRID_POINTS), ends]))
    values = np.stack([np.interp(grid, x, y) for x, y in series])
    running = ends[:, None] >= grid[None, :]
    seeds = running.sum(0)
    mean = np.where(running, values, 0.0).sum(0) / seeds
    low, high = mean.copy(), mean.copy()
    for n in np.unique(seeds[seeds > 1]):
        # Seeds end in order, so the seeds behind a stretch of the grid are known by their count.
        cols, rows = seeds == n, ends >= grid[seeds == n].max()
        low[cols], high[cols] = _bands([values[rows][:, cols]], lambda v: v.mean(0), seed + int(n))
    return Curve(grid, mean, np.minimum(low, mean), np.maximum(high, mean), seeds)


def _plot_lines(
    ax, groups: dict[str, list[TrialRecord]], x: str, y: str, colors: dict, seed_parts: tuple = ()
) -> bool:
    """One line per group: solid while all its seeds are behind the mean, dashed after one has ended
    (an open circle where each ends), and its bootstrap band (`curve`)."""
    drew = False
    for label, members in groups.items():
        series = [s for s in (_series(r, x, y) for r in members) if s[0]]  # pending trials: no rows
        result = curve(series, stats.seed_of("curve", *seed_parts, label, x, y))
        if result is None:
            continue
        full = result.seeds == len(series)
        last = int(np.flatnonzero(full).max())
        ax.plot(result.grid[full], result.mean[full], color=colors[label], label=f"{label} (n={len(series)})")
        if last + 1 < len(result.grid):
            ax.plot(result.grid[last:], result.mean[last:], color=colors[label], linestyle="--")
            drops = np.flatnonzero(np.diff(result.seeds) < 0)
            ax.plot(result.grid[drops], result.mean[drops], "o", color=colors[label], fillstyle="none", ms=4)
        ax.fill_between(result.grid, result.low, result.high, color=colors[label], alpha=0.2, linewidth=0)
        drew = True
    return drew


def _bands(arrays: list[np.ndarray], statistic, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The 95% percentile interval of a vector `statistic(*arrays)`, elementwise, from rliable's
    stratified bootstrap on the seeded generator of `raps.sweep.stats`: each column of each array (a
    task, or a grid point) is resampled over its rows (runs) on its own."""
    resampler = stats._resampler_class()(*arrays, seed=np.random.default_rng(seed))
    with np.errstate(invalid="ignore"):
        bounds = resampler.conf_int(
            lambda *xs: np.asarray(statistic(*xs), float),
            reps=stats.REPS,
            size=stats.CONFIDENCE,
            method="percentile",
        )
    return bounds[0], bounds[1]


def _by_line(records: list[TrialRecord], lines: list[str]) -> dict[str, list[TrialRecord]]:
    out: dict[str, list[TrialRecord]] = {}
    for r in records:
        out.setdefault(line_label(r.params, lines), []).append(r)
    return out


def arm_colors(records: list[TrialRecord], lines: list[str]) -> dict[str, str]:
    """One colour per arm for every figure of a report, in the order the arms' first trials come in the
    sweep (the experiment file's order): an arm whose trials come after every other arm's (a variant
    in an extra grid, a value appended to an axis) takes the next colour and the others keep theirs; a
    value inserted before others shifts the colours of those after it."""
    return _colors(list(_by_line(records, lines)))


def plot_curves(
    sweep: dict, records: list[TrialRecord], out: Path, y: str = "eval_success", stem: str = "curves"
) -> list[Path]:
    """`<stem>_<x>.png` for each x axis: the mean over seeds of `y` with its 95% bootstrap band, one
    panel per task, each line drawn to its longest seed (`_plot_lines`)."""
    panel, lines = layout(sweep)
    panels = _panels(records, panel)
    colors = arm_colors(records, lines)
    paths = []
    for x, xlabel in X_LABELS.items():
        if not any(r.rows and r.rows[-1].get(x) not in (None, "") for r in records):
            continue  # runs from before the axis was logged (cpu_time)
        plt, fig, axes = _figure(len(panels))
        for ax, (name, members) in zip(axes, panels.items()):
            _plot_lines(ax, _by_line(members, lines), x, y, colors, (sweep["name"], name))
            ax.set_title(name, fontsize=9)
            ax.set_xlabel(xlabel)
            _thousands(ax)
            ax.grid(alpha=0.3)
        axes[0].set_ylabel(y.replace("_", " "))
        if y.endswith("success"):
            axes[0].set_ylim(-0.05, 1.05)  # shared by every panel
        _curve_legend(axes)
        title = f"{sweep['name']} ({sweep['scale']}): {y} vs {xlabel}, mean over seeds"
        paths.append(_save(plt, fig, out / f"{stem}_{x}.png", f"{title} (band: 95% bootstrap interval)"))
    return paths


def _usage_columns(records: list[TrialRecord]) -> list[str]:
    seen: list[str] = []
    for r in records:
        for row in r.rows[:1]:
            seen += [
                c
                for c in row
                if c.startswith("eval_usage_")
                and c.removeprefix("eval_usage_") not in tables.LOW_LEVEL_CONTROLS
                and c not in seen
            ]
    return seen


def _share_series(record: TrialRecord, columns: list[str], column: str) -> tuple[list[float], list[float]]:
    xs, ys = [], []
    for row in record.rows:
        try:
            counts = {c: float(row[c]) for c in columns if row.get(c, "") != ""}
        except ValueError:
            continue
        total = sum(counts.values())
        if total > 0 and column in counts:
            xs.append(float(row["env_steps"]))
            ys.append(counts[column] / total)
    return xs, ys


def plot_usage(sweep: dict, records: list[TrialRecord], out: Path) -> list[Path]:
    """Share of the evaluation policy's calls per primitive vs env steps, one figure per line value."""
    panel, lines = layout(sweep)
    paths = []
    for label, members in _by_line(records, lines).items():
        columns = _usage_columns(members)
        if not columns:
            continue
        panels = {"all tasks": members, **_panels(members, panel)} if panel else {"all": members}
        names = [c.removeprefix("eval_usage_") for c in columns]
        colors = _colors(names)
        plt, fig, axes = _figure(len(panels))
        for ax, (name, group) in zip(axes, panels.items()):
            for column, primitive in zip(columns, names):
                result = band([_share_series(r, columns, column) for r in group])
                if result is not None:
                    ax.plot(result[0], result[1], color=colors[primitive], label=primitive)
            ax.set_title(name, fontsize=9)
            ax.set_xlabel("environment steps")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("share of eval calls")
        axes[0].legend(fontsize=6)
        slug = "".join(ch if ch.isalnum() or ch in "-_." else "-" for ch in label)
        paths.append(
            _save(
                plt, fig, out / f"usage_{slug}.png", f"{sweep['name']}: evaluation primitive usage, {label}"
            )
        )
    return paths


def plot_unique(sweep: dict, records: list[TrialRecord], out: Path) -> Path | None:
    panel, lines = layout(sweep)
    with_usage = [r for r in records if r.rows and r.rows[0].get("eval_unique_primitives") is not None]
    with_usage = [r for r in with_usage if _usage_columns([r])]
    if not with_usage:
        return None
    panels = {"all tasks": with_usage, **_panels(with_usage, panel)} if panel else {"all": with_usage}
    colors = arm_colors(records, lines)
    plt, fig, axes = _figure(len(panels))
    for ax, (name, group) in zip(axes, panels.items()):
        _plot_lines(
            ax, _by_line(group, lines), "env_steps", "eval_unique_primitives", colors, (sweep["name"], name)
        )
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("unique primitives / episode")
    _curve_legend(axes)
    return _save(
        plt, fig, out / "unique_primitives.png", f"{sweep['name']}: unique primitives per eval episode"
    )


def plot_final_bars(sweep: dict, records: list[TrialRecord], out: Path) -> Path:
    panel, lines = layout(sweep)
    done = [r for r in records if r.status == "done"]
    tasks = list(_panels(done, panel)) or ["all"]
    labels = list(_by_line(done, lines))
    colors = arm_colors(records, lines)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(6.0, 0.35 * len(tasks) * max(1, len(labels))), 4.0))
    width = 0.8 / max(1, len(labels))
    for j, label in enumerate(labels):
        means, stds = [], []
        for task in tasks:
            values = [
                tables.trial_metrics(r).get("final_success", math.nan)
                for r in done
                if line_label(r.params, lines) == label
                and (not panel or param_text(r.params.get(panel)) == task)
            ]
            values = [v for v in values if not math.isnan(v)]
            mean, std = tables.mean_std(values) if values else (math.nan, None)
            means.append(mean)
            stds.append(std or 0.0)
        positions = np.arange(len(tasks)) + (j - (len(labels) - 1) / 2) * width
        ax.bar(positions, means, width, yerr=stds, color=colors[label], label=label, capsize=2)
    ax.set_xticks(np.arange(len(tasks)))
    ax.set_xticklabels([t.split("-", 1)[-1] for t in tasks], rotation=75 if len(tasks) > 8 else 0, fontsize=7)
    ax.set_ylabel("final eval success")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7)
    return _save(
        plt, fig, out / "final_success.png", f"{sweep['name']} ({sweep['scale']}): final success per task"
    )


#: The per-trial scores of the aggregate figures (`raps.sweep.results.trial_metrics`), the first the main.
SCORES = ("late_success", "final_success")
#: Thresholds of the performance profiles.
TAUS = np.linspace(0.0, 1.0, 101)
#: Up to this many arms every pair is compared; beyond it each arm against the first.
ALL_PAIRS = 4


def arm_scores(
    sweep: dict, records: list[TrialRecord], metric: str, late_fraction: float | None = None
) -> dict[str, dict[str, np.ndarray]]:
    """Each arm's (line's) finished runs' `metric` per task, arms in the sweep's order."""
    panel, lines = layout(sweep)
    fraction = tables.LATE_FRACTION if late_fraction is None else late_fraction
    out: dict[str, dict[str, list[float]]] = {}
    for r in records:
        value = tables.trial_metrics(r, fraction).get(metric) if r.status == "done" else None
        if value is not None and math.isfinite(value):
            task = param_text(r.params.get(panel)) if panel else "all"
            out.setdefault(line_label(r.params, lines), {}).setdefault(task, []).append(value)
    return {arm: {t: np.asarray(v) for t, v in tasks.items()} for arm, tasks in out.items()}


def _by_size(strata: list[np.ndarray]) -> list[np.ndarray]:
    """Tasks with as many runs side by side, one (runs x tasks) array per run count: `_bands` resamples
    each column within itself, as a list of one array per task would, in one draw per resample."""
    sizes = sorted({len(s) for s in strata})
    return [np.stack([s for s in strata if len(s) == n], axis=1) for n in sizes]


def aggregate(strata: list[np.ndarray], statistic, seed: int) -> stats.Interval:
    """`statistic` (`stats.mean`, `stats.iqm`: over all runs) of one arm's tasks with its 95%
    stratified-bootstrap interval (`stats.interval`'s, drawn as `_bands` draws)."""
    point = statistic(*strata)
    if all(len(s) == 1 for s in strata):
        return stats.Interval(point, point, point)
    low, high = _bands(_by_size(strata), lambda *xs: [statistic(*xs)], seed)
    return stats.Interval(point, min(float(low[0]), point), max(float(high[0]), point))


def profile(strata: list[np.ndarray], seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The performance profile (rliable's score distribution): the fraction of all runs with a score
    above each of `TAUS`, and its pointwise 95% stratified-bootstrap band."""

    def fractions(*xs: np.ndarray) -> np.ndarray:
        return np.mean(np.concatenate([np.ravel(x) for x in xs])[:, None] > TAUS[None, :], axis=0)

    point = fractions(*strata)
    if all(len(s) == 1 for s in strata):
        return point, point, point
    low, high = _bands(_by_size(strata), fractions, seed)
    return point, np.minimum(low, point), np.maximum(high, point)


def improvement(left: dict[str, np.ndarray], right: dict[str, np.ndarray], seed: int):
    """P(left > right) over the tasks both arms ran (`stats.improvement`), with its interval, and how
    many tasks that is; None without a common task."""
    tasks = [t for t in left if t in right]
    if not tasks:
        return None
    strata = [left[t] for t in tasks] + [right[t] for t in tasks]
    return stats.interval(strata, stats.improvement(len(tasks)), seed), len(tasks)


def _pairs(arms: list[str]) -> list[tuple[str, str]]:
    if len(arms) <= ALL_PAIRS:
        return [(a, b) for i, a in enumerate(arms) for b in arms[i + 1 :]]
    return [(arms[0], b) for b in arms[1:]]


def _score_text(metric: str, late_fraction: float | None) -> str:
    if metric == "late_success":
        fraction = tables.LATE_FRACTION if late_fraction is None else late_fraction
        return f"late success (mean eval success, last {fraction:.0%} of the budget)"
    return metric.replace("_", " ")


def _interval_rows(ax, rows: list[tuple[str, stats.Interval, str]]) -> None:
    """Horizontal interval bars, the first row on top, each with its point and its numbers."""
    for i, (_, iv, color) in enumerate(rows):
        ax.barh(i, max(iv.high - iv.low, 0.004), left=iv.low, height=0.6, color=color, alpha=0.45)
        ax.plot([iv.point, iv.point], [i - 0.3, i + 0.3], color="black", linewidth=1.5)
        ax.text(1.03, i, iv.text(), va="center", fontsize=7, transform=ax.get_yaxis_transform())
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([label for label, _, _ in rows], fontsize=8)
    ax.set_ylim(len(rows) - 0.5, -0.5)
    ax.set_xlim(-0.02, 1.02)
    ax.grid(axis="x", alpha=0.3)


def _several_tasks(scores: dict[str, dict[str, np.ndarray]]) -> bool:
    return len({t for tasks in scores.values() for t in tasks}) > 1


def plot_aggregates(
    sweep: dict, records: list[TrialRecord], out: Path, late_fraction: float | None = None
) -> list[Path]:
    """For a sweep with several tasks: `aggregate.png` (IQM and mean over all tasks x seeds per arm),
    `profile.png` (performance profiles) and, with two arms or more, `improvement.png` (probability of
    improvement between arms), of each of `SCORES`, with 95% stratified-bootstrap intervals (seeded: a
    redrawn figure is byte-identical)."""
    scores = {m: arm_scores(sweep, records, m, late_fraction) for m in SCORES}
    if not _several_tasks(scores[SCORES[0]]):
        return []
    arms = list(scores[SCORES[0]])
    colors = arm_colors(records, layout(sweep)[1])
    name = f"{sweep['name']} ({sweep['scale']})"
    caption = f"95% stratified-bootstrap intervals ({stats.REPS} resamples of each task's seeds)"
    paths = [
        _plot_aggregate(sweep, scores, arms, colors, out, late_fraction, f"{name}: aggregate, {caption}")
    ]
    paths.append(_plot_profiles(sweep, scores, arms, colors, out, late_fraction, f"{name}: {caption}"))
    if len(arms) > 1:
        paths.append(_plot_improvement(sweep, scores, arms, colors, out, late_fraction, f"{name}: {caption}"))
    return paths


def _runs_text(tasks: dict[str, np.ndarray]) -> str:
    return f"{sum(len(v) for v in tasks.values())} runs, {len(tasks)} tasks"


def _plot_aggregate(sweep, scores, arms, colors, out, late_fraction, title) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(
        len(SCORES), 2, figsize=(11.0, 0.8 + 0.55 * len(arms) * len(SCORES) + 0.6), squeeze=False
    )
    for row, metric in enumerate(SCORES):
        for col, (stat_name, statistic) in enumerate((("IQM", stats.iqm), ("mean", stats.mean))):
            rows = []
            for arm in arms:
                tasks = scores[metric].get(arm)
                if not tasks:
                    continue
                iv = aggregate(
                    list(tasks.values()), statistic, stats.seed_of(sweep["name"], metric, stat_name, arm)
                )
                rows.append((f"{arm}\n({_runs_text(tasks)})", iv, colors[arm]))
            ax = axes[row, col]
            _interval_rows(ax, rows)
            ax.set_title(f"{stat_name} of {_score_text(metric, late_fraction)}", fontsize=8)
            if col:
                ax.set_yticklabels([])
    return _save(plt, fig, out / "aggregate.png", title)


def _plot_profiles(sweep, scores, arms, colors, out, late_fraction, title) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, len(SCORES), figsize=(5.0 * len(SCORES), 3.8), squeeze=False, sharey=True)
    for ax, metric in zip(axes[0], SCORES):
        for arm in arms:
            tasks = scores[metric].get(arm)
            if not tasks:
                continue
            point, low, high = profile(
                list(tasks.values()), stats.seed_of(sweep["name"], metric, "profile", arm)
            )
            ax.step(TAUS, point, where="post", color=colors[arm], label=f"{arm} ({_runs_text(tasks)})")
            ax.fill_between(TAUS, low, high, step="post", color=colors[arm], alpha=0.2, linewidth=0)
        ax.set_xlabel(f"tau: {_score_text(metric, late_fraction)}", fontsize=8)
        ax.set_xlim(0, 1)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("fraction of runs with score > tau")
    return _save(plt, fig, out / "profile.png", f"{title}\nperformance profiles: runs of every task")


def _plot_improvement(sweep, scores, arms, colors, out, late_fraction, title) -> Path:
    plt = _plt()
    pairs = _pairs(arms)
    fig, axes = plt.subplots(
        1, len(SCORES), figsize=(5.5 * len(SCORES), 1.4 + 0.5 * len(pairs)), squeeze=False, sharey=True
    )
    for ax, metric in zip(axes[0], SCORES):
        rows = []
        for left, right in pairs:
            found = improvement(
                scores[metric].get(left, {}),
                scores[metric].get(right, {}),
                stats.seed_of(sweep["name"], metric, "improvement", left, right),
            )
            if found is not None:
                iv, n = found
                rows.append((f"P({left} > {right})\n({n} tasks)", iv, colors[left]))
        _interval_rows(ax, rows)
        ax.axvline(0.5, color="gray", linestyle="--", linewidth=1)
        ax.set_xlabel(f"probability of improvement, {_score_text(metric, late_fraction)}", fontsize=8)
    return _save(
        plt, fig, out / "improvement.png", f"{title}\nP(X > Y): ties count half, averaged over tasks"
    )


#: From this many tasks a report draws the per-task counts figure (the 50-task Meta-World figure).
MANY_TASKS = 8


def task_table(
    sweep: dict, records: list[TrialRecord], late_fraction: float | None = None
) -> dict[str, dict[str, dict[str, float]]]:
    """Per arm and task: runs, mean late_success, and the shares of runs with progress and solved."""
    panel, lines = layout(sweep)
    fraction = tables.LATE_FRACTION if late_fraction is None else late_fraction
    cells: dict[str, dict[str, list[dict]]] = {}
    for r in records:
        if r.status != "done" or not panel:
            continue
        m = tables.trial_metrics(r, fraction)
        if "late_success" in m:
            task = param_text(r.params.get(panel))
            cells.setdefault(line_label(r.params, lines), {}).setdefault(task, []).append(m)
    return {
        arm: {
            task: {
                "runs": float(len(ms)),
                "late_success": float(np.mean([m["late_success"] for m in ms])),
                "progress": float(np.mean([m["progress"] for m in ms])),
                "solved": float(np.mean([m["solved"] for m in ms])),
            }
            for task, ms in tasks.items()
        }
        for arm, tasks in cells.items()
    }


def count_text(cells: dict[str, dict[str, float]]) -> str:
    """'solved 3, progress 12 of 50 tasks': a task counts where any of its runs did, which the text says
    once a task has several runs (a task given more seeds then has more chances to count)."""
    solved = sum(c["solved"] > 0 for c in cells.values())
    progress = sum(c["progress"] > 0 for c in cells.values())
    several = any(c.get("runs", 1.0) > 1 for c in cells.values())
    return f"solved {solved}, progress {progress} of {len(cells)} tasks" + (
        " (on any run)" if several else ""
    )


def plot_task_counts(
    sweep: dict,
    records: list[TrialRecord],
    out: Path,
    late_fraction: float | None = None,
    ceiling: dict[str, int] | None = None,
    horizon: int | None = None,
) -> Path | None:
    """`tasks.png` for a sweep of many tasks: per task, each arm's mean late success (bars) and share
    of runs that made progress (light bars behind), tasks sorted from the most solved; the legend
    counts the tasks each arm solved or made progress on. `ceiling`: task -> decisions of the
    planner's successful plan (a filled star where it fits `horizon`, an open one where it needed
    more)."""
    table = task_table(sweep, records, late_fraction)
    tasks = sorted({t for cells in table.values() for t in cells})
    if len(tasks) < MANY_TASKS:
        return None
    arms = [a for a in _by_line(records, layout(sweep)[1]) if a in table]
    colors = arm_colors(records, layout(sweep)[1])
    ceiling = ceiling or {}

    def rank(task: str):
        fits = task in ceiling and (horizon is None or ceiling[task] <= horizon)
        best = [table[a].get(task, {}) for a in arms]
        return (
            -max((c.get("late_success", 0.0) for c in best), default=0.0),
            -max((c.get("progress", 0.0) for c in best), default=0.0),
            not fits,
            task not in ceiling,
            task,
        )

    tasks.sort(key=rank)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(8.0, 0.28 * len(tasks) * max(1, len(arms))), 5.6))
    width = 0.8 / max(1, len(arms))
    x = np.arange(len(tasks))
    for j, arm in enumerate(arms):
        cells = table[arm]
        pos = x + (j - (len(arms) - 1) / 2) * width
        progress = [cells.get(t, {}).get("progress", np.nan) for t in tasks]
        late = [cells.get(t, {}).get("late_success", np.nan) for t in tasks]
        ax.bar(pos, progress, width, color=colors[arm], alpha=0.3, linewidth=0)
        ax.bar(pos, late, width, color=colors[arm], label=f"{arm}: {count_text(cells)}")
    if ceiling:
        fits = [i for i, t in enumerate(tasks) if t in ceiling and (horizon is None or ceiling[t] <= horizon)]
        longer = [i for i, t in enumerate(tasks) if t in ceiling and i not in fits]
        label = f"planner solves in {horizon} decisions ({len(fits)})" if horizon else "planner solves"
        ax.plot(fits, [1.08] * len(fits), "k*", markersize=6, label=label)
        if longer:
            longest = max(ceiling[tasks[i]] for i in longer)
            ax.plot(longer, [1.08] * len(longer), "k*", markersize=6, markerfacecolor="none",
                    label=f"planner solves only with up to {longest} decisions ({len(longer)})")  # fmt: skip
    ax.set_xticks(x)
    ax.set_xticklabels([t.split("-", 1)[-1] for t in tasks], rotation=80, fontsize=6)
    ax.set_xlim(-0.6, len(tasks) - 0.4)
    ax.set_ylim(0, 1.15)
    ax.set_ylabel("late success (bars);\nshare of runs with progress (light)")
    # Below the task names, not over the plot: the markers above the bars run the whole width.
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.42), ncol=2, frameon=False)
    title = f"{sweep['name']} ({sweep['scale']}): per task, sorted\n"
    title += "solved: late success >= 0.8; progress: a success after the first update"
    return _save(plt, fig, out / "tasks.png", title)
