"""The benchmarks behind `raps bench NAME`: each is an options dataclass (its flags, with their defaults
and help) whose `run()` runs it, registered in `BENCHMARKS` under its name with a one-line description.

Adding a benchmark: write its module, add an options class here and one `BENCHMARKS` entry; the command
line (`raps bench --help`, `raps bench NAME --help`) follows from the entry. The options classes import
their benchmark module only in `run()`, so listing the benchmarks imports neither torch nor a simulator
binding beyond `raps` itself.
"""

from __future__ import annotations

import dataclasses
import math
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Protocol

from raps.bench.common import recording


class Options(Protocol):
    """What a benchmark's options provide: the benchmark itself, run with them."""

    def run(self) -> None: ...


@dataclass(frozen=True)
class Benchmark:
    options: type[Options]
    """A dataclass of the benchmark's flags; `options(...).run()` runs it."""
    description: str
    """One line, listed by `raps bench --help`."""


@dataclass
class Recorded:
    """The flag every benchmark has: where its report is recorded besides being printed."""

    record: Path | None = None
    """Also append the report (with date, machine and command) to this Markdown file, created with a
    title if new in a directory that exists, e.g. --record docs/benchmarks.md (the project's record);
    default: print it only."""


def run_benchmark(options: Options) -> None:
    """Run a benchmark with its options: its report is printed, and appended to `options.record` where
    one is given (checked first). `raps bench NAME` runs this."""
    with recording(getattr(options, "record", None)):
        options.run()


def _check_positive(flag: str, value: int | float) -> None:
    if value <= 0:
        raise ValueError(f"--{flag} must be a positive number, got {value}")


def _task_list(flag_value: str) -> tuple[str, ...]:
    tasks = tuple(t.strip() for t in flag_value.split(",") if t.strip())
    if not tasks:
        raise ValueError(f"--task needs at least one task id (comma-separated), got {flag_value!r}")
    return tasks


@dataclass
class Overhead(Recorded):
    task: str = "metaworld-drawer-close"
    """Task id."""
    success_check_every: int = 50
    """Success probe interval of the primitive env, in low-level steps."""

    def run(self) -> None:
        from raps.bench import overhead

        _check_positive("success-check-every", self.success_check_every)
        overhead.run(self.task, success_check_every=self.success_check_every)


@dataclass
class Render(Recorded):
    task: str = "metaworld-drawer-close"
    """Task id."""

    def run(self) -> None:
        from raps.bench import render

        render.run(self.task)


@dataclass
class Episode(Recorded):
    task: str = "metaworld-drawer-close"
    """Task id."""
    control_period_ms: float | None = None
    """Real-robot model: time one low-level action takes on your arm, ms (default: 0.347, the period
    the paper's two xArm6 episode times imply)."""
    policy_latency_ms: float | None = None
    """Real-robot model: policy network forward per decision, ms (default: 2)."""
    round_trip_ms: float | None = None
    """Real-robot model: command and state round trip to the arm controller per decision, ms
    (default: 10)."""
    image_capture_ms: float | None = None
    """Real-robot model: wait for a camera observation per decision, ms (default: 16.7, half a frame
    of a 30 frames/s camera)."""

    def latency(self):
        """The `raps.bench.latency.RobotLatency` of these flags (a flag not given keeps its default)."""
        from raps.bench.latency import RobotLatency

        given = {}
        for name in ("control_period", "policy_latency", "round_trip", "image_capture"):
            value = getattr(self, f"{name}_ms")
            if value is None:
                continue
            if not math.isfinite(value) or value < 0:
                raise ValueError(
                    f"--{name.replace('_', '-')}-ms must be a finite number >= 0 (ms), got {value}"
                )
            given[f"{name}_s"] = value / 1e3
        return RobotLatency(**given)

    def run(self) -> None:
        from raps.bench import episode

        episode.run(self.task, latency=self.latency())


@dataclass
class StopTolerance(Recorded):
    task: str = "metaworld-reach"
    """Task id."""

    def run(self) -> None:
        from raps.bench import stop_tolerance

        stop_tolerance.run(self.task)


@dataclass
class Learning(Recorded):
    task: str = "metaworld-drawer-close,metaworld-sweep-into"
    """Task ids, comma-separated."""
    seeds: int = 3
    """Seeds per task and control (seeds 0 .. N-1)."""
    minutes: float = 15.0
    """Wall-clock budget per run."""
    reward: Literal["sparse", "dense", "progress"] = "sparse"
    """The task reward (sparse: success, as in the paper; dense: the suite's shaped reward;
    progress: success plus distance shaping, Meta-World sweep-into and hand-insert)."""
    task_seed: int | None = None
    """Build every run's task with this seed (one Meta-World placement for all seeds, as in the
    paper); default: each seed its own placement."""
    train_args: str = ""
    """Extra `raps train` flags for every run, e.g. --train-args='--sac.her'."""

    def run(self) -> None:
        from raps.bench import learning

        _check_positive("seeds", self.seeds)
        _check_positive("minutes", self.minutes)
        learning.run(
            tasks=_task_list(self.task),
            seeds=tuple(range(self.seeds)),
            minutes=self.minutes,
            reward=self.reward,
            task_seed=self.task_seed,
            train_args=tuple(shlex.split(self.train_args)),
        )


@dataclass
class DreamerThroughput(Recorded):
    obs: Literal["pixels", "state"] = "pixels"
    """The observations of the timed batches."""
    compare: bool = False
    """Also time the code before the decoder speed-up, side by side."""

    def run(self) -> None:
        from raps.bench import dreamer_throughput

        dreamer_throughput.run(obs=self.obs, compare=self.compare)


