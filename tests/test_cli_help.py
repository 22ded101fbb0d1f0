"""`--help` at each level of the command line lists what is there: every command with its description,
every benchmark with its description, every command's and benchmark's own flags."""

import os
import re
import subprocess
import sys

import pytest

from raps.bench.registry import BENCHMARKS
from raps.cli import COMMANDS, main

#: The commands and benchmarks the README documents; a new one is added here and to the README.
DOCUMENTED_COMMANDS = (
    "train", "eval", "plot", "bench", "tasks", "demo", "sweep", "report", "plan", "replay", "data", "prior",
)  # fmt: skip
DOCUMENTED_BENCHMARKS = (
    "overhead", "render", "episode", "stop-tolerance", "learning", "dreamer-throughput",
    "reproducible-cost", "robosuite-overhead", "robosuite-episode", "robosuite-scripted", "sweep-overhead",
    "skills-overhead", "import-time", "all",
)  # fmt: skip


def help_text(argv, capsys, monkeypatch) -> str:
    """What `raps ARGV --help` prints, with the box drawing removed and whitespace collapsed (so that a
    description wrapped over two lines still reads as one)."""
    monkeypatch.setenv("COLUMNS", "200")
    with pytest.raises(SystemExit) as done:
        main([*argv, "--help"])
    assert done.value.code == 0
    return " ".join(re.sub(r"[│╭╮╰╯─•]", " ", capsys.readouterr().out).split())


def test_raps_help_lists_every_command_with_its_description(capsys, monkeypatch):
    assert tuple(COMMANDS) == DOCUMENTED_COMMANDS
    text = help_text([], capsys, monkeypatch)
    for name, command in COMMANDS.items():
        assert command.description and "\n" not in command.description
        assert f"{name} {command.description}" in text


def test_bench_help_lists_every_benchmark_with_its_description(capsys, monkeypatch):
    assert tuple(BENCHMARKS) == DOCUMENTED_BENCHMARKS
    text = help_text(["bench"], capsys, monkeypatch)
    for name, bench in BENCHMARKS.items():
        assert bench.description and "\n" not in bench.description
        assert f"{name} {bench.description}" in text


#: The flags each command's and benchmark's help must list.
HELP_FLAGS = {
    ("train",): ["--task", "--algo", "--control", "--total-steps", "--resume", "--sac.batch-size"],
    ("eval",): ["--run", "--episodes", "--video", "--checkpoint"],
    ("plot",): ["RUN_DIR", "--out", "--metric", "--usage"],
    ("tasks",): ["--suite", "--controls"],
    ("demo",): ["--out", "--seeds", "--video-size", "--record-every", "--train-steps"],
    ("sweep",): ["FILE", "--scale", "--address", "--max-concurrent", "--storage", "--resume", "--dry-run"],
    ("report",): ["SWEEP_DIR", "--out"],
    ("plan",): ["TASK", "--task-seed", "--method", "--budget-rollouts", "--budget-seconds", "--workers"],
    ("replay",): ["FILE", "--video"],
    ("data",): ["collect", "check", "info"],
    ("prior",): ["train", "info"],
    ("prior", "train"): ["--method", "--dataset", "--data-path", "--out", "--steps", "--seed", "--resume"],
    ("bench", "overhead"): ["--task", "--success-check-every"],
    ("bench", "render"): ["--task"],
    ("bench", "episode"): ["--task"],
    ("bench", "stop-tolerance"): ["--task"],
    ("bench", "learning"): ["--minutes", "--seeds", "--reward", "--task", "--task-seed", "--train-args"],
    ("bench", "dreamer-throughput"): ["--obs", "--compare"],
    ("bench", "reproducible-cost"): ["--repeats", "--block-seconds"],
    ("bench", "robosuite-overhead"): ["--task", "--robot"],
    ("bench", "robosuite-episode"): ["--task", "--robot"],
    ("bench", "robosuite-scripted"): ["--task", "--robot", "--seeds"],
    ("bench", "sweep-overhead"): ["--task", "--steps"],
    ("bench", "skills-overhead"): ["--task"],
    ("bench", "import-time"): ["--repeats"],
    ("bench", "all"): ["--task", "--success-check-every"],
}


def test_every_command_and_benchmark_has_a_help_case():
    expected = {(c,) for c in COMMANDS if c != "bench"} | {("bench", b) for b in BENCHMARKS}
    expected |= {("prior", "train")}
    assert set(HELP_FLAGS) == expected


@pytest.mark.parametrize("argv", HELP_FLAGS, ids=" ".join)
def test_each_command_help_lists_its_flags(argv, capsys, monkeypatch):
    text = help_text(list(argv), capsys, monkeypatch)
    assert text.startswith(f"usage: raps {' '.join(argv)} ")
    for flag in HELP_FLAGS[argv]:
        assert flag in text


def test_listing_and_help_import_no_torch_nor_plotting():
    """`raps --help`, `raps bench --help` and `raps tasks` stay quick: the heavy imports wait for the
    commands that need them."""
    code = (
        "import contextlib, io, sys\n"
        "from raps.cli import main\n"
        "for argv in (['--help'], ['bench', '--help'], ['train', '--help']):\n"
        "    with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        "        main(argv)\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['tasks']) == 0\n"
        "print(sorted(m for m in ('torch', 'stable_baselines3', 'matplotlib', 'ray') if m in sys.modules))\n"
    )
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"
