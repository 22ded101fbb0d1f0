"""Learning curves from runs' metrics.csv: success vs env steps, wall-clock and gradient updates; the
evaluation policy's primitive usage over training (the appendix's Figs 12 and 13)."""

from __future__ import annotations

import csv
import json
import warnings
from pathlib import Path

import numpy as np

X_AXES = (
    ("env_steps", "environment steps"),
    ("wall_time", "wall-clock (s)"),
    ("updates", "gradient updates"),
)


def load_metrics(run: Path) -> list[dict]:
    path = Path(run) / "metrics.csv"
    if not path.exists():
        raise ValueError(f"{run} has no metrics.csv")
    with open(path) as f:
        return list(csv.DictReader(f))


def run_label(run: Path) -> str:
    try:
        c = json.loads((Path(run) / "config.json").read_text())["config"]
        label = f"{c['algo']} {c['control']} s{c['seed']}"
        # Settings that differ from the paper's are named, so that compared runs stay apart.
        if c.get("reward", "sparse") != "sparse":
            label += f" {c['reward']}"
        if c.get("start_noise"):
            label += f" starts {c['start_noise']:g}"
            if c.get("start_fraction", 1.0) != 1.0:
                label += f" x{c['start_fraction']:g}"
        if c.get("sac", {}).get("primitive_explore") and c["algo"] == "sac":
            label += f" explore {c['sac']['primitive_explore']:g}"
        if c.get("sac", {}).get("her") and c["algo"] == "sac":
            label += " her"
        if c.get("sac", {}).get("self_imitation") and c["algo"] == "sac":
            label += f" self-imitation {c['sac']['self_imitation']:g}"
            if c["sac"].get("self_imitation_filter"):
                label += " filter"
            if c["sac"].get("self_imitation_capacity", 5000) != 5000:
                label += f" keep {c['sac']['self_imitation_capacity']}"
        if c.get("task_seed") is not None:
            label += f" task seed {c['task_seed']}"
        return label + _primitives_label(c)
    except (OSError, KeyError, ValueError):
        return Path(run).name


def _primitives_label(c: dict) -> str:
    """The primitive ablations of a run's config (appendix Figs 14, 15), empty for the paper's set."""
    label = ""
    if c.get("dummy", "3dof") != "3dof":
        label += " no dummy" if c["dummy"] == "none" else f" dummy {c['dummy']}"
    if c.get("primitive_set"):
        label += " set " + ",".join(c["primitive_set"])
    return label


def plot_runs(runs: list[Path], out: Path, metric: str = "eval_success", title: str | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.4), sharey=True)
    for run in runs:
        rows = [r for r in load_metrics(run) if r.get(metric, "") != ""]
        if not rows:
            continue
        y = [float(r[metric]) for r in rows]
        for ax, (key, label) in zip(axes, X_AXES):
            ax.plot([float(r[key]) for r in rows], y, marker=".", label=run_label(run))
            ax.set_xlabel(label)
    axes[0].set_ylabel(metric.replace("_", " "))
    axes[0].legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title or _tasks_title(runs))
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


USAGE_PREFIX = "eval_usage_"


def load_eval_usage(run: Path) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """A run's evaluation rows: env steps, each primitive's calls per evaluation, and the mean number of
    unique primitives per eval episode (metrics.csv's eval_usage_<name>, eval_unique_primitives)."""
    config = Path(run) / "config.json"
    if config.exists():
        control = json.loads(config.read_text())["config"].get("control", "primitives")
        if control != "primitives":
            raise ValueError(
                f"{run}: primitive usage needs a run over primitives, this one is control={control!r}"
            )
    rows = [r for r in load_metrics(run) if r.get("eval_unique_primitives", "") != ""]
    if not rows:
        raise ValueError(
            f"{run}: metrics.csv has no evaluation usage (eval_usage_<name>, eval_unique_primitives); "
            "runs trained before it was logged have none"
        )
    steps = np.array([float(r["env_steps"]) for r in rows])
    names = [k.removeprefix(USAGE_PREFIX) for k in rows[0] if k.startswith(USAGE_PREFIX)]
    calls = {n: np.array([float(r[USAGE_PREFIX + n]) for r in rows]) for n in names}
    return steps, calls, np.array([float(r["eval_unique_primitives"]) for r in rows])


