"""The `raps` command line: one tyro application whose subcommands are the entries of `COMMANDS`.

`raps --help` lists the commands, `raps COMMAND --help` a command's flags, `raps bench --help` the
benchmarks of `raps.bench.registry`. Each command's flags are a dataclass (`raps train`'s is
`raps.train.TrainConfig`, `raps eval`'s `raps.evaluate.EvalConfig`) and its run function imports what
the work needs (torch, matplotlib, Ray) only when it runs: `raps --help` and `raps tasks` import none
of them.

Errors: flags tyro cannot parse exit with tyro's message and status 2 (`SystemExit`); values it parses
but a command rejects raise `ValueError`, which `main` prints as `raps: error: ...` and returns 2.
An unknown command (or benchmark) name is such an error too, --help or not. A reader that closes the
pipe (`raps tasks | head`) ends the command quietly with status 141, as SIGPIPE ends Unix tools.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import tyro

PlotMetric = Literal["eval_success", "train_success", "eval_return", "train_return"]


@dataclass
class Demo:
    out: Path = Path("demo_out")
    """Output directory."""
    seeds: int = 5
    """Seeds per task for the success table."""
    video_size: int = 256
    """Video frame edge in pixels."""
    record_every: int = 20
    """Low-level steps per video frame."""
    train_steps: int = 4000
    """SAC training steps over primitives (0 skips the training part)."""


@dataclass
class Plot:
    runs: Annotated[tyro.conf.Positional[tuple[Path, ...]], tyro.conf.arg(metavar="RUN_DIR...")]
    """Run directories (one or more)."""
    out: Path = Path("plots/curves.png")
    """Output PNG stem: <stem>_<metric>.png, one file per figure."""
    metric: tuple[PlotMetric, ...] | None = None
    """Curves to draw (default: eval_success train_success; none with --usage alone)."""
    usage: bool = False
    """The eval policy's primitive usage vs env steps: <stem>_eval_usage.png (calls per primitive)
    and <stem>_eval_unique_primitives.png (unique primitives per episode, mean +- std over the runs)."""


@dataclass
class Tasks:
    suite: str | None = None
    """Only this suite's tasks (default: every installed suite's)."""
    controls: bool = False
    """List each suite's control modes instead of its task ids."""


@dataclass
class Sweep:
    file: Annotated[tyro.conf.Positional[str], tyro.conf.arg(metavar="FILE")]
    """Experiment file, e.g. experiments/metaworld-six.yaml."""
    scale: Literal["cpu", "full"] = "cpu"
    """The file's scale."""
    address: str | None = None
    """Join a running Ray cluster (auto, HOST:PORT or ray://HOST:PORT); default: start a local Ray."""
    max_concurrent: int | None = None
    """Trials running at once."""
    storage: str = "sweeps"
    """Directory of sweeps (<storage>/<name>-<scale>); on a cluster a path every node shares."""
    resume: bool = False
    """Continue a sweep: only unfinished trials run."""
    dry_run: bool = False
    """Validate, print the trials and their cost, exit."""
    reuse: tuple[str, ...] = ()
    """Sweep directories or archives (e.g. docs/results/kitchen-single/sweep) whose finished trials
    stand in for this sweep's trials with the same train config instead of running them again."""


@dataclass
class Report:
    sweep_dirs: Annotated[
        tyro.conf.Positional[tuple[Path, ...]], tyro.conf.arg(metavar="SWEEP_DIR [SWEEP_DIR ...]")
    ]
    """A sweep directory (<storage>/<name>-<scale>), or several of one study: each gets its report in
    OUT/<name>/ and OUT/REPORT.md and OUT/summary.csv gather them (claims, summaries, figures)."""
    out: Path | None = None
    """Output directory (default: SWEEP_DIR/report; needed with several sweeps)."""
    archive: bool = False
    """Also write OUT/sweep (with several sweeps OUT/<name>/sweep): the finished trials without
    checkpoints (merged into an earlier archive of the same experiment, or replacing another
    experiment's archive whose every finished trial this sweep took over with --reuse); the report is
    then made from it. Copy it to <storage>/<name>-<scale> and `raps sweep FILE --resume` to continue
    the sweep on another machine."""
    late_fraction: float = 0.2
    """The share of each run's budget whose evaluations make its late_success and held (the claims'
    default metric), in (0, 1]."""
    ceiling: Path | None = None
    """A directory of plan files (raps plan --save): the tasks the privileged planner solved, shown in
    the per-task figure and table of a many-task sweep (e.g. docs/results/metaworld-50/plans)."""


