"""Eval success of every run of a sweep at the same env-step count, for runs whose wall-clock budget
reached different step counts (a slower machine, a slower primitive set).

    python scripts/success_at_steps.py SWEEP_DIR STEPS

Prints, per cell (the trial id without its seed and hash) and seed, the eval success of the last
evaluation at or before STEPS env steps; "-" for a run that ended before STEPS.
"""

from __future__ import annotations

import csv
import re
import sys
from collections import defaultdict
from pathlib import Path

TRIAL_ID = re.compile(r"s(?P<seed>\d+)_(?P<cell>.+)_[0-9a-f]{8}$")


def success_at(metrics: Path, steps: int) -> float | None:
    with open(metrics, newline="") as f:
        evals = [r for r in csv.DictReader(f) if r.get("eval_success") not in (None, "")]
    if not evals or int(evals[-1]["env_steps"]) < steps:
        return None
    before = [r for r in evals if int(r["env_steps"]) <= steps]
    return float(before[-1]["eval_success"]) if before else None


def main(argv: list[str]) -> int:
    if len(argv) != 2 or not argv[1].isdigit():
        print(__doc__.strip(), file=sys.stderr)
        return 2
    sweep, steps = Path(argv[0]), int(argv[1])
    cells: dict[str, list[tuple[str, float | None]]] = defaultdict(list)
    for metrics in sorted(sweep.glob("runs/*/metrics.csv")):
        match = TRIAL_ID.match(metrics.parent.name)
        if match:
            cells[match["cell"]].append((match["seed"], success_at(metrics, steps)))
    if not cells:
        print(f"{sweep}: no runs/<s<seed>_..._<hash>>/metrics.csv", file=sys.stderr)
        return 1
    for cell, runs in sorted(cells.items()):
        text = "  ".join(f"s{seed}: {'-' if value is None else f'{value:.1f}'}" for seed, value in runs)
        print(f"{cell:<40} {text}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
