"""The command line: demo end to end (scripted part), plot, tasks, bench dispatch, sweep --dry-run,
argument errors."""

import csv
from pathlib import Path

import imageio.v2 as imageio
import pytest

from raps.cli import main

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"


def test_demo_writes_videos_sheet_and_table(tmp_path, capsys):
    out = tmp_path / "demo"
    assert (
        main(
            [
                "demo",
                "--out",
                str(out),
                "--train-steps",
                "0",
                "--seeds",
                "1",
                "--video-size",
                "64",
                "--record-every",
                "100",
            ]
        )
        == 0
    )
    assert len(list(out.glob("metaworld-*.mp4"))) == 6 and len(list(out.glob("kitchen-*.mp4"))) == 9
    # robosuite: Lift on two arms with the same script, and Door.
    assert {p.name for p in out.glob("robosuite-*.mp4")} == {
        "robosuite-lift-Panda.mp4",
        "robosuite-lift-XArm7.mp4",
        "robosuite-door-Panda.mp4",
    }
    assert (out / "contact_sheet.png").stat().st_size > 0 and (out / "success.png").exists()
    # The sheet pads short episodes with white, not black (the Meta-World sky is its only black).
    sheet = imageio.imread(out / "contact_sheet.png")[..., :3]
    assert (sheet.max(axis=-1) < 8).mean() < 0.05
    with open(out / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 18 and all(0.0 <= float(r["success"]) <= 1.0 for r in rows)
    assert "success" in capsys.readouterr().out


def test_tasks_lists_fifty_metaworld(capsys):
    assert main(["tasks", "--suite", "metaworld"]) == 0
    assert len(capsys.readouterr().out.split()) == 50


def test_unknown_suite_is_an_error(capsys):
    assert main(["tasks", "--suite", "atari"]) == 2
    assert "not available" in capsys.readouterr().err


def test_plot_rejects_missing_run(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "none")]) == 2
    assert "no metrics.csv" in capsys.readouterr().err


def test_plot_labels_name_non_paper_settings(tmp_path):
    import json

    from raps.analysis.plots import run_label

    def run(name, **config):
        path = tmp_path / name
        path.mkdir()
        base = {"algo": "sac", "control": "primitives", "seed": 2, "reward": "sparse", "sac": {}}
        (path / "config.json").write_text(json.dumps({"config": {**base, **config}}))
        return path

    assert run_label(run("a")) == "sac primitives s2"
    dense = run("b", reward="dense", start_noise=0.2, sac={"primitive_explore": 0.3})
    assert run_label(dense) == "sac primitives s2 dense starts 0.2 explore 0.3"
    her = run("c", start_noise=0.1, start_fraction=0.5, sac={"her": True}, task_seed=42)
    assert run_label(her) == "sac primitives s2 starts 0.1 x0.5 her task seed 42"
    sil = {"self_imitation": 5.0, "self_imitation_filter": True, "self_imitation_capacity": 500}
    assert (
        run_label(run("d", reward="dense", sac=sil))
        == "sac primitives s2 dense self-imitation 5 filter keep 500"
    )
    assert run_label(tmp_path / "missing") == "missing"


def _record_calls(monkeypatch, module, function: str, calls: list) -> None:
    """Replace a benchmark's entry point with one that records its arguments (nothing runs)."""
    monkeypatch.setattr(module, function, lambda *args, **kwargs: calls.append((function, args, kwargs)))


def test_bench_all_runs_the_quick_set_with_each_default_or_the_given_task(monkeypatch):
    from raps.bench import episode, overhead, render, stop_tolerance
    from raps.bench.latency import RobotLatency

    calls = []
    for module in (overhead, render, episode, stop_tolerance):
        _record_calls(monkeypatch, module, "run", calls)
    assert main(["bench", "all"]) == 0
    assert [(c[1], c[2]) for c in calls] == [
        (("metaworld-drawer-close",), {"success_check_every": 50}),
        (("metaworld-drawer-close",), {}),
        (("metaworld-drawer-close",), {"latency": RobotLatency()}),
        (("metaworld-reach",), {}),
    ]
    calls.clear()
    assert main(["bench", "all", "--task", "kitchen-microwave", "--success-check-every", "10"]) == 0
    assert [(c[1], c[2]) for c in calls] == [
        (("kitchen-microwave",), {"success_check_every": 10}),
        (("kitchen-microwave",), {}),
        (("kitchen-microwave",), {"latency": RobotLatency()}),
        (("kitchen-microwave",), {}),
    ]


