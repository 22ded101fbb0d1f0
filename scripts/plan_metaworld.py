"""Run `raps plan` over Meta-World tasks and keep a log, resumably: the solutions for
docs/results/metaworld-50/ (PLANS.md's table) at a placement, a horizon and a rollout budget.

    python scripts/plan_metaworld.py --task-seed 0 --out docs/results/metaworld-50/plans \
        --log docs/results/metaworld-50/plans-t0.jsonl [--horizon 10] [--planner-seeds 0 1 2] [--tasks ...]

`python scripts/plan_metaworld.py --table LOG [LOG ...]` prints the logs as a markdown table.

Each (task, planner seed) attempt appends one JSON line to the log (solved, rollouts, first success,
seconds, the plan file); attempts already in the log are skipped, so a killed run continues where it
stopped. A task's later planner seeds are tried only while none has solved it. Successful plans are
written as <task>-t<task seed>[-h<horizon>][-p<planner seed>].json (the suffixes only where they differ
from 5 decisions and planner seed 0)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from raps import list_tasks
from raps.plan import record
from raps.plan.rollouts import EnvSpec
from raps.plan.search import PlannerConfig


def plan_name(task: str, task_seed: int, horizon: int | None, planner_seed: int) -> str:
    name = f"{task.removeprefix('metaworld-')}-t{task_seed}"
    name += f"-h{horizon}" if horizon not in (None, 5) else ""
    return name + (f"-p{planner_seed}" if planner_seed else "") + ".json"


def table(logs: list[Path]) -> str:
    """A markdown table of the logged attempts: per task, per horizon, solved or not, the rollout of
    the first success, seconds, and the committed plan file."""
    entries = [json.loads(line) for log in logs for line in log.read_text().splitlines()]
    horizons = sorted({e["horizon"] or 5 for e in entries})
    columns = [f"{h} decisions: {c}" for h in horizons for c in ("solved", "rollouts", "s")]
    head = ["task", *columns, "plan"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for task in sorted({e["task"] for e in entries}):
        cells, plan = [task.removeprefix("metaworld-")], ""
        for h in horizons:
            tried = [e for e in entries if e["task"] == task and (e["horizon"] or 5) == h]
            won = [e for e in tried if e["solved"]]
            if not tried:
                cells += ["", "", ""]
                continue
            pick = won[0] if won else tried[-1]
            seeds = f" (planner seed {pick['planner_seed']})" if pick["planner_seed"] else ""
            rollouts = f"{pick['first_success_rollout']}{seeds}" if won else f"none in {pick['rollouts']}"
            cells += ["yes" if won else "no", rollouts, f"{sum(e['seconds'] for e in tried):.1f}"]
            plan = (won[0]["plan"] if won else None) or plan
        rows.append("| " + " | ".join(cells + [plan]) + " |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv[:1] == ["--table"]:
        print(table([Path(a) for a in argv[1:]]))
        return 0
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task-seed", type=int, required=True)
    parser.add_argument("--horizon", type=int, default=None)
    parser.add_argument("--budget-rollouts", type=int, default=400)
    parser.add_argument("--planner-seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--tasks", nargs="+", default=None, help="default: all Meta-World tasks")
    parser.add_argument("--out", type=Path, required=True, help="directory of plan files")
    parser.add_argument("--log", type=Path, required=True, help="JSON-lines log of the attempts")
    args = parser.parse_args(argv)
    tasks = args.tasks or list_tasks("metaworld")
    unknown = sorted(set(tasks) - set(list_tasks("metaworld")))
    if unknown:
        parser.error(f"not Meta-World tasks: {unknown}")
    args.out.mkdir(parents=True, exist_ok=True)
    done = [json.loads(line) for line in args.log.read_text().splitlines()] if args.log.exists() else []
    key = lambda e: (e["task"], e["task_seed"], e["horizon"], e["budget_rollouts"], e["planner_seed"])  # noqa: E731
    seen = {key(e) for e in done}
    solved = {(e["task"], e["task_seed"], e["horizon"]) for e in done if e["solved"]}
    for task in tasks:
        for planner_seed in args.planner_seeds:
            attempt = (task, args.task_seed, args.horizon, args.budget_rollouts, planner_seed)
            if attempt in seen or (task, args.task_seed, args.horizon) in solved:
                continue
            spec = EnvSpec(task, args.task_seed, horizon=args.horizon)
            cfg = PlannerConfig(seed=planner_seed, budget_rollouts=args.budget_rollouts)
            data = record.plan(spec, cfg)
            entry = dict(zip(("task", "task_seed", "horizon", "budget_rollouts", "planner_seed"), attempt))
            entry.update(
                solved=bool(data["success"]),
                first_success_rollout=data["cost"]["first_success_rollout"],
                rollouts=data["cost"]["rollouts"],
                seconds=data["cost"]["seconds"],
                primitives=data["steps"],
                plan=None,
            )
            if data["success"]:
                name = plan_name(task, args.task_seed, args.horizon, planner_seed)
                if (args.out / name).exists():
                    sys.exit(f"{args.out / name} exists; not overwriting it (move it or pick another --out)")
                record.save(data, args.out / name)
                entry["plan"] = name
                solved.add((task, args.task_seed, args.horizon))
            with args.log.open("a") as log:
                log.write(json.dumps(entry) + "\n")
            print(json.dumps(entry), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
