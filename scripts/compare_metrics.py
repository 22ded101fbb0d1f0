"""Compare two runs' metrics.csv row by row on the columns both have, wall-clock aside.

    python scripts/compare_metrics.py RUN_A RUN_B

Exits 0 when every shared column of every row is equal (as written: the same text), else 1 with the first
differences. Used to check that a refactor left training unchanged (a fixed-seed run before and after).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

#: Columns that measure the machine, not the run.
TIMING = {"wall_time", "steps_per_second"}


def rows(run: Path) -> list[dict]:
    with open(Path(run) / "metrics.csv") as f:
        return list(csv.DictReader(f))


def compare(a: Path, b: Path) -> tuple[list[str], list[str]]:
    """(shared columns compared, differences as text)."""
    rows_a, rows_b = rows(a), rows(b)
    columns = [c for c in rows_a[0] if c in rows_b[0] and c not in TIMING] if rows_a and rows_b else []
    diffs = [] if len(rows_a) == len(rows_b) else [f"{len(rows_a)} rows vs {len(rows_b)}"]
    for i, (ra, rb) in enumerate(zip(rows_a, rows_b)):
        diffs += [
            f"row {i} ({ra.get('env_steps')}): {c} {ra[c]!r} vs {rb[c]!r}" for c in columns if ra[c] != rb[c]
        ]
    return columns, diffs


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    columns, diffs = compare(Path(argv[0]), Path(argv[1]))
    only = sorted(set(rows(Path(argv[1]))[0]) - set(columns) - TIMING)
    print(
        f"{len(rows(Path(argv[0])))} rows, {len(columns)} shared columns compared; only in the second: {only}"
    )
    for line in diffs[:20]:
        print(line)
    print("equal" if not diffs else f"{len(diffs)} difference(s)")
    return 0 if not diffs else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
