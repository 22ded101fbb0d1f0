"""Learning benchmark on CPU from state: SAC over primitives vs SAC over raw actions, equal wall-clock
budget per run, several seeds and tasks. A thin use of `raps sweep`: the runs are the trials of a local
sweep (two at a time, one CPU and one torch thread each) in `bench_out/learning/<sweep name>-cpu/`;
results: curves (success vs wall-clock / env steps / updates) as PNGs and a table (printed; with
`--record FILE` appended to FILE, the curves in its directory's plots/)."""

from __future__ import annotations

import re
from pathlib import Path

from raps.analysis.plots import load_metrics, plot_runs
from raps.bench.common import append_report, recorded_to


def _data(
    tasks, seeds, minutes: float, reward: str, task_seed: int | None, train_args: tuple[str, ...], name: str
):
    """The benchmark as an experiment (a mapping, as an experiment file would hold it)."""
    from raps.sweep.fields import overrides_from_argv, plain

    try:
        extra = {k: plain(v) for k, v in overrides_from_argv(list(train_args)).items()}
    except ValueError as e:
        raise ValueError(f"bad training arguments for the benchmark: {e}") from None
    base = {
        "algo": "sac",
        "obs": "state",
        "reward": reward,
        "total_steps": 10_000_000,
        "max_minutes": minutes,
        "video": False,
        "checkpoint_every": 1_000_000,
        "eval_episodes": 1,
    }
    if task_seed is not None:
        base["task_seed"] = task_seed
    per_control = {
        "primitives": {"eval_every": 500, "log_every": 250},
        "raw": {"eval_every": 5000, "log_every": 2500},
    }
    # --train-args win over the benchmark's per-control defaults, as they did on the command line.
    when = [
        {"if": {"control": c}, "set": {k: v for k, v in settings.items() if k not in extra}}
        for c, settings in per_control.items()
    ]
    return {
        "name": name,
        "description": "raps bench learning: SAC primitives vs raw from state",
        "base": {**base, **extra},
        "grid": {"task": list(tasks), "seed": list(seeds), "control": ["primitives", "raw"]},
        "when": when,
        "resources": {"cpus": 1},
        "max_failures": 0,
        "scales": {"cpu": {}},
    }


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


def _sweep_name(reward: str, task_seed: int | None, flag_tag: str) -> str:
    """Reward, placement and extra training flags name the sweep, so runs of other settings stay apart."""
    name = "learning" + (f"-{reward}" if reward != "sparse" else "")
    name += "" if task_seed is None else f"-t{task_seed}"
    return name + (f"-{flag_tag}" if flag_tag else "")


def _summary_table(runs: dict) -> tuple[list[str], dict]:
    lines = [
        "| task | control | seed | env steps | updates | final eval success | eval success >= 0.9 at (min) |",
        "|---|---|---|---|---|---|---|",
    ]
    summary = {}
    for (task, control, seed), path in runs.items():
        metrics = load_metrics(path)
        rows = [r for r in metrics if r["eval_success"] != ""]
        hit = next((float(r["wall_time"]) / 60 for r in rows if float(r["eval_success"]) >= 0.9), None)
        final = float(rows[-1]["eval_success"]) if rows else float("nan")
        last = metrics[-1]
        summary[(task, control, seed)] = (final, hit)
        lines.append(
            f"| {task} | {control} | {seed} | {last['env_steps']} | {last['updates']} | {final:.2f} | "
            f"{'-' if hit is None else f'{hit:.1f}'} |"
        )
    return lines, summary


def _train(data: dict, parallel: int, out: Path) -> dict:
    """Run the benchmark's sweep; (task, control, seed) -> run directory."""
    import yaml

    from raps.sweep.experiment import parse
    from raps.sweep.runner import SweepOptions, run_sweep

    exp = parse(data, "cpu", source=yaml.safe_dump(data, sort_keys=False), where="raps bench learning")
    options = SweepOptions(
        storage=out, max_concurrent=parallel, replace=True, verbose=1, command="raps bench learning"
    )
    outcome = run_sweep(exp, options)
    if outcome.failed or outcome.unfinished:
        raise RuntimeError(
            f"{len(outcome.failed) + len(outcome.unfinished)} training run(s) failed (logs in "
            f"{outcome.directory / 'trials'}): {outcome.failed or outcome.unfinished}"
        )
    return {
        (t.params["task"], t.params["control"], t.params["seed"]): outcome.directory / "runs" / t.id
        for t in exp.trials()
    }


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
    # Every run is checked before the first one starts (the sweep validates all trials up front).
    tasks, train_args = tuple(t.strip() for t in tasks), tuple(train_args)
    _check_train_args(train_args)
    flag_tag = re.sub(r"[^A-Za-z0-9.]+", "-", " ".join(train_args)).strip("-")
    name = _sweep_name(reward, task_seed, flag_tag)
    runs = _train(_data(tasks, seeds, minutes, reward, task_seed, train_args, name), parallel, out)
    lines, summary = _summary_table(runs)
    tag = ("" if reward == "sparse" else f"_{reward}") + ("" if task_seed is None else f"_t{task_seed}")
    tag += f"_{flag_tag.replace('.', '_').replace('-', '_')}" if flag_tag else ""
    placement = "" if task_seed is None else f", placement of task seed {task_seed}"
    # The curves go beside the file the report is recorded in (docs/plots for docs/benchmarks.md), or
    # into `out` when it is only printed.
    record = recorded_to() if write else None
    plots = (record.parent if record is not None else Path(out)) / "plots"
    for task in tasks:
        png = plot_runs(
            [runs[(task, c, s)] for c in ("primitives", "raw") for s in seeds],
            plots / f"learning_{task}{tag}.png",
            title=f"SAC from state, {task}, {reward} reward{placement}: primitives vs raw, {minutes:g} min",
        )
        lines.append(f"\n![{task}](plots/{png.name})" if record is not None else f"\n- curves: {png}")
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