@dataclass
class Plan:
    task: Annotated[tyro.conf.Positional[str], tyro.conf.arg(metavar="TASK")]
    """Task id, e.g. metaworld-drawer-close (raps tasks lists them)."""
    task_seed: int = 0
    """The placement (single-task Meta-World: object and goal positions), as raps train --task-seed."""
    seed: int = 0
    """The planner's own random generator."""
    method: Literal["horizon", "receding"] = "receding"
    """CEM over the whole horizon at once, or per decision over the remaining ones (receding horizon)."""
    budget_rollouts: int | None = 400
    """Rollouts in all (None: no limit; then give --budget-seconds)."""
    budget_seconds: float | None = None
    """Wall-clock seconds in all (None: no limit); the plan then depends on the machine's speed."""
    workers: int = 1
    """Processes that run rollouts, each with its own env (the plan is the same for any number)."""
    horizon: int | None = None
    """Decisions per episode (default: the task's, 5 on single tasks)."""
    population: int = 32
    """Candidates per CEM round."""
    elites: int = 6
    """Best candidates each CEM round refits to."""
    robot: str | None = None
    """The arm, for tasks that offer a choice (robosuite)."""
    start_offset: tuple[float, float, float] | None = None
    """Reset option start_offset (m): start the episode from the hand moved by this much."""
    save: Path | None = None
    """Write the plan as JSON here (raps replay FILE replays it)."""


@dataclass
class Replay:
    file: Annotated[tyro.conf.Positional[Path], tyro.conf.arg(metavar="FILE")]
    """A plan file written by raps plan --save."""
    video: Path | None = None
    """Also record the replay as an mp4 here."""
    video_size: int = 256
    """Video frame edge in pixels."""


def _refuse_existing(flag: str, path: Path | None) -> None:
    """A file the user already has is never written over."""
    if path is not None and Path(path).exists():
        raise ValueError(
            f"{flag} {str(path)!r} exists; it is never written over: remove it or give another path"
        )


def _check_positive(flag: str, value: int) -> None:
    if value < 1:
        raise ValueError(f"--{flag} must be a positive integer, got {value}")


def _train(cfg, args: Sequence[str]) -> int:
    from raps.train import train

    # A resume without --total-steps continues to the saved run's target, not to the CLI default.
    steps_given = any(a.split("=")[0].replace("_", "-") == "--total-steps" for a in args)
    train(cfg, keep_total_steps=cfg.resume and not steps_given)
    return 0


def _eval(cfg, _args: Sequence[str]) -> int:
    from raps.evaluate import evaluate_run

    evaluate_run(cfg)
    return 0


def _plot(options: Plot, _args: Sequence[str]) -> int:
    from raps.analysis.plots import plot_runs, plot_usage

    if not options.runs:
        raise ValueError("raps plot needs at least one run directory")
    # --usage alone draws the usage figures only; with --metric, the curves too.
    metrics = options.metric or (() if options.usage else ("eval_success", "train_success"))
    stem = options.out.with_suffix("").as_posix()
    for metric in metrics:
        print(f"wrote {plot_runs(list(options.runs), f'{stem}_{metric}.png', metric=metric)}")
    for out in plot_usage(list(options.runs), options.out) if options.usage else ():
        print(f"wrote {out}")
    return 0


def _bench(options, _args: Sequence[str]) -> int:
    from raps.bench.registry import run_benchmark

    run_benchmark(options)
    return 0


