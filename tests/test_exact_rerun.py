"""A time-budgeted run with an `eval_count` grid, rerun with `raps report`'s exact command (the env steps
it reached, its evaluations at the steps they fell at), writes the same metrics.csv, timing aside."""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import pytest

from raps.sweep import fields
from raps.sweep.report import exact_command

TIMING_COLUMNS = ("wall_time", "cpu_time", "cpu_share")


def _rows(run) -> list[dict]:
    with open(run / "metrics.csv") as f:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]


def _train(argv: list[str]) -> None:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run(
        [sys.executable, "-m", "raps.cli", "train", *argv],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


@pytest.mark.train_smoke
def test_the_exact_command_of_a_cpu_budgeted_eval_count_run_reproduces_its_metrics(tmp_path):
    overrides = {
        "task": "metaworld-drawer-close",
        "algo": "sac",
        "control": "primitives",
        "obs": "state",
        "horizon": 5,
        "total_steps": 10_000_000,
        "max_cpu_minutes": 0.15,
        "eval_count": 3,
        "eval_episodes": 1,
        "log_every": 25,
        "checkpoint_every": 100_000,
        "video": False,
        "sac.learning_starts": 50,
        "sac.batch_size": 32,
        "sac.buffer_size": 5_000,
        "sac.net_arch": (64, 64),
    }
    command = [
        "raps",
        "train",
        *fields.to_argv(overrides),
        "--run-dir",
        str(tmp_path / "timed"),
        "--no-progress",
    ]
    _train(command[2:])
    timed = _rows(tmp_path / "timed")
    evaluated = [int(r["env_steps"]) for r in timed if r["eval_success"] != ""]
    assert len(evaluated) >= 2 and int(timed[-1]["updates"]) > 0  # a grid on CPU time, with updates
    again = exact_command(command, int(timed[-1]["env_steps"]), evaluated)
    assert "--max-cpu-minutes" not in again and "--eval-count" not in again
    assert again[again.index("--eval-at") + 1 : again.index("--eval-at") + 1 + len(evaluated)] == [
        str(s) for s in evaluated
    ]
    _train(again[2:])
    assert _rows(tmp_path / "timed-exact") == timed


def test_the_exact_command_lays_a_time_grids_evaluations_on_their_steps():
    command = ["raps", "train", "--total-steps", "10000000", "--max-cpu-minutes", "10.0", "--eval-count", "3"]
    assert exact_command(command, 900, [300, 610, 900]) == [
        "raps", "train", "--total-steps", "900", "--eval-at", "300", "610", "900",
    ]  # fmt: skip
    # A step budget's grid already falls at the same steps on every machine: left as it is.
    steps = ["raps", "train", "--total-steps", "900", "--eval-count", "3"]
    assert exact_command(steps, 900, [300, 600, 900]) == steps


def test_eval_at_and_eval_count_exclude_each_other():
    from raps.train import TrainConfig, validate

    with pytest.raises(ValueError, match="eval_at .* and eval_count exclude each other"):
        validate(TrainConfig(task="metaworld-drawer-close", eval_count=3, eval_at=(10, 20)))
