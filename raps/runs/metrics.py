"""metrics.csv: one row per log interval, the same columns for every algorithm."""

from __future__ import annotations

import csv
import shutil
import time
from pathlib import Path


class MetricsLog:
    """metrics.csv: one row per log interval. Columns: env steps, low-level steps, gradient updates,
    wall-clock, CPU time (`cpu_time`: CPU seconds per CPU held, cumulative) and CPU share (`cpu_share`:
    CPU time over wall-clock since the previous row, per CPU held: 1 is a run that had its CPUs to itself
    and kept them busy), train/eval return and success, cumulative primitive usage counts of training
    (`usage_<name>`), and on rows with an evaluation the evaluation policy's usage: the mean number of
    unique primitives per eval episode and the call counts over that evaluation's episodes
    (`eval_unique_primitives`, `eval_usage_<name>`; appendix Figs 12, 13)."""

    def __init__(self, path: Path, primitive_names: list[str]):
        self.path = path
        self.usage_columns = [f"usage_{n}" for n in primitive_names]
        self.eval_usage_columns = ["eval_unique_primitives"] + [f"eval_usage_{n}" for n in primitive_names]
        self.columns = (
            [
                "env_steps",
                "low_level_steps",
                "updates",
                "wall_time",
                "cpu_time",
                "cpu_share",
                "episodes",
                "train_return",
                "train_success",
                "eval_return",
                "eval_success",
            ]
            + self.usage_columns
            + self.eval_usage_columns
        )

    def start(self, keep_rows_upto: int | None) -> None:
        """New file, or (resume) keep the rows up to the checkpoint and save the rest aside."""
        if keep_rows_upto is None or not self.path.exists():
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(self.columns)
            return
        with open(self.path, newline="") as f:
            rows = list(csv.DictReader(f))
        keep = [r for r in rows if int(r["env_steps"]) <= keep_rows_upto]
        if len(keep) < len(rows):
            shutil.copy(self.path, self.path.with_name(f"metrics.before-resume-{int(time.time())}.csv"))
        with open(self.path, "w", newline="") as f:
            # Rows of an older run lack the newer columns (left empty) and may carry a renamed one
            # (joint_velocity runs once logged an always-zero usage_raw), which is dropped.
            writer = csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(keep)

    def append(self, row: dict) -> None:
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns).writerow({k: row.get(k, "") for k in self.columns})


def eval_usage_row(stats: dict, names: list[str]) -> dict:
    """metrics.csv columns of one evaluation's primitive usage (`summarize` output): the mean number of
    unique primitives per episode and each primitive's calls summed over the evaluation's episodes."""
    row = {"eval_unique_primitives": stats["unique_per_episode"]}
    row.update({f"eval_usage_{name}": int(stats["usage"].get(name, 0)) for name in names})
    return row


def eval_usage_tag(column: str) -> str:
    """TensorBoard tag of an eval usage column: eval_usage/<name>, eval_usage/unique_primitives."""
    return "eval_usage/" + column.removeprefix("eval_usage_").removeprefix("eval_")