def _tasks(options: Tasks, _args: Sequence[str]) -> int:
    import raps

    if options.controls:
        from raps.suites import available_suites, info

        for suite in [options.suite] if options.suite else available_suites():
            first, *_ = raps.list_tasks(suite)  # (the same check of the suite name)
            print(f"{suite}: {', '.join(info(first).controls)}")
        return 0
    print("\n".join(raps.list_tasks(options.suite)))
    return 0


def _demo(options: Demo, _args: Sequence[str]) -> int:
    from raps.demo import DemoConfig, run

    for flag in ("seeds", "video_size", "record_every"):
        _check_positive(flag.replace("_", "-"), getattr(options, flag))
    if options.train_steps < 0:
        raise ValueError(f"--train-steps must be >= 0, got {options.train_steps}")
    run(DemoConfig(**dataclasses.asdict(options)))
    return 0


def _trials_not_run(exp, options: Sweep) -> dict[str, str]:
    """For --dry-run: the trials a real run with these flags would skip, and why (done in the resumed
    sweep directory, or taken from a --reuse source)."""
    from raps.sweep.archive import done_trial_ids, reusable_trials, sweep_label
    from raps.sweep.runner import sweep_directory

    trials = exp.trials()
    done = done_trial_ids(sweep_directory(exp, Path(options.storage)), trials) if options.resume else set()
    skip = dict.fromkeys(sorted(done), "done")
    for tid, (source, match) in reusable_trials(trials, [Path(r) for r in options.reuse], done).items():
        skip[tid] = f"reused {sweep_label(source)}/{match}"
    return skip


