"""Learning curves from runs' metrics.csv: success vs env steps, wall-clock and gradient updates."""

from __future__ import annotations

import csv
import json
from pathlib import Path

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
        return label
    except (OSError, KeyError, ValueError):
        return Path(run).name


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
    fig.suptitle(
        title
        or ", ".join(
            sorted(
                {
                    json.loads((Path(r) / "config.json").read_text())["config"]["task"]
                    for r in runs
                    if (Path(r) / "config.json").exists()
                }
            )
        )
    )
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
