"""Shared helpers of the benchmarks: machine description, timing, their reports (printed; appended to a
Markdown file with `--record FILE`, e.g. the project's docs/benchmarks.md)."""

from __future__ import annotations

import contextlib
import datetime as _dt
import time
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from pathlib import Path


def machine() -> str:
    """The machine's one-line description (`raps.machine.describe`: CPU model, family/model, ISA, cores)."""
    from raps.machine import describe

    return describe()


def best_of(fn: Callable[[], object], repeats: int) -> list[float]:
    """Wall-clock seconds of `repeats` calls of fn."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def median(xs: list[float]) -> float:
    s = sorted(xs)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


#: Where `append_report` also appends while a benchmark runs under `recording(path)` (`--record FILE`).
_RECORD: ContextVar[Path | None] = ContextVar("raps_bench_record", default=None)


def check_record(path: Path | None) -> None:
    """`--record FILE` names a Markdown file in a directory that exists (checked before the benchmark
    runs, so that its report is not lost at the end)."""
    if path is None:
        return
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"--record {path}: is a directory; give the Markdown file to append to")
    if not path.parent.is_dir():
        raise ValueError(f"--record {path}: directory {path.parent} does not exist")


@contextlib.contextmanager
def recording(path: Path | None) -> Iterator[None]:
    """While it is open, `append_report` appends every report to `path` too (None: reports are only
    printed). `raps bench NAME --record FILE` runs the benchmark within it."""
    check_record(path)
    token = _RECORD.set(None if path is None else Path(path))
    try:
        yield
    finally:
        _RECORD.reset(token)


def recorded_to() -> Path | None:
    """The file the running benchmark records into (None: it only prints its report)."""
    return _RECORD.get()


def append_report(title: str, command: str, lines: list[str], path: Path | None = None) -> Path | None:
    """Print a benchmark's report; append it to `path` (default: the file of `recording`, if any) with
    the date, the machine and the command. Returns the file written, or None."""
    path = path or _RECORD.get()
    stamp = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    block = [f"\n### {title}\n", f"- date: {stamp}", f"- machine: {machine()}", f"- command: `{command}`", ""]
    block += lines
    print("\n".join(block))
    if path is None:
        return None
    new = not path.exists()
    with open(path, "a") as f:
        if new:
            f.write(
                "# Benchmarks\n\nMeasured numbers, appended by `raps bench ... --record FILE`; newest last.\n"
            )
        f.write("\n".join(block) + "\n")
    print(f"(appended to {path})")
    return path
