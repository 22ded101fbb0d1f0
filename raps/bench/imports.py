"""Import cost of raps's entry modules: wall-clock of `python -c "import M"` in a fresh interpreter, less
a bare interpreter's start, interleaved run by run so that a changing load falls on both alike, and the
heavy packages each import pulls in (the configs and the task list are meant to need none of them)."""

from __future__ import annotations

import subprocess
import sys
import time

from raps.bench.common import append_report, median

#: Packages that cost a large part of a second to import, or that only training, a suite or a sweep needs.
HEAVY = (
    "torch", "stable_baselines3", "tensorboard", "metaworld", "robosuite", "gymnasium_robotics", "ray",
    "scipy",
)  # fmt: skip
MODULES = ("raps", "raps.train", "raps.cli")


def _seconds(code: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    return time.perf_counter() - t0


def heavy_imports(module: str) -> list[str]:
    """The `HEAVY` packages that importing `module` loads."""
    code = f"import sys, {module}; print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    return [m for m in out.strip().split(",") if m]


def run(modules: tuple[str, ...] = MODULES, repeats: int = 7, write: bool = True) -> dict:
    bare, times = [], {m: [] for m in modules}
    for _ in range(repeats):
        bare.append(_seconds("pass"))
        for m in modules:
            times[m].append(_seconds(f"import {m}"))
    start = median(bare)
    result = {m: {"import_s": median(t) - start, "heavy": heavy_imports(m)} for m, t in times.items()}
    if write:
        lines = [f"- interpreter start (`python -c pass`): {start * 1e3:.0f} ms, median of {repeats}"]
        lines += [
            f"- `import {m}`: **{r['import_s'] * 1e3:.0f} ms** beyond the interpreter's start; heavy packages"
            f" loaded: {', '.join(r['heavy']) or 'none'}"
            for m, r in result.items()
        ]
        append_report("Import time", "raps bench import-time", lines)
    return result