def test_documented_bench_flags_reach_the_benchmark(monkeypatch):
    from raps.bench import learning, robosuite

    calls = []
    _record_calls(monkeypatch, learning, "run", calls)
    _record_calls(monkeypatch, robosuite, "scripted", calls)
    argv = ["bench", "learning", "--minutes", "15", "--seeds", "3", "--reward", "dense", "--task", "T1,T2"]
    assert main([*argv, "--task-seed", "42", "--train-args=--sac.her --sac.her-goals 2"]) == 0
    assert calls.pop() == (
        "run",
        (),
        {
            "tasks": ("T1", "T2"),
            "seeds": (0, 1, 2),
            "minutes": 15.0,
            "reward": "dense",
            "task_seed": 42,
            "train_args": ("--sac.her", "--sac.her-goals", "2"),
        },
    )
    assert main(["bench", "robosuite-scripted", "--task", "robosuite-door", "--robot", "XArm7"]) == 0
    assert calls.pop() == ("scripted", (("robosuite-door",), ("XArm7",)), {"seeds": 20, "controller": None})
    assert main(["bench", "robosuite-scripted"]) == 0  # every arm on the default tasks
    assert calls.pop() == (
        "scripted",
        (("robosuite-lift", "robosuite-door"), None),
        {"seeds": 20, "controller": None},
    )


def test_a_flag_of_another_benchmark_is_rejected_before_anything_runs(monkeypatch, capsys):
    from raps.bench import render

    calls = []
    _record_calls(monkeypatch, render, "run", calls)
    with pytest.raises(SystemExit) as done:
        main(["bench", "render", "--minutes", "3"])
    assert done.value.code == 2 and "--minutes" in capsys.readouterr().err and not calls


@pytest.mark.parametrize(
    "argv,message",
    [
        (["bench", "learning", "--seeds", "0"], "--seeds must be a positive number, got 0"),
        (["bench", "sweep-overhead", "--steps", "-5"], "--steps must be a positive number, got -5"),
        (["bench", "skills-overhead", "--task", ","], "--task needs at least one task id"),
        (["demo", "--video-size", "0"], "--video-size must be a positive integer, got 0"),
        (["demo", "--train-steps", "-1"], "--train-steps must be >= 0, got -1"),
        (["sweep", str(EXPERIMENTS / "metaworld-six.yaml"), "--max-concurrent", "0"], "--max-concurrent"),
        (["plot"], "raps plot needs at least one run directory"),
    ],
)
def test_bad_values_are_errors_with_status_2(argv, message, capsys):
    assert main(argv) == 2
    assert f"raps: error: {message}" in capsys.readouterr().err


def test_sweep_dry_run_prints_the_trials_and_their_cost(capsys):
    pytest.importorskip("yaml")
    assert main(["sweep", str(EXPERIMENTS / "metaworld-six.yaml"), "--scale", "cpu", "--dry-run"]) == 0
    assert "experiment metaworld-six, scale cpu: 36 trials" in capsys.readouterr().out


def test_contact_sheet_names_each_task_and_its_success(tmp_path):
    import numpy as np

    from raps.demo import SHEET_COLUMNS, _contact_sheet

    gray = np.full((64, 64, 3), 128, np.uint8)
    rows = [
        ("metaworld-drawer-close", True, [gray] * 3),
        ("kitchen-kettle", False, [gray] * (SHEET_COLUMNS + 2)),
    ]
    _contact_sheet(rows, tmp_path / "sheet.png")
    sheet = imageio.imread(tmp_path / "sheet.png")[..., :3].astype(int)
    height, width = sheet.shape[:2]
    line = height // 3  # kitchen-kettle wraps onto a second line
    label_column = sheet[:, : int(width * 2.6 / (2.6 + SHEET_COLUMNS * 1.1)) - 4]
    r, g, b = (label_column[..., i] for i in range(3))
    dark = label_column.max(axis=-1) < 80  # the task name, in black
    green = (g > r + 40) & (g > b + 40)  # "success"
    red = (r > g + 60) & (r > b + 60)  # "failed"
    first, second, wrapped = (slice(k * line, (k + 1) * line) for k in range(3))
    assert dark[first].any() and green[first].any() and not red[first].any()
    assert dark[second].any() and red[second].any() and not green[second].any()
    # The wrapped line of a long episode carries no second label.
    assert not dark[wrapped].any() and not red[wrapped].any()