@dataclass
class ReproducibleCost(Recorded):
    repeats: int = 5
    """Timed blocks per side and update kind (min and median over them)."""
    block_seconds: float = 2.0
    """Seconds a block runs at least (whole chunks of 10 SAC gradient steps, or Dreamer updates)."""

    def run(self) -> None:
        from raps.bench import reproducible_cost

        _check_positive("repeats", self.repeats)
        _check_positive("block-seconds", self.block_seconds)
        reproducible_cost.run(repeats=self.repeats, block_seconds=self.block_seconds)


@dataclass
class RobosuiteOverhead(Recorded):
    task: str = "robosuite-lift"
    """Task id."""
    robot: str = "Panda"
    """The arm."""

    def run(self) -> None:
        from raps.bench import robosuite

        robosuite.overhead(self.task, robot=self.robot)


@dataclass
class RobosuiteEpisode(RobosuiteOverhead):
    def run(self) -> None:
        from raps.bench import robosuite

        robosuite.episode(self.task, robot=self.robot)


@dataclass
class RobosuiteScripted(Recorded):
    task: str = "robosuite-lift,robosuite-door"
    """Task ids, comma-separated."""
    robot: str | None = None
    """Arms, comma-separated (default: every arm)."""
    seeds: int = 20
    """Randomized seeds per arm and task."""
    controller: str | None = None
    """Arm controller: lean or robosuite (default: the suite's, lean)."""

    def run(self) -> None:
        from raps.bench import robosuite
        from raps.suites.robosuite import CONTROLLERS

        _check_positive("seeds", self.seeds)
        if self.controller is not None and self.controller not in CONTROLLERS:
            raise ValueError(f"--controller {self.controller!r}: choose one of {list(CONTROLLERS)}")
        robots = tuple(r.strip() for r in self.robot.split(",")) if self.robot else None
        robosuite.scripted(_task_list(self.task), robots, seeds=self.seeds, controller=self.controller)


@dataclass
class SweepOverhead(Recorded):
    task: str = "metaworld-drawer-close"
    """Task id."""
    steps: int = 1000
    """Env steps of the timed trial."""

    def run(self) -> None:
        from raps.bench import sweep_overhead

        _check_positive("steps", self.steps)
        sweep_overhead.run(task=self.task, steps=self.steps)


@dataclass
class SkillsOverhead(Recorded):
    task: str = "metaworld-drawer-close,kitchen-microwave,robosuite-lift"
    """Task ids, comma-separated (one per suite)."""

    def run(self) -> None:
        from raps.bench import skills_overhead

        skills_overhead.run(_task_list(self.task))


@dataclass
class ImportTime(Recorded):
    repeats: int = 7
    """Fresh interpreters per module (median)."""

    def run(self) -> None:
        from raps.bench import imports

        _check_positive("repeats", self.repeats)
        imports.run(repeats=self.repeats)


#: What `raps bench all` runs: the benchmarks that take minutes, not hours.
QUICK = ("overhead", "render", "episode", "stop-tolerance")


@dataclass
class All(Recorded):
    task: str | None = None
    """Task id for every benchmark of the set (default: each benchmark's own)."""
    success_check_every: int = 50
    """overhead: success probe interval, in low-level steps."""

    def run(self) -> None:
        given = {"success_check_every": self.success_check_every}
        if self.task is not None:
            given["task"] = self.task
        for name in QUICK:
            options = BENCHMARKS[name].options
            # Each benchmark takes the flags of `all` it has; its own defaults fill the rest.
            own = {f.name for f in dataclasses.fields(options)}
            options(**{k: v for k, v in given.items() if k in own}).run()


BENCHMARKS: dict[str, Benchmark] = {
    "overhead": Benchmark(Overhead, "time per low-level step of a primitive env.step vs a bare MuJoCo loop"),
    "render": Benchmark(Render, "64x64 frames/s of the env's renderer vs MuJoCo's Renderer, same scene"),
    "episode": Benchmark(
        Episode, "episode wall-clock, primitives vs raw actions: simulated, and modelled on a robot"
    ),
    "stop-tolerance": Benchmark(
        StopTolerance, "low-level steps and final pose error of the early stop vs the fixed horizon"
    ),
    "learning": Benchmark(
        Learning, "SAC over primitives vs raw actions from state, equal wall-clock per run"
    ),
    "dreamer-throughput": Benchmark(
        DreamerThroughput, "Dreamer world-model updates: sequences/s and where an update's time goes"
    ),
    "reproducible-cost": Benchmark(
        ReproducibleCost, "SAC and Dreamer update time with the reproducible-kernels mode on vs off"
    ),
    "robosuite-overhead": Benchmark(
        RobosuiteOverhead,
        "OSC iterations/s of primitive env.steps (lean OSC, robosuite's controller) vs robosuite's env.step",
    ),
    "robosuite-episode": Benchmark(
        RobosuiteEpisode, "robosuite episode wall-clock from 64x64 pixels, primitives vs raw OSC actions"
    ),
    "robosuite-scripted": Benchmark(
        RobosuiteScripted, "success of the scripted robosuite solutions as an arm x task table"
    ),
    "sweep-overhead": Benchmark(
        SweepOverhead, "what Ray Tune adds to a trial: the same SAC run directly and through raps sweep"
    ),
    "skills-overhead": Benchmark(
        SkillsOverhead, "time per low-level step of the VICES and DMP baselines vs raw control"
    ),
    "import-time": Benchmark(
        ImportTime, "wall-clock of importing raps, raps.train and raps.cli, and the heavy packages each loads"
    ),
    "all": Benchmark(All, f"the quick set, one after the other: {', '.join(QUICK)}"),
}
