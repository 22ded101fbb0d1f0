"""The demonstrations arm of a many-task sweep: RL over primitives from the planner's solutions.

The 50-task issue's third arm: primitives with the planner's solution of each task as demonstrations
(`sac.demos` episodes replayed from `sac.demo_plans`, cloned into the actor for `sac.bc_steps`, and kept
in the self-imitation store so that SAC's updates do not forget them: a cloned actor alone was
forgotten within ~100 updates, docs/benchmarks.md), on the tasks the planner solves within the
horizon and plain RL over primitives did not solve (not every finished run of the sweep reached late
success >= 0.8). This writes that experiment file from the sweep's own file (stage 1's or stage 2's):
the same trials under a new `variant` axis (`rl`, which sets nothing, so `--reuse` takes the finished
ones), an extra grid of the `plan-demos` variant on the chosen tasks and seeds, every claim pinned to
`variant: rl` (as it was meant), and, at the scale, one more claim across the arm's tasks: that it
solves some of them (against 0, not against plain RL's runs: those chose the tasks by failing on them,
so a comparison with them would favour the new arm by construction; the report still lists both per
task):

    python scripts/demos_arm.py docs/results/metaworld-50/sweep experiments/metaworld-50.yaml \\
        --plans docs/results/metaworld-50/plans --out experiments/metaworld-50-demos.yaml
    raps sweep experiments/metaworld-50-demos.yaml --reuse docs/results/metaworld-50/sweep --dry-run

The plans replay from the task's own reset, while the evaluations start from moved hands (`eval_starts:
offsets`, up to 3 cm): replayed open loop from 5 such starts, the committed plans of door-lock succeed
from none, dial-turn's and drawer-open's from 1, button-press's and coffee-button's from 4. What the arm
measures is whether RL over primitives turns one start's solution into a policy.

The written file is YAML dumped from the parsed one: the source file's comments are not kept (a header
says where it came from). It refuses while a task has no finished run over primitives or a primitive
trial is still to run (the choice would be premature) unless `--partial`, and never writes over an
existing file unless `--force`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from raps.sweep import fields
from raps.sweep.archive import sweep_label
from raps.sweep.experiment import load, parse
from raps.sweep.results import experiment_records, param_text, trial_metrics

RL, DEMOS = "rl", "plan-demos"
PRIMITIVES = "primitives"


def solved_by_task(sweep_dir: Path, experiment) -> tuple[dict[str, list[float]], list[str]]:
    """(task -> the finished primitive runs' `solved` (0/1), the primitive trials not finished yet), from
    a sweep of `experiment` (checked)."""
    try:
        records = experiment_records(sweep_dir, experiment)
    except ValueError as e:
        raise SystemExit(str(e)) from None
    out: dict[str, list[float]] = {}
    waiting = []
    for record in records:
        if param_text(record.params.get("control")) != PRIMITIVES:
            continue
        if record.status == "done":
            out.setdefault(record.params["task"], []).append(trial_metrics(record).get("solved", 0.0))
        elif record.status in ("pending", "unfinished"):
            waiting.append(record.id)
    return out, waiting


def demo_settings(plans: Path, episodes: int, bc_steps: int, self_imitation: float) -> dict:
    return {
        "sac.demos": episodes,
        "sac.demo_plans": str(plans),
        "sac.bc_steps": bc_steps,
        "sac.self_imitation": self_imitation,
    }


def missing_plan(overrides: dict, settings: dict) -> str:
    """Why `sac.demo_plans` has no plan for this trial's task and placement within its horizon ("" if it
    has one)."""
    from raps.agents.sb3.options import demonstration_plans
    from raps.train import derive

    cfg = fields.build_config({**overrides, **settings})
    try:
        demonstration_plans(cfg, derive(cfg).horizon)
    except ValueError as e:
        return str(e)
    return ""


def chosen_tasks(
    experiment, solved: dict, waiting: list[str], settings: dict, seeds: list[int], partial: bool
) -> tuple[list, list]:
    """(tasks for the arm, tasks left out with why): a plan within the horizon, not solved by every run."""
    tasks = [t for t in experiment.grid["task"]]
    missing = [t for t in tasks if not solved.get(t)]
    if missing and not partial:
        shown = ", ".join(missing[:8]) + (f" and {len(missing) - 8} more" if len(missing) > 8 else "")
        raise SystemExit(
            f"the sweep has no finished run over primitives of {shown}; finish it first (or pass --partial "
            "to choose from the runs so far)"
        )
    if waiting and not partial:
        raise SystemExit(
            f"the sweep has {len(waiting)} primitive trials still to finish (e.g. {waiting[0]}): a task's "
            "later seeds could still solve it; finish it first (or pass --partial)"
        )
    trial_of = {
        (t.params["task"], t.params.get("seed")): t
        for t in experiment.trials()
        if param_text(t.params.get("control")) == PRIMITIVES
    }
    chosen, left_out = [], []
    for task in tasks:
        runs = solved.get(task, [])
        if not runs:
            left_out.append((task, "no finished run yet"))
        elif all(v > 0 for v in runs):
            left_out.append((task, f"plain RL solved it ({len(runs)} of {len(runs)} runs)"))
        elif why := next(
            (w for s in seeds if (w := missing_plan(trial_of[(task, s)].overrides, settings))), ""
        ):
            left_out.append((task, why))
        else:
            chosen.append(task)
    return chosen, left_out


def _pin_rl(claims: list) -> None:
    for claim in claims or []:
        for side in ("left", "right"):
            if isinstance(claim.get(side), dict):
                claim[side].setdefault("variant", RL)


def demos_data(raw: dict, name: str, scale: str, settings: dict, tasks: list[str], seeds: list[int]) -> dict:
    """The source file's data with the variant axis, the demonstrations' extra grid and claims."""
    grid = raw.get("grid") or {}
    if (
        "variants" in raw
        or "variant" in grid
        or any("variants" in s for s in (raw.get("scales") or {}).values())
    ):
        raise SystemExit("the file already has variants: give the sweep's own file (arms on `control`)")
    if "control" not in grid or "task" not in grid:
        raise SystemExit("the file's top-level grid needs the task and control axes")
    out = dict(raw)
    out["name"] = name
    new_grid = {}
    for axis, values in grid.items():
        new_grid[axis] = values
        if axis == "control":
            new_grid["variant"] = [RL]
    out["grid"] = new_grid
    # Right after the grid, before the scales, as a reader of the file looks for it.
    keys = list(out)
    at_grid = keys.index("grid") + 1
    out = {k: out[k] for k in keys[:at_grid]} | {"variants": {RL: {}, DEMOS: settings}}
    out |= {k: raw[k] for k in keys[at_grid:]}
    _pin_rl(out.get("claims"))
    for block in (out.get("scales") or {}).values():
        _pin_rl((block or {}).get("claims"))
    at = (out.get("scales") or {}).get(scale)
    if at is None:
        raise SystemExit(f"the file has no {scale!r} scale")
    at.setdefault("extra_grids", []).append(
        {"variant": [DEMOS], "control": [PRIMITIVES], "task": list(tasks), "seed": list(seeds)}
    )
    # Against 0, not against plain RL's runs: the tasks were chosen because those runs did not solve
    # them, so a comparison with the same runs would favour the new arm by construction.
    at.setdefault("claims", []).append(
        {
            "claim": "With the planner's solutions as demonstrations, RL over primitives solves some of the "
            "tasks that plain RL over primitives did not (the tasks it was run on)",
            "metric": "solved",
            "left": {"control": PRIMITIVES, "variant": DEMOS},
            "op": ">",
            "right": 0,
            "across": "task",
        }
    )
    return out


def new_trials(text: str, data: dict, source, scale: str, out: Path) -> int:
    """How many trials the file adds to the source's at `scale`, once it parses at every scale and holds
    the source's trials unchanged there (else SystemExit: nothing is written)."""
    try:
        parsed = {
            s: parse(yaml.safe_load(text), s, source=text, where=f"{out} at the {s} scale")
            for s in data["scales"]
        }
    except ValueError as e:
        raise SystemExit(f"the demonstrations file would not parse: {e}") from None
    same = [t for t in parsed[scale].trials() if t.params.get("variant") == RL]
    if [fields.build_config(t.overrides) for t in same] != [
        fields.build_config(t.overrides) for t in source.trials()
    ]:
        raise SystemExit("the file's rl trials would not be the source's: nothing written")
    return len(parsed[scale].trials()) - len(same)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("sweep", type=Path, help="the sweep directory or archive of the experiment file")
    parser.add_argument("experiment", type=Path, help="the sweep's experiment file (stage 1's or 2's)")
    parser.add_argument(
        "--plans", type=Path, required=True, help="the planner's plan files (raps plan --save)"
    )
    parser.add_argument("--out", type=Path, required=True, help="the experiment file to write")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="of the grid's seeds (default 0)")
    parser.add_argument("--demos", type=int, default=20, help="demonstration episodes (sac.demos)")
    parser.add_argument("--bc-steps", type=int, default=2000, help="behaviour-cloning steps (sac.bc_steps)")
    parser.add_argument("--self-imitation", type=float, default=5.0, help="its weight (sac.self_imitation)")
    parser.add_argument("--scale", default="cpu")
    parser.add_argument("--name", help="the experiment's name (default: <the file's>-demos)")
    parser.add_argument("--partial", action="store_true", help="choose from an unfinished sweep")
    parser.add_argument("--force", action="store_true", help="write over an existing --out")
    args = parser.parse_args(argv)

    source = load(args.experiment, args.scale)
    for axis in ("task", "seed", "control"):
        if axis not in source.grid:
            raise SystemExit(f"{args.experiment}: needs the grid axes task, seed and control")
    if source.variants or "variant" in source.grid:
        raise SystemExit(
            f"{args.experiment} already has variants: give the sweep's own file (arms on `control`)"
        )
    if PRIMITIVES not in [param_text(c) for c in source.grid["control"]]:
        raise SystemExit(f"{args.experiment}: no {PRIMITIVES!r} arm on the control axis")
    # The seeds every task has: the claim compares the arms on them (raps.sweep.claims).
    first_seeds = list(source.grid["seed"]) if not source.grids else list(source.grids[0]["seed"])
    other = sorted(set(args.seeds) - set(first_seeds))
    if other or len(set(args.seeds)) < len(args.seeds):
        raise SystemExit(f"--seeds must be distinct seeds of the grid's own {first_seeds}, got {args.seeds}")
    if not args.plans.is_dir():
        raise SystemExit(f"--plans {args.plans}: not a directory of plan files")
    settings = demo_settings(args.plans, args.demos, args.bc_steps, args.self_imitation)
    solved, waiting = solved_by_task(args.sweep, source)
    tasks, left_out = chosen_tasks(source, solved, waiting, settings, args.seeds, args.partial)
    if not tasks:
        print("no task has a plan that plain RL did not solve: nothing to add")
        return 1
    if args.out.exists() and not args.force:
        raise SystemExit(f"{args.out} exists; pass --force to write over it")
    raw = yaml.safe_load(args.experiment.read_text())
    data = demos_data(raw, args.name or f"{source.name}-demos", args.scale, settings, tasks, args.seeds)
    header = (
        f"# Written by scripts/demos_arm.py from {args.experiment} and the sweep {sweep_label(args.sweep)}:\n"
        f"# its trials under variant {RL} (reused with --reuse), and RL over primitives with the planner's\n"
        f"# plans as demonstrations ({DEMOS}) on the {len(tasks)} tasks with a plan that plain RL did not\n"
        "# solve. The source file's comments say what its settings are for.\n"
    )
    text = header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=110)
    added = new_trials(text, data, source, args.scale, args.out)
    args.out.write_text(text)
    print(f"{args.out}: {len(tasks)} tasks x {len(args.seeds)} seeds: {added} new trials ({DEMOS})")
    print("tasks: " + ", ".join(tasks))
    for task, why in left_out:
        print(f"  left out {task}: {why}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
