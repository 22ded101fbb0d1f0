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
from pathlib import Path

from raps.sweep import results as tables
from raps.sweep.results import TrialRecord, param_text

X_LABELS = {"env_steps": "environment steps", "wall_time": "wall-clock (s)", "updates": "gradient updates"}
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
    """Mean and std over seeds on a common x grid (up to the shortest seed's last x)."""
    import numpy as np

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
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _plot_lines(ax, groups: dict[str, list[TrialRecord]], x: str, y: str, colors: dict) -> bool:
    drew = False
    for label, members in groups.items():
        series = [s for s in (_series(r, x, y) for r in members) if s[0]]  # pending trials: no rows
        result = band(series)
        if result is None:
            continue
        grid, mean, std = result
        ax.plot(grid, mean, color=colors[label], label=f"{label} (n={len(series)})")
        ax.fill_between(grid, mean - std, mean + std, color=colors[label], alpha=0.2)
        drew = True
    return drew


def _by_line(records: list[TrialRecord], lines: list[str]) -> dict[str, list[TrialRecord]]:
    out: dict[str, list[TrialRecord]] = {}
    for r in records:
        out.setdefault(line_label(r.params, lines), []).append(r)
    return out


def plot_curves(
    sweep: dict, records: list[TrialRecord], out: Path, y: str = "eval_success", stem: str = "curves"
) -> list[Path]:
    """`<stem>_<x>.png` for each x axis: mean +- std over seeds of `y`, one panel per task."""
    panel, lines = layout(sweep)
    panels = _panels(records, panel)
    colors = _colors(sorted(_by_line(records, lines)))
    paths = []
    for x, xlabel in X_LABELS.items():
        plt, fig, axes = _figure(len(panels))
        for ax, (name, members) in zip(axes, panels.items()):
            _plot_lines(ax, _by_line(members, lines), x, y, colors)
            ax.set_title(name, fontsize=9)
            ax.set_xlabel(xlabel)
            ax.grid(alpha=0.3)
        axes[0].set_ylabel(y.replace("_", " "))
        if y.endswith("success"):
            axes[0].set_ylim(-0.05, 1.05)  # shared by every panel
        axes[0].legend(fontsize=7)
        paths.append(
            _save(plt, fig, out / f"{stem}_{x}.png", f"{sweep['name']} ({sweep['scale']}): {y} vs {xlabel}")
        )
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
    colors = _colors(sorted(_by_line(with_usage, lines)))
    plt, fig, axes = _figure(len(panels))
    for ax, (name, group) in zip(axes, panels.items()):
        _plot_lines(ax, _by_line(group, lines), "env_steps", "eval_unique_primitives", colors)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("environment steps")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("unique primitives / episode")
    axes[0].legend(fontsize=7)
    return _save(
        plt, fig, out / "unique_primitives.png", f"{sweep['name']}: unique primitives per eval episode"
    )


def plot_final_bars(sweep: dict, records: list[TrialRecord], out: Path) -> Path:
    import numpy as np

    panel, lines = layout(sweep)
    done = [r for r in records if r.status == "done"]
    tasks = list(_panels(done, panel)) or ["all"]
    labels = sorted(_by_line(done, lines))
    colors = _colors(labels)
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
