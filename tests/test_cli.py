"""The command line: demo end to end (scripted part), plot, tasks, argument errors."""

import csv

import imageio.v2 as imageio

from raps.cli import main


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
