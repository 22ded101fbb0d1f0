"""The `raps` command line: `raps demo`, `raps bench <name>`, `raps tasks`."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

BENCHES = (
    "overhead",
    "render",
    "episode",
    "stop-tolerance",
    "learning",
    "dreamer-throughput",
    "robosuite-overhead",
    "robosuite-episode",
    "robosuite-scripted",
    "sweep-overhead",
    "skills-overhead",
    "all",
)

PLOT_METRICS = ("eval_success", "train_success", "eval_return", "train_return")


def _demo(args) -> int:
    from raps.demo import DemoConfig, run

    if args.train_steps < 0:
        raise ValueError(f"--train-steps must be >= 0, got {args.train_steps}")
    run(
        DemoConfig(
            out=Path(args.out),
            seeds=args.seeds,
            video_size=args.video_size,
            record_every=args.record_every,
            train_steps=args.train_steps,
        )
    )
    return 0


def _bench(args) -> int:
    from raps.bench import episode, overhead, render, stop_tolerance

    names = ("overhead", "render", "episode", "stop-tolerance") if args.name == "all" else (args.name,)
    for name in names:
        if name == "overhead":
            overhead.run(args.task or "metaworld-drawer-close", success_check_every=args.success_check_every)
        elif name == "render":
            render.run(args.task or "metaworld-drawer-close")
        elif name == "episode":
            episode.run(args.task or "metaworld-drawer-close")
        elif name == "stop-tolerance":
            stop_tolerance.run(args.task or "metaworld-reach")
        elif name == "robosuite-scripted":
            from raps.bench import robosuite as rs_bench

            tasks = tuple(args.task.split(",")) if args.task else ("robosuite-lift", "robosuite-door")
            robots = tuple(args.robot.split(",")) if args.robot else None
            rs_bench.scripted(tasks, robots, seeds=args.seeds or 20)
        elif name in ("robosuite-overhead", "robosuite-episode"):
            from raps.bench import robosuite as rs_bench

            bench = rs_bench.overhead if name == "robosuite-overhead" else rs_bench.episode
            bench(args.task or "robosuite-lift", robot=args.robot or "Panda")
        elif name == "skills-overhead":
            from raps.bench import skills_overhead

            skills_overhead.run(tuple(args.task.split(",")) if args.task else skills_overhead.DEFAULT_TASKS)
        elif name == "sweep-overhead":
            from raps.bench import sweep_overhead

            sweep_overhead.run(task=args.task or "metaworld-drawer-close", steps=args.steps)
        elif name == "dreamer-throughput":
            from raps.bench import dreamer_throughput

            dreamer_throughput.run(obs=args.obs, compare=args.compare)
        elif name == "learning":
            from raps.bench import learning

            tasks = (
                tuple(args.task.split(","))
                if args.task
                else ("metaworld-drawer-close", "metaworld-sweep-into")
            )
            learning.run(
                tasks=tasks,
                seeds=tuple(range(args.seeds or 3)),
                minutes=args.minutes,
                reward=args.reward,
                task_seed=args.task_seed,
                train_args=tuple(shlex.split(args.train_args)),
            )
    return 0


def _train(argv: list[str]) -> int:
    import tyro

    from raps.train import TrainConfig, train

    cfg = tyro.cli(TrainConfig, args=argv, prog="raps train")
    # A resume without --total-steps continues to the saved run's target, not to the CLI default.
    steps_given = any(a.split("=")[0].replace("_", "-") == "--total-steps" for a in argv)
    train(cfg, keep_total_steps=cfg.resume and not steps_given)
    return 0


def _eval(argv: list[str]) -> int:
    import tyro

    from raps.evaluate import EvalConfig, evaluate_run

    evaluate_run(tyro.cli(EvalConfig, args=argv, prog="raps eval"))
    return 0


def _plot(args) -> int:
    from raps.analysis.plots import plot_runs, plot_usage

    runs = [Path(r) for r in args.runs]
    # --usage alone draws the usage figures only; with --metric, the curves too.
    metrics = args.metric or ([] if args.usage else list(PLOT_METRICS[:2]))
    for metric in metrics:
        out = plot_runs(runs, Path(args.out).with_suffix("").as_posix() + f"_{metric}.png", metric=metric)
        print(f"wrote {out}")
    for out in plot_usage(runs, Path(args.out)) if args.usage else ():
        print(f"wrote {out}")
    return 0


def _tasks(args) -> int:
    import raps

    if args.controls:
        from raps.suites import available_suites, info

        for suite in [args.suite] if args.suite else available_suites():
            first, *_ = raps.list_tasks(suite)  # (the same check of the suite name)
            print(f"{suite}: {', '.join(info(first).controls)}")
        return 0
    print("\n".join(raps.list_tasks(args.suite)))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="raps", description="Robot RL over parameterized action primitives."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("train", help="train dreamer / sac / ppo on a task (raps train --help)", add_help=False)
    sub.add_parser("eval", help="evaluate a run's latest checkpoint (raps eval --help)", add_help=False)
    demo = sub.add_parser(
        "demo",
        help="a short SAC run over primitives, then the scripted solutions of every suite: videos + plots",
    )
    demo.add_argument("--out", default="demo_out", help="output directory (default: demo_out)")
    demo.add_argument("--seeds", type=_positive, default=5, help="seeds per task for the success table")
    demo.add_argument("--video-size", type=_positive, default=256, help="video frame edge in pixels")
    demo.add_argument("--record-every", type=_positive, default=20, help="low-level steps per video frame")
    demo.add_argument(
        "--train-steps",
        type=int,
        default=4000,
        help="SAC training steps over primitives (0 skips the training part)",
    )
    demo.set_defaults(func=_demo)
    bench = sub.add_parser("bench", help="benchmarks; results are appended to docs/benchmarks.md")
    bench.add_argument("name", choices=BENCHES)
    bench.add_argument("--task", default=None, help="task id (default depends on the benchmark)")
    bench.add_argument(
        "--success-check-every",
        type=_positive,
        default=50,
        help="success probe interval for the overhead benchmark",
    )
    bench.add_argument(
        "--robot",
        default=None,
        help="robosuite-*: the arm (default Panda); robosuite-scripted: comma-separated (default: all)",
    )
    bench.add_argument("--obs", default="pixels", choices=["pixels", "state"], help="dreamer-throughput: obs")
    bench.add_argument(
        "--compare",
        action="store_true",
        help="dreamer-throughput: also time the code before the decoder speed-up, side by side",
    )
    bench.add_argument("--minutes", type=float, default=15.0, help="learning: wall-clock budget per run")
    bench.add_argument(
        "--steps", type=_positive, default=1000, help="sweep-overhead: env steps of the timed trial"
    )
    bench.add_argument(
        "--reward",
        default="sparse",
        choices=["sparse", "dense", "progress"],
        help=(
            "learning: the task reward (sparse: success, as in the paper; dense: the suite's shaped "
            "reward; progress: success plus distance shaping, Meta-World sweep-into and hand-insert)"
        ),
    )
    bench.add_argument(
        "--train-args",
        default="",
        help="learning: extra `raps train` flags for every run, e.g. --train-args='--sac.her'",
    )
    bench.add_argument(
        "--task-seed",
        type=int,
        default=None,
        help=(
            "learning: build every run's task with this seed (one Meta-World placement for all seeds, as "
            "in the paper); default: each seed its own placement"
        ),
    )
    bench.add_argument(
        "--seeds",
        type=_positive,
        default=None,
        help="learning: seeds per task and control (default 3); robosuite-scripted: seeds (default 20)",
    )
    bench.set_defaults(func=_bench)
    plot = sub.add_parser(
        "plot",
        help="learning curves of runs: success vs env steps / wall-clock / updates; eval primitive usage",
    )
    plot.add_argument("runs", nargs="+", help="run directories")
    plot.add_argument(
        "--out", default="plots/curves.png", help="output PNG stem: <stem>_<metric>.png, one file per figure"
    )
    plot.add_argument(
        "--metric",
        nargs="+",
        default=None,
        choices=PLOT_METRICS,
        help="curves to draw (default: eval_success train_success; none with --usage alone)",
    )
    plot.add_argument(
        "--usage",
        action="store_true",
        help=(
            "the eval policy's primitive usage vs env steps: <stem>_eval_usage.png (calls per primitive, "
            "mean over the runs) and <stem>_eval_unique_primitives.png (unique primitives per episode, "
            "mean +- std)"
        ),
    )
    plot.set_defaults(func=_plot)
    _add_sweep_commands(sub)
    tasks = sub.add_parser("tasks", help="list the registered task ids")
    tasks.add_argument("--suite", default=None)
    tasks.add_argument(
        "--controls", action="store_true", help="list each suite's control modes instead of its task ids"
    )
    tasks.set_defaults(func=_tasks)
    return parser


def _sweep(args) -> int:
    import os
    import shlex

    from raps.sweep.cost import dry_run_text
    from raps.sweep.experiment import load
    from raps.sweep.runner import SweepOptions, run_sweep

    exp = load(args.file, args.scale)
    if args.dry_run:
        concurrency = args.max_concurrent or max(1, int((os.cpu_count() or 1) // exp.cpus))
        print(dry_run_text(exp, concurrency=concurrency if args.address is None else None))
        return 0
    given = [args.file, "--scale", args.scale]
    for flag, value in (("--address", args.address), ("--max-concurrent", args.max_concurrent)):
        given += [flag, str(value)] if value is not None else []
    given += ["--storage", args.storage] + (["--resume"] if args.resume else [])
    options = SweepOptions(
        storage=Path(args.storage),
        address=args.address,
        max_concurrent=args.max_concurrent,
        resume=args.resume,
        command=shlex.join(["raps", "sweep", *given]),
    )
    outcome = run_sweep(exp, options)
    print(
        f"sweep {outcome.directory}: {len(outcome.done)} done, {len(outcome.failed)} failed, "
        f"{len(outcome.unfinished)} unfinished; results.csv and summary.csv written"
    )
    for tid, error in outcome.failed.items():
        print(f"  failed: {tid}: {error.strip().splitlines()[0] if error.strip() else ''}", file=sys.stderr)
    return 0 if not outcome.failed and not outcome.unfinished else 1


def _report(args) -> int:
    from raps.sweep.report import write_report

    print(f"wrote {write_report(Path(args.sweep_dir), Path(args.out) if args.out else None)}")
    return 0


def _add_sweep_commands(sub) -> None:
    sweep = sub.add_parser(
        "sweep",
        help="run an experiment file's grid of raps train runs on Ray Tune (local Ray or a cluster)",
    )
    sweep.add_argument("file", help="experiment file, e.g. experiments/metaworld-six.yaml")
    sweep.add_argument("--scale", default="cpu", choices=["cpu", "full"], help="the file's scale")
    sweep.add_argument(
        "--address",
        default=None,
        help="join a running Ray cluster (auto, HOST:PORT or ray://HOST:PORT); default: start a local Ray",
    )
    sweep.add_argument("--max-concurrent", type=_positive, default=None, help="trials running at once")
    sweep.add_argument(
        "--storage",
        default="sweeps",
        help="directory of sweeps (<storage>/<name>-<scale>); on a cluster a path every node shares",
    )
    sweep.add_argument("--resume", action="store_true", help="continue a sweep: only unfinished trials run")
    sweep.add_argument("--dry-run", action="store_true", help="validate, print the trials and cost, exit")
    sweep.set_defaults(func=_sweep)
    report = sub.add_parser("report", help="figures and REPORT.md (with the claims table) of a sweep")
    report.add_argument("sweep_dir", help="a sweep directory (<storage>/<name>-<scale>)")
    report.add_argument("--out", default=None, help="output directory (default: SWEEP_DIR/report)")
    report.set_defaults(func=_report)


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


TYRO_COMMANDS = {"train": _train, "eval": _eval}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        if argv and argv[0] in TYRO_COMMANDS:
            return TYRO_COMMANDS[argv[0]](argv[1:])
        args = build_parser().parse_args(argv)
        return args.func(args)
    except ValueError as e:
        print(f"raps: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