def _on_grid(grid: np.ndarray, steps: np.ndarray, values: np.ndarray) -> np.ndarray:
    """A run's curve at the common env steps: interpolated inside its own range, NaN outside it (runs
    evaluate at different steps, e.g. Dreamer's collection rounds, and may stop at different lengths)."""
    out = np.interp(grid, steps, values)
    out[(grid < steps[0]) | (grid > steps[-1])] = np.nan
    return out


def usage_curves(runs: list[Path]) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """Eval usage of several runs on the union of their evaluation steps: per primitive (in the order the
    runs name them) its calls per evaluation, shape (runs, steps), NaN where a run has no value (outside
    its range, or a primitive its set lacks); and the unique primitives per episode, shape (runs, steps)."""
    loaded = [load_eval_usage(r) for r in runs]
    grid = np.unique(np.concatenate([steps for steps, _, _ in loaded]))
    names = list(dict.fromkeys(n for _, calls, _ in loaded for n in calls))
    missing = np.full(len(grid), np.nan)
    calls = {
        n: np.stack([_on_grid(grid, s, c[n]) if n in c else missing for s, c, _ in loaded]) for n in names
    }
    unique = np.stack([_on_grid(grid, s, u) for s, _, u in loaded])
    return grid, calls, unique


def plot_usage(runs: list[Path], out: Path) -> list[Path]:
    """The evaluation policy's primitive usage vs env steps, over `runs`: `<out stem>_eval_usage.png`
    (calls of each primitive per evaluation, mean over the runs; appendix Fig 12) and
    `<out stem>_eval_unique_primitives.png` (unique primitives per eval episode, mean +- std over the
    runs; Fig 13). Returns the two paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid, calls, unique = usage_curves(runs)
    stem = Path(out).with_suffix("").as_posix()
    title = f"{_tasks_title(runs)} ({len(runs)} run{'s' if len(runs) > 1 else ''})"
    paths = [Path(f"{stem}_eval_usage.png"), Path(f"{stem}_eval_unique_primitives.png")]
    paths[0].parent.mkdir(parents=True, exist_ok=True)

    fig, ax = plt.subplots(figsize=(7, 4))
    for name, values in calls.items():
        ax.plot(grid, _over_runs(values)[0], marker=".", label=name)
    ax.set_ylabel("calls per evaluation (mean over runs)")
    ax.legend(fontsize=7, ncol=2)
    _finish(fig, ax, title, paths[0])

    fig, ax = plt.subplots(figsize=(7, 4))
    mean, std = _over_runs(unique)
    ax.plot(grid, mean, marker=".", label="mean over runs")
    ax.fill_between(grid, mean - std, mean + std, alpha=0.25, label="+- std")
    ax.set_ylabel("unique primitives per eval episode")
    ax.legend(fontsize=7)
    _finish(fig, ax, title, paths[1])
    return paths


def _over_runs(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and std over runs (axis 0) of the runs that have a value; NaN where none has."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column: no run has that value
        return np.nanmean(values, axis=0), np.nanstd(values, axis=0)


def _tasks_title(runs: list[Path]) -> str:
    tasks = set()
    for run in runs:
        config = Path(run) / "config.json"
        if config.exists():
            tasks.add(json.loads(config.read_text())["config"]["task"])
    return ", ".join(sorted(tasks))


def _finish(fig, ax, title: str, path: Path) -> None:
    import matplotlib.pyplot as plt

    ax.set_xlabel("environment steps")
    ax.grid(alpha=0.3)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
