"""Learning benchmark on CPU from state: SAC over primitives vs SAC over raw actions, equal wall-clock
budget per run, several seeds and tasks. Runs go in parallel pairs (one torch thread each); results:
curves (success vs wall-clock / env steps / updates) as PNGs and a table in docs/benchmarks.md."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from raps.analysis.plots import load_metrics, plot_runs
from raps.bench.common import append_report


def _command(
    task: str,
    control: str,
    seed: int,
    minutes: float,
    run: Path,
    reward: str,
    task_seed: int | None,
    train_args: tuple[str, ...] = (),
) -> list[str]:
    placement = [] if task_seed is None else ["--task-seed", str(task_seed)]
    return [
        sys.executable,
        "-m",
        "raps.cli",
        "train",
        "--task",
        task,
        "--algo",
        "sac",
        "--control",
        control,
        "--obs",
        "state",
        "--reward",
        reward,
        "--seed",
        str(seed),
        "--total-steps",
        "10000000",
        "--max-minutes",
        str(minutes),
        "--run-dir",
        str(run),
        "--force",
        "--no-progress",
        "--no-video",
        "--eval-every",
        "500" if control == "primitives" else "5000",
        "--log-every",
        "250" if control == "primitives" else "2500",
        "--checkpoint-every",
        "1000000",
        "--eval-episodes",
        "1",
        *placement,
        *train_args,
    ]


#: Flags the benchmark sets itself: `--train-args` may not change them (names and reports would lie).
_OWN_FLAGS = (
    "--task", "--algo", "--control", "--obs", "--reward", "--seed", "--task-seed", "--total-steps",
    "--max-minutes", "--run-dir", "--force", "--resume",
)  # fmt: skip


def _check_train_args(train_args: tuple[str, ...]) -> None:
    for arg in train_args:
        flag = arg.split("=")[0].replace("_", "-")
        if flag in _OWN_FLAGS:
            raise ValueError(
                f"--train-args may not set {flag}: the benchmark sets it (use its own options); "
                f"flags it sets: {list(_OWN_FLAGS)}"
            )


def _check_job(command: list[str]) -> None:
    """Parse and validate one job's `raps train` arguments without running it."""
    import tyro

    from raps.train import TrainConfig, validate

    argv = command[command.index("train") + 1 :]
    try:
        cfg = tyro.cli(TrainConfig, args=argv, prog="raps train")
    except SystemExit:
        raise ValueError(f"bad training arguments for the benchmark: {' '.join(argv)}") from None
    validate(cfg)


def run(
    tasks=("metaworld-drawer-close", "metaworld-sweep-into"),
    seeds=(0, 1, 2),
    minutes: float = 15.0,
    out: Path = Path("bench_out/learning"),
    parallel: int = 2,
    write: bool = True,
    reward: str = "sparse",
    task_seed: int | None = None,
    train_args: tuple[str, ...] = (),
) -> dict:
    import raps
    from raps.suites import check_reward

    # Every job is checked before the first one starts: a bad task would otherwise fail only after hours.
    tasks = tuple(t.strip() for t in tasks)
    known = raps.list_tasks()
    for task in tasks:
        if task not in known:
            raise ValueError(f"unknown task {task!r}; registered tasks: {known}")
        check_reward(task, reward)
    jobs = [(t, c, s) for t in tasks for s in seeds for c in ("primitives", "raw")]
    train_args = tuple(train_args)
    _check_train_args(train_args)
    # Extra training flags (e.g. --sac.her) name the runs, so that runs with other flags stay apart.
    flag_tag = re.sub(r"[^A-Za-z0-9.]+", "-", " ".join(train_args)).strip("-")
    for task, control, seed in jobs:
        _check_job(_command(task, control, seed, minutes, out / "check", reward, task_seed, train_args))
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    runs = {}
    for i in range(0, len(jobs), parallel):
        procs = []
        for task, control, seed in jobs[i : i + parallel]:
            name = f"{task}-{reward}" if reward != "sparse" else task
            name += f"-{control}-s{seed}" + ("" if task_seed is None else f"-t{task_seed}")
            name += f"-{flag_tag}" if flag_tag else ""
            path = out / name
            runs[(task, control, seed)] = path
            path.parent.mkdir(parents=True, exist_ok=True)
            log = open(out / f"{name}.log", "w")
            procs.append(
                subprocess.Popen(
                    _command(task, control, seed, minutes, path, reward, task_seed, train_args),
                    env=env,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                )
            )
        failed = [p.args for p in procs if p.wait() != 0]
        if failed:
            raise RuntimeError(f"{len(failed)} training run(s) failed (logs in {out}): {failed}")
    lines = [
        "| task | control | seed | env steps | updates | final eval success | eval success >= 0.9 at (min) |",
        "|---|---|---|---|---|---|---|",
    ]
    summary = {}
    for (task, control, seed), path in runs.items():
        rows = [r for r in load_metrics(path) if r["eval_success"] != ""]
        hit = next((float(r["wall_time"]) / 60 for r in rows if float(r["eval_success"]) >= 0.9), None)
        final = float(rows[-1]["eval_success"]) if rows else float("nan")
        last = load_metrics(path)[-1]
        summary[(task, control, seed)] = (final, hit)
        lines.append(
            f"| {task} | {control} | {seed} | {last['env_steps']} | {last['updates']} | {final:.2f} | "
            f"{'-' if hit is None else f'{hit:.1f}'} |"
        )
    tag = ("" if reward == "sparse" else f"_{reward}") + ("" if task_seed is None else f"_t{task_seed}")
    tag += f"_{flag_tag.replace('.', '_').replace('-', '_')}" if flag_tag else ""
    placement = "" if task_seed is None else f", placement of task seed {task_seed}"
    for task in tasks:
        png = plot_runs(
            [runs[(task, c, s)] for c in ("primitives", "raw") for s in seeds],
            Path("docs/plots") / f"learning_{task}{tag}.png",
            title=f"SAC from state, {task}, {reward} reward{placement}: primitives vs raw, {minutes:g} min",
        )
        lines.append(f"\n![{task}](plots/{png.name})")
    if write:
        flags = ("" if reward == "sparse" else f" --reward {reward}") + (
            "" if task_seed is None else f" --task-seed {task_seed}"
        )
        flags += f" --train-args='{' '.join(train_args)}'" if train_args else ""
        append_report(
            f"Learning: SAC primitives vs raw from state, {reward} reward{placement} ({minutes:g} min a run)",
            f"raps bench learning --minutes {minutes:g}{flags}",
            lines,
        )
    return summary