def _sweep(options: Sweep, _args: Sequence[str]) -> int:
    import os
    import shlex

    from raps.sweep.cost import dry_run_text
    from raps.sweep.experiment import load
    from raps.sweep.runner import STOPPED_EXIT_CODE, SweepOptions, check_storage, run_sweep

    check_storage(options.storage)  # on the text: Path("s3://b/x") would be the directory s3:/b/x
    if options.max_concurrent is not None:
        _check_positive("max-concurrent", options.max_concurrent)
    exp = load(options.file, options.scale)
    if options.dry_run:
        concurrency = options.max_concurrent or max(1, int((os.cpu_count() or 1) // exp.cpus))
        skip = _trials_not_run(exp, options)
        print(dry_run_text(exp, concurrency=concurrency if options.address is None else None, skip=skip))
        return 0
    given = [options.file, "--scale", options.scale]
    for flag, value in (("--address", options.address), ("--max-concurrent", options.max_concurrent)):
        given += [flag, str(value)] if value is not None else []
    given += ["--storage", options.storage] + (["--resume"] if options.resume else [])
    given += ["--reuse", *options.reuse] if options.reuse else []
    outcome = run_sweep(
        exp,
        SweepOptions(
            storage=Path(options.storage),
            address=options.address,
            max_concurrent=options.max_concurrent,
            resume=options.resume,
            command=shlex.join(["raps", "sweep", *given]),
            reuse=tuple(Path(r) for r in options.reuse),
        ),
    )
    print(
        f"sweep {outcome.directory}: {len(outcome.done)} done, {len(outcome.failed)} failed, "
        f"{len(outcome.unfinished)} unfinished; results.csv and summary.csv written"
    )
    for tid, error in outcome.failed.items():
        print(f"  failed: {tid}: {error.strip().splitlines()[0] if error.strip() else ''}", file=sys.stderr)
    if outcome.stopped:
        resume = [options.file, "--scale", options.scale, "--storage", options.storage, "--resume"]
        resume += ["--address", options.address] if options.address is not None else []
        print(
            f"raps sweep: stopped by SIGTERM (exit status {STOPPED_EXIT_CODE}); the unfinished trials "
            f"continue from their last checkpoints with: {shlex.join(['raps', 'sweep', *map(str, resume)])}",
            file=sys.stderr,
        )
        return STOPPED_EXIT_CODE
    return 0 if not outcome.failed and not outcome.unfinished else 1


def _report(options: Report, _args: Sequence[str]) -> int:
    from raps.sweep.report import write_report
    from raps.sweep.results import check_late_fraction

    check_late_fraction(options.late_fraction)
    if not options.sweep_dirs:
        raise ValueError("give at least one sweep directory (<storage>/<name>-<scale>)")
    if len(options.sweep_dirs) > 1:
        from raps.sweep.combined import write_combined_report

        if options.ceiling is not None:
            raise ValueError("--ceiling goes with one sweep directory (a many-task sweep), not several")

        if options.out is None:
            raise ValueError("--out is needed with several sweep directories (their combined report)")
        report = write_combined_report(
            list(options.sweep_dirs), options.out, options.archive, options.late_fraction
        )
        print(f"wrote {report}")
        return 0
    source, out = options.sweep_dirs[0], options.out
    if options.archive:
        from raps.sweep.archive import archive_sweep

        out = out if out is not None else source / "report"
        source = archive_sweep(source, out)
        print(f"wrote {source}")
    print(f"wrote {write_report(source, out, options.late_fraction, options.ceiling)}")
    return 0


def _plan(options: Plan, _args: Sequence[str]) -> int:
    from raps.plan import EnvSpec, PlannerConfig, describe, plan, save

    for flag in ("horizon", "budget_rollouts", "population", "elites", "workers"):
        if getattr(options, flag) is not None:
            _check_positive(flag.replace("_", "-"), getattr(options, flag))
    if options.budget_seconds is not None and not options.budget_seconds > 0:
        raise ValueError(f"--budget-seconds must be a positive number, got {options.budget_seconds}")
    if options.budget_rollouts is None and options.budget_seconds is None:
        raise ValueError("give a budget: --budget-rollouts N, --budget-seconds S, or both")
    cfg = PlannerConfig(
        method=options.method,
        seed=options.seed,
        budget_rollouts=options.budget_rollouts,
        budget_seconds=options.budget_seconds,
        population=options.population,
        elites=options.elites,
        workers=options.workers,
    )
    cfg.check()  # before any env is built
    _refuse_existing("--save", options.save)  # before the search, not after it
    spec = EnvSpec(options.task, options.task_seed, options.horizon, options.robot, options.start_offset)
    result = plan(spec, cfg)
    print(describe(result))
    if options.save is not None:
        print(f"wrote {save(result, options.save)}")
    return 0 if result["success"] else 1


def _replay(options: Replay, _args: Sequence[str]) -> int:
    from raps.plan import load, replay

    _check_positive("video-size", options.video_size)
    _refuse_existing("--video", options.video)
    data = load(options.file)
    result = replay(data, options.video, options.video_size)
    for i, step in enumerate(result.steps):
        args = " ".join(f"{k}={v:+.3f}" for k, v in step["args"].items())
        print(f"  {i + 1}. {step['primitive']:<20s} {args}{'  -> success' if step['success'] else ''}")
    same = result.final_physics_sha256 == data.get("final_physics_sha256")
    print(
        f"{data['task']} (task seed {data['task_seed']}): replayed from reset, "
        f"{'success' if result.success else 'no success'} "
        f"(saved: {'success' if data['success'] else 'no success'}); "
        f"final physics state {'bit-identical to' if same else 'differs from'} the saved run"
    )
    if options.video is not None:
        print(f"wrote {options.video}")
    return 0 if result.success else 1


def _data_commands() -> Any:
    """`raps data`'s subcommands (collect, check, info); minari is imported only when one runs."""
    from raps.data.options import Check, Collect, Info

    return Union[  # noqa: UP007
        tuple(
            Annotated[cls, tyro.conf.subcommand(name, description=(cls.__doc__ or "").split("\n")[0])]
            for name, cls in (("collect", Collect), ("check", Check), ("info", Info))
        )
    ]


def _data(options, _args: Sequence[str]) -> int:
    import json

    from raps.data import Check, Collect, check, collect, info

    if isinstance(options, Collect):
        for dataset_id, c in collect(options).items():
            print(
                f"wrote {dataset_id}: {c['episodes']} episodes, {c['steps']} steps, "
                f"all targets completed in {c['success_share']:.2f} of episodes"
            )
        return 0
    if isinstance(options, Check):
        r = check(options)
        for row in r["rows"]:
            missing = "" if row["reproduced"] else "  (not reproduced)"
            print(
                f"  episode {row['episode']}: primitive run completed "
                f"{row['primitive_completed'] or 'none'}, "
                f"raw replay {row['replay_completed'] or 'none'}{missing}"
            )
        print(
            f"{r['id']}: the raw replay reproduces the primitive run's subtasks in "
            f"{r['reproduced_share']:.2f} of {r['episodes']} episodes; "
            f"identical to the recorded raw episode in {r['same_as_recorded_share']:.2f}"
        )
        return 0
    print(json.dumps(info(options), indent=1))
    return 0


def _prior_commands() -> Any:
    """`raps prior`'s subcommands (train, info); torch is imported only when training runs."""
    from raps.priors.options import Info, Train

    return Union[  # noqa: UP007
        tuple(
            Annotated[cls, tyro.conf.subcommand(name, description=(cls.__doc__ or "").split("\n")[0])]
            for name, cls in (("train", Train), ("info", Info))
        )
    ]


def _prior(options, _args: Sequence[str]) -> int:
    import json

    from raps import machine
    from raps.priors.options import Train

    if isinstance(options, Train):
        # As raps train: the kernel paths pinned before torch loads, so that a prior trained again on
        # another x86-64 CPU with AVX2 has the same weights (prior.json's weights_sha256 says whether).
        mode = machine.pin_environment(True)
    from raps.priors import read_info, train_prior

    if not isinstance(options, Train):
        info = read_info(options.prior, finished=False)
        keys = ("method", "dataset", "state_dim", "action_dim", "latent_dim", "latent_bound")
        keys += ("steps_per_decision", "steps_done", "seed", "held_out", "cost", "weights_sha256", "commit")
        keys += ("machine", "kernels", "in_progress")
        record = info.record
        print(
            json.dumps(
                {k: record["dataset"]["id"] if k == "dataset" else record.get(k) for k in keys}, indent=1
            )
        )
        return 0
    if options.steps is not None and options.steps < 1:
        raise ValueError(f"--steps must be a positive integer, got {options.steps}")
    if options.seed is not None and options.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer, got {options.seed}")
    machine.enter_mode(mode)
    result = train_prior(
        options.method,
        options.dataset,
        options.out,
        data_path=options.data_path,
        steps=options.steps,
        seed=options.seed,
        resume=options.resume,
    )
    held = ", ".join(f"{k} {v:.4g}" for k, v in result.held_out.items())
    print(
        f"wrote {options.method} prior {result.out_dir}: {result.steps_done} steps, "
        f"{result.cpu_seconds:.1f} CPU s ({result.wall_seconds:.1f} s wall); held out: {held}"
    )
    return 0


def _train_config() -> type:
    from raps.train import TrainConfig  # torch-free: the config lives apart from the trainers

    return TrainConfig


def _eval_config() -> type:
    from raps.evaluate import EvalConfig

    return EvalConfig


def _benchmarks() -> Any:
    """`raps bench`'s subcommands: one per entry of the benchmark registry."""
    from raps.bench.registry import BENCHMARKS

    return Union[  # noqa: UP007 (tyro reads a typing.Union of annotated options)
        tuple(
            Annotated[b.options, tyro.conf.subcommand(name, description=b.description)]
            for name, b in BENCHMARKS.items()
        )
    ]


@dataclass(frozen=True)
class Command:
    description: str
    """One line, listed by `raps --help`."""
    options: Callable[[], Any]
    """Returns the type tyro parses the command's flags into (a dataclass, or a Union of subcommands)."""
    run: Callable[[Any, Sequence[str]], int]
    """Runs the command with its parsed options and its own arguments (argv after the command's name,
    for rules that depend on what was typed); returns the exit status."""


COMMANDS: dict[str, Command] = {
    "train": Command(
        "train dreamer / sac / ppo on a task (every field: raps train --help)",
        _train_config,
        _train,
    ),
    "eval": Command("evaluate a run's latest (or best) checkpoint", _eval_config, _eval),
    "plot": Command(
        "learning curves of runs: success vs env steps / wall-clock / updates; eval primitive usage",
        lambda: Plot,
        _plot,
    ),
    "bench": Command(
        "benchmarks: each prints its report; --record FILE appends it to a file too", _benchmarks, _bench
    ),
    "tasks": Command("list the registered task ids (or each suite's control modes)", lambda: Tasks, _tasks),
    "demo": Command(
        "a short SAC run over primitives, then the scripted solutions of every suite: videos + plots",
        lambda: Demo,
        _demo,
    ),
    "sweep": Command(
        "run an experiment file's grid of raps train runs on Ray Tune (local Ray or a cluster)",
        lambda: Sweep,
        _sweep,
    ),
    "report": Command("figures and REPORT.md (with the claims table) of a sweep", lambda: Report, _report),
    "plan": Command(
        "CEM over primitive sequences with the simulator as the model: a solution that replays from reset",
        lambda: Plan,
        _plan,
    ),
    "replay": Command("replay a plan file from reset (success, --video)", lambda: Replay, _replay),
    "data": Command(
        "offline datasets in Minari's format: collect (raw and primitive layouts), check (raw replay), info",
        _data_commands,
        _data,
    ),
    "prior": Command(
        "behaviour priors for control=spirl|parrot: train (SPiRL-CL or PARROT on a raw dataset), info",
        _prior_commands,
        _prior,
    ),
}


def _application() -> Any:
    """The tyro type of the whole command line: a Union with one subcommand per entry of `COMMANDS`."""
    return Union[  # noqa: UP007
        tuple(
            Annotated[
                Any, tyro.conf.subcommand(name, description=c.description, constructor_factory=c.options)
            ]
            for name, c in COMMANDS.items()
        )
    ]


def parse(argv: Sequence[str]) -> Any:
    """The options `raps ARGV` would run with (tyro exits with status 2 on flags it cannot parse)."""
    return tyro.cli(
        _application(),
        args=list(argv),
        prog="raps",
        description="Robot RL over parameterized action primitives (RAPS) on MuJoCo.",
    )


def _unknown_command(argv: Sequence[str]) -> str | None:
    """The error for a command (or benchmark) name that does not exist: tyro would print the help of
    the level above and exit 0 when --help follows it."""
    if argv and not argv[0].startswith("-") and argv[0] not in COMMANDS:
        return f"unknown command {argv[0]!r}; the commands are {', '.join(COMMANDS)} (raps --help)"
    if len(argv) > 1 and argv[0] == "bench" and not argv[1].startswith("-"):
        from raps.bench.registry import BENCHMARKS

        if argv[1] not in BENCHMARKS:
            return f"unknown benchmark {argv[1]!r}; the benchmarks are {', '.join(BENCHMARKS)}"
    return None


def main(argv: Sequence[str] | None = None) -> int:
    try:
        return _main(list(sys.argv[1:] if argv is None else argv))
    except BrokenPipeError:
        # The reader went away (`raps tasks | head`): stop quietly, as Unix tools do, with the status of
        # a process ended by SIGPIPE; stdout goes to /dev/null so that the flush at exit fails no more.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE


def _main(argv: list[str]) -> int:
    unknown = _unknown_command(argv)
    if unknown is not None:
        print(f"raps: error: {unknown}", file=sys.stderr)
        return 2
    options = parse(argv)
    # A successful parse starts with the command's name: the application has no flags of its own.
    try:
        status = COMMANDS[argv[0]].run(options, argv[1:])
        sys.stdout.flush()  # here, so that a closed pipe is a BrokenPipeError that `main` handles
        return status
    except ValueError as e:
        print(f"raps: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
