"""A planner's ceiling beside a sweep (`raps report --ceiling DIR`): which tasks the privileged planner
(`raps plan`, the simulator as its model) solved over the same primitive action space, from its saved
plan files. A plan counts for a task where its task and task seed are the sweep's, it starts from the
task's own reset (no start offset) on the suite's arm over the primitive control, and it succeeded when
replayed; its length (the decisions it takes to succeed, not the horizon of the env it was searched in)
says whether it fits the sweep's episodes (5 decisions) or needs more."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

#: Primitive decisions per episode where a plan records none (raps.make's single-task default).
DEFAULT_HORIZON = 5


@dataclass(frozen=True)
class CeilingEntry:
    task: str
    task_seed: int
    horizon: int
    """Decisions of the shortest successful plan found for this task and seed (its actions: a plan
    ends at its first success, so a 4-decision plan found with a horizon of 10 fits 5)."""
    plan: str
    """The plan file's name."""


def load_ceiling(directory: Path) -> dict[tuple[str, int], CeilingEntry]:
    """The successful plans in `directory` by (task, task_seed), the shortest horizon kept."""
    directory = Path(directory)
    if not directory.is_dir():
        raise ValueError(f"--ceiling {directory}: not a directory of plan files (raps plan --save)")
    out: dict[tuple[str, int], CeilingEntry] = {}
    files = sorted(directory.glob("*.json"))
    if not files:
        raise ValueError(f"--ceiling {directory}: holds no plan files (*.json written by raps plan --save)")
    for path in files:
        try:
            plan = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"--ceiling: {path} is not JSON ({err})") from None
        if not isinstance(plan, dict) or not str(plan.get("format", "")).startswith("raps-plan/"):
            raise ValueError(f"--ceiling: {path} is not a plan file (no 'format': 'raps-plan/...')")
        env = plan.get("env") or {}
        offset = ((plan.get("reset") or {}).get("options") or {}).get("start_offset")
        usable = env.get("control", "primitives") == "primitives" and env.get("robot") is None
        if not plan.get("success") or offset is not None or not usable:
            continue
        actions = plan.get("actions")
        decisions = len(actions) if isinstance(actions, list) and actions else env.get("horizon")
        entry = CeilingEntry(
            plan["task"], int(plan["task_seed"]), int(decisions or DEFAULT_HORIZON), path.name
        )
        key = (entry.task, entry.task_seed)
        if key not in out or entry.horizon < out[key].horizon:
            out[key] = entry
    return out
