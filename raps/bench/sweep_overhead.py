"""`raps bench sweep-overhead`: what Ray Tune adds to a trial. The same short SAC run goes once through
`raps train` directly and once through `raps sweep` (a local Ray, one trial), in the order direct, sweep,
direct.

Reported: start-up seconds (launch to the run's first metrics row: Python imports, env and model set-up,
and for the sweep also Ray's start and Tune's scheduling) and the steady-state env steps/s (between the
first and the last metrics row, by the run's own wall-clock), whose ratio sweep / direct should be
>= 0.95: Ray should add a fixed start-up only."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from raps.bench.common import append_report
from raps.sweep import trial as trial_files


def _fields(task: str, steps: int) -> dict:
    return {
        "task": task,
        "algo": "sac",
        "control": "primitives",
        "obs": "state",
        "total_steps": steps,
        "log_every": 50,
        "eval_every": 10 * steps,  # no evaluation inside the timed window, only the final one
        "eval_episodes": 1,
        "checkpoint_every": 10 * steps,
        "video": False,
        "sac.learning_starts": min(250, steps // 4),
        "sac.buffer_size": 20_000,
    }


def steady_rate(rows: list[dict]) -> float:
    """Env steps/s between the first and the last metrics row (the run's own wall-clock)."""
    if len(rows) < 2:
        raise RuntimeError("the benchmark run logged fewer than two metrics rows; give it more --steps")
    first, last = rows[0], rows[-1]
    steps = float(last["env_steps"]) - float(first["env_steps"])
    return steps / max(float(last["wall_time"]) - float(first["wall_time"]), 1e-9)


def _first_row_time(metrics: Path, stop: threading.Event, out: dict) -> None:
    while not stop.is_set():
        if trial_files.read_rows(metrics):
            out["t"] = time.perf_counter()
            return
        time.sleep(0.05)


def _watch(metrics: Path):
    stop, seen = threading.Event(), {}
    thread = threading.Thread(target=_first_row_time, args=(metrics, stop, seen), daemon=True)
    thread.start()
    return stop, seen


def direct(fields: dict, run: Path) -> tuple[float, float]:
    from raps.sweep.fields import to_argv

    argv = [
        sys.executable,
        "-m",
        "raps.cli",
        "train",
        *to_argv(fields),
        "--run-dir",
        str(run),
        "--no-progress",
    ]
    stop, seen = _watch(run / "metrics.csv")
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, env=trial_files.child_env(1), stdout=subprocess.DEVNULL)
    stop.set()
    return seen.get("t", time.perf_counter()) - t0, steady_rate(trial_files.read_rows(run / "metrics.csv"))


def through_sweep(fields: dict, storage: Path) -> tuple[float, float]:
    from raps.sweep.experiment import parse
    from raps.sweep.fields import plain
    from raps.sweep.runner import SweepOptions, run_sweep

    data = {
        "name": "sweep-overhead",
        "base": {k: plain(v) for k, v in fields.items()},
        "max_failures": 0,
        "scales": {"cpu": {}},
    }
    exp = parse(data, "cpu", source=str(data))
    run = storage / "sweep-overhead-cpu" / "runs" / exp.trials()[0].id
    stop, seen = _watch(run / "metrics.csv")
    t0 = time.perf_counter()
    outcome = run_sweep(
        exp, SweepOptions(storage=storage, verbose=0, replace=True, command="raps bench sweep-overhead")
    )
    stop.set()
    if outcome.failed or outcome.unfinished:
        raise RuntimeError(f"the benchmark trial did not finish: {outcome.failed or outcome.unfinished}")
    return seen.get("t", time.perf_counter()) - t0, steady_rate(trial_files.read_rows(run / "metrics.csv"))


def run(task: str = "metaworld-drawer-close", steps: int = 1000, write: bool = True) -> dict:
    fields = _fields(task, steps)
    with tempfile.TemporaryDirectory(prefix="raps-sweep-overhead-") as tmp:
        # direct, sweep, direct: the sweep is compared with the mean of the runs either side of it, so
        # that a load that changes during the benchmark biases neither side.
        before = direct(fields, Path(tmp) / "direct-1")
        start_sweep, rate_sweep = through_sweep(fields, Path(tmp) / "sweeps")
        after = direct(fields, Path(tmp) / "direct-2")
    start_direct, rate_direct = (before[0] + after[0]) / 2, (before[1] + after[1]) / 2
    result = {
        "startup_direct_s": start_direct,
        "startup_sweep_s": start_sweep,
        "rate_direct": rate_direct,
        "rate_sweep": rate_sweep,
        "ratio": rate_sweep / rate_direct,
    }
    lines = [
        f"- trial: SAC over primitives from state on {task}, {steps} env steps, one torch thread, the same "
        "command run directly, as a one-trial sweep (a local Ray), and directly again",
        f"- start-up to the first metrics row: direct {start_direct:.1f} s (runs before and after the sweep: "
        f"{before[0]:.1f}, {after[0]:.1f}), sweep {start_sweep:.1f} s "
        f"(Ray adds {start_sweep - start_direct:.1f} s)",
        f"- steady state: direct {rate_direct:.1f} env steps/s ({before[1]:.1f}, {after[1]:.1f}), sweep "
        f"{rate_sweep:.1f} env steps/s: ratio **{result['ratio']:.3f}** (target >= 0.95)",
    ]
    if write:
        append_report(
            "Sweep overhead (raps sweep vs raps train)", f"raps bench sweep-overhead --steps {steps}", lines
        )
    else:
        print("\n".join(lines))
    return result
