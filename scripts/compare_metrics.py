"""Compare two runs' metrics.csv row by row on the columns both have, wall-clock aside.

    python scripts/compare_metrics.py RUN_A RUN_B

Exits 0 when both have rows, share columns, and every shared column of every row is equal (as written:
the same text), else 1 with the first differences. Used to check that a refactor left training unchanged
(a fixed-seed run before and after).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

#: Columns that measure the machine, not the run.
TIMING = {"wall_time"}


def read(run: Path) -> tuple[list[str], list[dict]]:
    """(header, rows) of a run's metrics.csv."""
    with open(Path(run) / "metrics.csv", newline="") as f:
        reader = csv.DictReader(f)
        return list(reader.fieldnames or []), list(reader)


def compare(a: Path, b: Path) -> tuple[list[str], list[str], list[str]]:
    """(shared columns compared, columns only in b, differences as text; empty only if equal)."""
    (head_a, rows_a), (head_b, rows_b) = read(a), read(b)
    columns = [c for c in head_a if c in head_b and c not in TIMING]
    only_b = [c for c in head_b if c not in head_a and c not in TIMING]
    problems = []
    if not rows_a or not rows_b:
        problems.append(f"no rows to compare ({len(rows_a)} vs {len(rows_b)})")
    if not columns:
        problems.append("no shared column besides wall-clock")
    if len(rows_a) != len(rows_b):
        problems.append(f"{len(rows_a)} rows vs {len(rows_b)}")
    for i, (ra, rb) in enumerate(zip(rows_a, rows_b)):
        step = ra.get("env_steps")
        problems += [f"row {i} ({step}): {c} {ra[c]!r} vs {rb[c]!r}" for c in columns if ra[c] != rb[c]]
    return columns, only_b, problems


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python scripts/compare_metrics.py RUN_A RUN_B", file=sys.stderr)
        return 2
    columns, only_b, problems = compare(Path(argv[0]), Path(argv[1]))
    print(f"{len(columns)} shared columns compared; only in the second: {only_b}")
    for line in problems[:20]:
        print(line)
    print("equal" if not problems else f"{len(problems)} difference(s)")
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
