"""Stage 2 of a many-task sweep: more seeds on the tasks where some arm made progress.

The 50-task experiment runs one seed on every task first (stage 1); seeds cost CPU-hours, so the
further seeds go only where a run made progress (an evaluation after the first update succeeded:
`progress` in raps.sweep.results), as the issue's protocol says. This writes that experiment file: the
stage-1 file with a new name and, at the scale, an `extra_grids` entry giving the chosen tasks the new
seeds. Run it with `--reuse STAGE1_SWEEP` so that stage 1's trials are taken, not trained again:

    python scripts/more_seeds.py docs/results/metaworld-50/sweep experiments/metaworld-50.yaml \\
        --seeds 1 2 --out experiments/metaworld-50-seeds.yaml
    raps sweep experiments/metaworld-50-seeds.yaml --reuse docs/results/metaworld-50/sweep --dry-run

The claims across tasks of the report keep to the seeds every task has (stage 1's): the chosen tasks'
extra seeds would bias a mean over tasks (`raps.sweep.claims`); they inform the claims per task.

It refuses while a stage-1 task has no finished run for some arm (the choice would be premature) unless
`--partial`, and never writes over an existing file unless `--force`."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import yaml

from raps.sweep.experiment import load, parse
from raps.sweep.results import experiment_records, param_text, trial_metrics


def progress_by_task(sweep_dir: Path, stage_one, arm_axis: str) -> dict[str, dict[str, list[float]]]:
    """task -> arm -> the finished runs' progress (0/1), from a sweep of `stage_one` (checked)."""
    try:
        records = experiment_records(sweep_dir, stage_one)
    except ValueError as e:
        raise SystemExit(str(e)) from None
    out: dict[str, dict[str, list[float]]] = {}
    for record in records:
        if record.status != "done":
            continue
        task, arm = record.params["task"], param_text(record.params.get(arm_axis))
        out.setdefault(task, {}).setdefault(arm, []).append(trial_metrics(record).get("progress", 0.0))
    return out


def chosen_tasks(progress: dict, tasks: list[str], arms: list[str], partial: bool) -> list[str]:
    missing = [f"{t} ({a})" for t in tasks for a in arms if not progress.get(t, {}).get(a)]
    if missing and not partial:
        shown = ", ".join(missing[:8]) + (f" and {len(missing) - 8} more" if len(missing) > 8 else "")
        raise SystemExit(
            f"stage 1 is not finished: no finished run of {shown}; finish it first (or pass --partial to "
            "choose from the runs so far)"
        )
    return [t for t in tasks if any(any(v > 0 for v in runs) for runs in progress.get(t, {}).values())]


def stage_two_text(text: str, name: str, scale: str, seeds: list[int], tasks: list[str]) -> str:
    """The stage-1 file's text with `name` and the scale's extra grid (the scale block is found by its
    `  <scale>:` line under `scales:`; its other settings stay as they are)."""
    if "extra_grids" in text:
        raise SystemExit("the file already has extra_grids: give stage 1's own file (one seed everywhere)")
    lines = text.splitlines()
    named = [i for i, line in enumerate(lines) if re.match(r"^name:\s*\S", line)]
    at = [i for i, line in enumerate(lines) if line.rstrip() == f"  {scale}:"]
    if len(named) != 1 or len(at) != 1:
        raise SystemExit(f"cannot find one top-level `name:` and one `  {scale}:` scale line in the file")
    lines[named[0]] = f"name: {name}"
    block = [
        f"    # Stage 2 (scripts/more_seeds.py): seeds {seeds} on the {len(tasks)} tasks where a stage-1 run",
        "    # made progress; the grid's trials are stage 1's (raps sweep ... --reuse STAGE1_SWEEP).",
        "    extra_grids:",
        f"      - seed: [{', '.join(map(str, seeds))}]",
        "        task: [" + ", ".join(tasks) + "]",
    ]
    return "\n".join(lines[: at[0] + 1] + block + lines[at[0] + 1 :]) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep", type=Path, help="stage 1's sweep directory or archive")
    parser.add_argument("experiment", type=Path, help="stage 1's experiment file")
    parser.add_argument("--out", type=Path, required=True, help="the stage-2 experiment file to write")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--scale", default="cpu")
    parser.add_argument("--arm-axis", default="control", help="the grid axis of the arms compared")
    parser.add_argument("--name", help="the stage-2 experiment's name (default: <stage 1's>-seeds)")
    parser.add_argument("--partial", action="store_true", help="choose from an unfinished stage 1")
    parser.add_argument("--force", action="store_true", help="write over an existing --out")
    args = parser.parse_args(argv)

    stage_one = load(args.experiment, args.scale)
    if stage_one.grids:
        raise SystemExit(f"{args.experiment} already has extra_grids: give stage 1's own file (one grid)")
    for axis in ("task", "seed", args.arm_axis):
        if axis not in stage_one.grid:
            raise SystemExit(f"{args.experiment}: needs the grid axes task, seed and {args.arm_axis!r}")
    taken = set(stage_one.grid["seed"]) & set(args.seeds)
    if taken:
        raise SystemExit(f"--seeds {sorted(taken)} are stage 1's own seeds; give new ones")
    if len(set(args.seeds)) < len(args.seeds):
        raise SystemExit(f"--seeds repeats a seed: {args.seeds}")
    progress = progress_by_task(args.sweep, stage_one, args.arm_axis)
    arms = [param_text(a) for a in stage_one.grid[args.arm_axis]]
    tasks = chosen_tasks(progress, stage_one.grid["task"], arms, args.partial)
    if not tasks:
        print("no task made progress in stage 1: nothing to add")
        return 1
    if args.out.exists() and not args.force:
        raise SystemExit(f"{args.out} exists; pass --force to write over it")
    text = stage_two_text(
        args.experiment.read_text(), args.name or f"{stage_one.name}-seeds", args.scale, args.seeds, tasks
    )
    try:  # the file must parse, with stage 1's trials first, before anything is written
        stage_two = parse(yaml.safe_load(text), args.scale, source=text, where=str(args.out))
    except ValueError as e:
        raise SystemExit(f"the stage-2 file would not parse: {e}") from None
    ids = [t.id for t in stage_two.trials()]
    added = len(ids) - len(stage_one.trials())
    if ids[: len(stage_one.trials())] != [t.id for t in stage_one.trials()] or added <= 0:
        raise SystemExit("the stage-2 file would not add trials after stage 1's: nothing written")
    args.out.write_text(text)
    print(f"{args.out}: {len(tasks)} tasks x {len(args.seeds)} new seeds: {added} new trials")
    print("tasks: " + ", ".join(tasks))
    return 0


if __name__ == "__main__":
    sys.exit(main())
