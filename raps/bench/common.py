"""Shared helpers of the benchmarks: machine description, timing, appending to docs/benchmarks.md."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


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


def append_report(title: str, command: str, lines: list[str], path: Path | None = None) -> Path:
    path = path or Path(os.environ.get("RAPS_BENCH_FILE", "docs/benchmarks.md"))
    path.parent.mkdir(parents=True, exist_ok=True)
    stamp = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    block = [f"\n### {title}\n", f"- date: {stamp}", f"- machine: {machine()}", f"- command: `{command}`", ""]
    block += lines
    new = not path.exists()
    with open(path, "a") as f:
        if new:
            f.write("# Benchmarks\n\nMeasured numbers, appended by `raps bench ...`; newest at the bottom.\n")
        f.write("\n".join(block) + "\n")
    print("\n".join(block))
    return path
