"""The run bookkeeping every trainer shares: counts, metrics rows, TensorBoard scalars, progress output,
the best policy, checkpoints, and when each falls due. A trainer keeps only its algorithm's loop: it
reports decisions and episodes, and calls `boundary` between updates at the points a resumed run can
start from; the recorder asks its `Learner` for evaluations, update counts and checkpoint files."""

from __future__ import annotations

import json
import math
import resource
import shutil
import sys
import time
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from raps.runs import stop
from raps.runs.checkpoints import drop_superseded, write_checkpoint
from raps.runs.metrics import MetricsLog, eval_usage_row, eval_usage_tag


class Learner(Protocol):
    """What the recorder needs from a trainer's algorithm."""

    def evaluate(self) -> dict:
        """Deterministic-policy episodes, summarized (`raps.agents.common.summarize`)."""

    def updates(self) -> int:
        """Gradient updates so far."""

    def save_checkpoint(self, path: Path) -> dict:
        """Write the algorithm's checkpoint files into `path`; return counters of its own (or {})."""

    def save_policy(self, path: Path) -> None:
        """Write the policy alone into the directory `path` (kept as the run's best)."""

    #: Checkpoint files that only a resume from that checkpoint reads (the replay buffer): kept in the
    #: latest checkpoint only (`raps.runs.checkpoints.drop_superseded`). Optional; default none.
    resume_files: tuple[str, ...]


class ScalarSink(Protocol):
    """Where TensorBoard scalars go: SB3's logger, or `TensorBoardScalars`."""

    def record(self, key: str, value) -> None: ...

    def dump(self, step: int) -> None: ...


class TensorBoardScalars:
    """A `ScalarSink` on torch's TensorBoard writer, for trainers without a logger of their own: the
    latest value of each key, written at `dump`."""

    def __init__(self, log_dir: Path):
        from torch.utils.tensorboard import SummaryWriter

        self.writer = SummaryWriter(str(log_dir))
        self.values: dict = {}

    def record(self, key: str, value) -> None:
        self.values[key] = value

    def dump(self, step: int) -> None:
        for key, value in self.values.items():
            self.writer.add_scalar(key, value, step)
        self.values = {}

    def close(self) -> None:
        self.writer.close()


#: The clocks an `eval_count` grid can be laid on: env steps, wall-clock seconds, CPU seconds per CPU held.
EVAL_CLOCKS = ("env_steps", "wall_time", "cpu_time")


