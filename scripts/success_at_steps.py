"""Eval success of every run of a sweep at the same env-step count, for runs whose wall-clock budget
reached different step counts (a slower machine, a slower primitive set).

    python scripts/success_at_steps.py SWEEP_DIR STEPS

Prints, per cell (the trial's grid values other than its seed) and seed, the eval success of the last
evaluation at or before STEPS env steps; "-" for a run that ended before STEPS or has no evaluation
that early.
"""

from __future__ import annotations

import sys
from collections import defaultdict

from raps.sweep.results import load_records


def success_at(rows: list[dict], steps: int) -> float | None:
    """The eval success of a run's metrics rows at `steps` env steps (None: the run ended before)."""
    evals = [r for r in rows if r.get("eval_success") not in (None, "")]
    if not evals or int(evals[-1]["env_steps"]) < steps:
        return None
    before = [r for r in evals if int(r["env_steps"]) <= steps]
    return float(before[-1]["eval_success"]) if before else None


def main(argv: list[str]) -> int:
    if len(argv) != 2 or not argv[1].isdigit():
        print(__doc__.strip(), file=sys.stderr)
        return 2
    try:
        _, records = load_records(argv[0])
    except ValueError as e:
        print(e, file=sys.stderr)
        return 1
    steps = int(argv[1])
    cells: dict[str, list[tuple[object, float | None]]] = defaultdict(list)
    for record in records:
        if record.rows:
            cell = "_".join(str(v) for k, v in record.params.items() if k != "seed")
            cells[cell].append((record.params.get("seed"), success_at(record.rows, steps)))
    for cell, runs in sorted(cells.items()):
        text = "  ".join(f"s{seed}: {'-' if value is None else f'{value:.1f}'}" for seed, value in runs)
        print(f"{cell:<40} {text}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