@dataclass(frozen=True)
class Schedule:
    """When a run evaluates, writes a metrics row and checkpoints. Each period is rounded up to whole
    `unit`s of env steps and falls due at the boundary where the steps since the previous boundary
    crossed a multiple of it.

    With `eval_count` N the evaluations lie on a grid instead: the points k * eval_budget / N (k = 1..N)
    of the clock `eval_clock` (one of `EVAL_CLOCKS`; the budget in env steps or seconds), each due at the
    first boundary at or past it (several points passed at once give one evaluation)."""

    log_every: int
    eval_every: int
    checkpoint_every: int
    unit: int
    eval_count: int | None = None
    eval_clock: str = "env_steps"
    eval_budget: float = 0.0
    eval_points: tuple[int, ...] = ()
    """Env steps to evaluate at instead (each at the first boundary at or past it), if any."""

    def due(self, period: int, step: int, since: int) -> bool:
        every = max(self.unit, -(-period // self.unit) * self.unit)
        return step // every > since // every

    def eval_due(self, step: int, since: int, clock: float = 0.0, clock_before: float = 0.0) -> bool:
        """Whether the boundary at `step` (the previous one at `since`) evaluates; `clock` and
        `clock_before` are the time clock's readings there (unused on a step grid)."""
        if self.eval_points:
            return any(since < point <= step for point in self.eval_points)
        if self.eval_count is None:
            return self.due(self.eval_every, step, since)
        n, budget = self.eval_count, self.eval_budget
        if self.eval_clock == "env_steps":  # integers: a point on a boundary is exactly at it
            return step * n // int(budget) > since * n // int(budget)
        return math.floor(clock * n / budget) > math.floor(clock_before * n / budget)


def process_cpu_seconds() -> float:
    """CPU seconds this process has used, user and system, every thread, plus those of its child
    processes that have ended (video encoders, ...)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


class RunRecorder:
    """Counts (env and low-level steps, primitive usage, episodes, wall-clock, CPU time), metrics.csv
    rows with TensorBoard scalars (steps/s included), progress output, the best evaluation's policy in
    `<run>/best`, and checkpoints with the counters a resumed run starts from (`counters`: those of the
    checkpoint it resumes, None for a new run).

    CPU time is the process's CPU seconds (`process_cpu_seconds`) divided by `cpus`, the CPUs the run
    holds, counted like wall-clock from the recorder's start; a resumed run adds its checkpoint's."""

    def __init__(
        self,
        run: Path,
        primitive_names: list[str],
        schedule: Schedule,
        learner: Learner,
        scalars: ScalarSink,
        *,
        counters: dict | None = None,
        keep_best: bool = False,
        max_minutes: float | None = None,
        max_cpu_minutes: float | None = None,
        cpus: int = 1,
        progress: tuple[int, str] | None = None,
    ):
        self.run, self.schedule, self.learner, self.scalars = Path(run), schedule, learner, scalars
        self.keep_best, self.max_minutes, self.progress = keep_best, max_minutes, progress
        self.max_cpu_minutes, self.cpus = max_cpu_minutes, max(1, int(cpus))
        self.names = list(primitive_names)
        self.metrics = MetricsLog(self.run / "metrics.csv", self.names)
        self.metrics.start(keep_rows_upto=None if counters is None else counters["step"])
        c = counters or {}
        self.low_level_steps = c.get("low_level_steps", 0)
        self.usage = Counter(c.get("usage", {}))
        self.episodes = c.get("episodes", 0)
        self.last_eval = c.get("last_eval", {"return_mean": "", "success": ""})
        #: The best evaluation so far (success, then return), whose policy is in <run>/best. On resume the
        #: saved one counts, even if it came after the checkpoint: it is the best policy this run had.
        saved = self.run / "best" / "eval.json"
        self.best = json.loads(saved.read_text()) if saved.exists() else c.get("best")
        #: The last boundary handled (a resumed run's checkpoint was handled before it was saved).
        self.done_step = c.get("step", -1)
        #: (return, success) of episodes since the last row (a checkpoint between rows keeps them).
        self.window: list[tuple[float, bool]] = [(float(r), bool(s)) for r, s in c.get("window", [])]
        #: The step a stop request (SIGTERM, `raps.runs.stop`) ended the run at, after its checkpoint.
        self.interrupted: int | None = None
        self._wall_offset = c.get("wall_time", 0.0)
        self._cpu_offset = c.get("cpu_time", 0.0)
        self._t0 = time.perf_counter()
        self._cpu0 = process_cpu_seconds()
        #: (wall-clock, CPU time) at the previous metrics row (or the start): each row's cpu_share.
        self._row_clocks = (self._wall_offset, self._cpu_offset)
        #: A time grid's clock at the previous boundary (a resumed run: its checkpoint's wall_time or
        #: cpu_time; a step grid reads the steps instead and keeps 0).
        self._eval_clock_before = c.get(schedule.eval_clock, 0.0) if schedule.eval_clock in c else 0.0
        self._bar = None

    # ---- what the trainer reports ---------------------------------------------------------------------

    def add_steps(self, low_level_steps: int, primitives: Iterable[str]) -> None:
        """Decisions taken: their low-level steps and the primitive (or control mode) of each."""
        self.low_level_steps += low_level_steps
        self.usage.update(primitives)

    def end_episode(self, episode_return: float, success: bool) -> None:
        self.window.append((episode_return, success))
        self.episodes += 1

    def elapsed(self) -> float:
        """Wall-clock seconds of the run, earlier attempts of a resumed run included."""
        return self._wall_offset + time.perf_counter() - self._t0

    def cpu_time(self) -> float:
        """CPU seconds per CPU held, earlier attempts of a resumed run included."""
        return self._cpu_offset + (process_cpu_seconds() - self._cpu0) / self.cpus

    def out_of_time(self) -> bool:
        """Whether the wall-clock or the CPU-time budget is spent."""
        wall = self.max_minutes is not None and self.elapsed() > 60.0 * self.max_minutes
        return wall or (self.max_cpu_minutes is not None and self.cpu_time() > 60.0 * self.max_cpu_minutes)

    # ---- progress output ------------------------------------------------------------------------------

    def start_progress(self, step: int) -> None:
        if self.progress is not None:
            from raps.progress import progress_bar

            total, desc = self.progress
            self._bar = progress_bar(total, step, desc)

    def advance_progress(self, steps: int) -> None:
        if self._bar is not None:
            self._bar.update(steps)
            if self.window:
                self._bar.set_postfix(success=f"{np.mean([s for _, s in self.window[-20:]]):.2f}")

    def close_progress(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    # ---- boundaries -----------------------------------------------------------------------------------

    def boundary(self, step: int, since: int, final: bool = False) -> None:
        """A point between updates a resumed run can start from, `since` the previous one: evaluate,
        write a row, checkpoint as the schedule says (all three when `final`)."""
        if step == 0 or step == self.done_step:
            return
        s = self.schedule
        clock = {"wall_time": self.elapsed, "cpu_time": self.cpu_time}.get(s.eval_clock, lambda: 0.0)()
        evaluated = s.eval_due(step, since, clock, self._eval_clock_before) or final
        self._eval_clock_before = clock
        if evaluated:
            self.last_eval = self.learner.evaluate()
            if self.keep_best:
                self.keep_if_best(step)
        if evaluated or s.due(s.log_every, step, since):
            self.write_row(step, evaluated)
        # A stop request (SIGTERM) ends the run at this boundary, with a checkpoint to resume from.
        stopping = not final and stop.requested()
        if final or stopping or s.due(s.checkpoint_every, step, since):
            latest = write_checkpoint(self.run, step, self.learner.save_checkpoint, self.counters(step))
            drop_superseded(self.run, latest, getattr(self.learner, "resume_files", ()))
        self.done_step = step
        if stopping:
            self.interrupted = step

    def raise_if_interrupted(self) -> None:
        """`raps.runs.stop.Terminated` (exit status 143) if a stop request ended the run early."""
        if self.interrupted is not None:
            error = stop.Terminated(self.run, self.interrupted)
            print(error, file=sys.stderr)
            raise error

    def keep_if_best(self, step: int) -> None:
        """Save the policy to <run>/best when this evaluation beats every earlier one (higher success;
        at equal success, higher return): training can lose a policy it had found."""
        ev = self.last_eval
        score = (float(ev["success"]), float(ev["return_mean"]))
        if self.best is not None and score <= (self.best["success"], self.best["return_mean"]):
            return
        self.best = {"step": step, "success": score[0], "return_mean": score[1], "wall_time": self.elapsed()}
        # Written aside and swapped in whole: <run>/best never holds a policy with another's scores.
        best, fresh, old = self.run / "best", self.run / "best.tmp", self.run / "best.old"
        shutil.rmtree(fresh, ignore_errors=True)
        fresh.mkdir()
        self.learner.save_policy(fresh)
        (fresh / "eval.json").write_text(json.dumps(self.best, indent=2))
        if best.exists():
            best.rename(old)
        fresh.rename(best)
        shutil.rmtree(old, ignore_errors=True)

    def write_row(self, step: int, evaluated: bool) -> None:
        returns = [r for r, _ in self.window]
        successes = [s for _, s in self.window]
        wall, cpu = self.elapsed(), self.cpu_time()
        interval = wall - self._row_clocks[0]
        share = (cpu - self._row_clocks[1]) / interval if interval > 0 else ""
        self._row_clocks = (wall, cpu)
        row = {
            "env_steps": step,
            "low_level_steps": self.low_level_steps,
            "updates": int(self.learner.updates()),
            "wall_time": round(wall, 3),
            "cpu_time": round(cpu, 3),
            "cpu_share": round(share, 3) if share != "" else "",
            "episodes": self.episodes,
            "train_return": float(np.mean(returns)) if returns else "",
            "train_success": float(np.mean(successes)) if successes else "",
            "eval_return": self.last_eval["return_mean"] if evaluated else "",
            "eval_success": self.last_eval["success"] if evaluated else "",
        }
        row.update({f"usage_{name}": self.usage.get(name, 0) for name in self.names})
        if evaluated:
            row.update(eval_usage_row(self.last_eval, self.names))
        self.metrics.append(row)
        for key in ("train_return", "train_success", "eval_return", "eval_success"):
            if row[key] != "":
                self.scalars.record(f"charts/{key}", row[key])
        for key in self.metrics.eval_usage_columns if evaluated else ():
            self.scalars.record(eval_usage_tag(key), row[key])
        self.scalars.record("charts/low_level_steps", self.low_level_steps)
        self.scalars.record("charts/steps_per_second", step / max(self.elapsed(), 1e-9))
        if row["cpu_share"] != "":
            self.scalars.record("charts/cpu_share", row["cpu_share"])
        self.scalars.dump(step)
        self.window = []

    def counters(self, step: int) -> dict:
        """What a run resumed from this step's checkpoint starts with."""
        return {
            "step": step,
            "low_level_steps": self.low_level_steps,
            "usage": dict(self.usage),
            "wall_time": self.elapsed(),
            "cpu_time": self.cpu_time(),
            "cpus": self.cpus,
            "last_eval": self.last_eval,
            "episodes": self.episodes,
            "best": self.best,
            "window": [[float(r), bool(s)] for r, s in self.window],
        }
