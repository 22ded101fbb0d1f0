"""The evaluation policy's primitive usage (appendix Figs 12, 13): logged at every evaluation by SAC, PPO
and Dreamer into metrics.csv and TensorBoard, drawn by `raps plot --usage`."""

import csv

import numpy as np
import pytest
from tiny_run import rows, tiny

from raps.cli import main
from raps.train import train

HORIZON = 5
EVAL_EPISODES = 2


def usage_run(tmp_path, algo, name="run", seed=0, total=40):
    import dataclasses

    cfg = tiny(tmp_path / name, algo, "primitives", total=total)
    return train(dataclasses.replace(cfg, seed=seed, eval_episodes=EVAL_EPISODES))


def tensorboard_tags(run) -> set[str]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags = set()
    for events in (run / "tb").rglob("events.out.tfevents.*"):
        acc = EventAccumulator(str(events))
        acc.Reload()
        tags |= set(acc.Tags()["scalars"])
    return tags


@pytest.mark.train_smoke
@pytest.mark.parametrize("algo", ["sac", "ppo", "dreamer"])
def test_eval_usage_is_logged_at_every_evaluation(tmp_path, algo):
    run = usage_run(tmp_path, algo)
    metrics = rows(run)
    names = [k.removeprefix("usage_") for k in metrics[0] if k.startswith("usage_")]
    assert len(names) == 10 and all(f"eval_usage_{n}" in metrics[0] for n in names)
    evaluated = [r for r in metrics if r["eval_success"] != ""]
    assert evaluated
    for row in metrics:
        calls = [row[f"eval_usage_{n}"] for n in names]
        if row["eval_success"] == "":  # rows without an evaluation leave the columns empty
            assert row["eval_unique_primitives"] == "" and set(calls) == {""}
            continue
        # Fixed-length eval episodes: every decision of every episode calls one primitive.
        assert sum(int(c) for c in calls) == EVAL_EPISODES * HORIZON
        assert 1.0 <= float(row["eval_unique_primitives"]) <= HORIZON
    # The training usage stays cumulative (it sums to the env steps), apart from the eval counts.
    last = metrics[-1]
    assert sum(int(last[f"usage_{n}"]) for n in names) == int(last["env_steps"])
    tags = tensorboard_tags(run)
    assert "eval_usage/unique_primitives" in tags and {f"eval_usage/{n}" for n in names} <= tags
    # Every trainer's rows go through the one run recorder: the same chart scalars, steps/s included.
    assert {"charts/steps_per_second", "charts/low_level_steps", "charts/eval_success"} <= tags


@pytest.mark.train_smoke
def test_plot_usage_writes_both_figures(tmp_path, capsys):
    runs = [usage_run(tmp_path, "sac", f"s{seed}", seed=seed) for seed in (0, 1)]
    out = tmp_path / "plots" / "curves.png"
    assert main(["plot", *map(str, runs), "--usage", "--out", str(out)]) == 0
    usage, unique = out.parent / "curves_eval_usage.png", out.parent / "curves_eval_unique_primitives.png"
    assert usage.stat().st_size > 0 and unique.stat().st_size > 0
    printed = capsys.readouterr().out
    assert f"wrote {usage}" in printed and f"wrote {unique}" in printed
    # --usage alone draws no success curves; with --metric it draws those too, named the same way.
    assert not (out.parent / "curves_eval_success.png").exists()
    assert main(["plot", str(runs[0]), "--usage", "--metric", "eval_success", "--out", str(out)]) == 0
    assert (out.parent / "curves_eval_success.png").exists()


def _write_metrics(run, steps, calls, unique):
    run.mkdir()
    names = list(calls)
    with open(run / "metrics.csv", "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["env_steps", "eval_unique_primitives"] + [f"eval_usage_{n}" for n in names])
        writer.writerow([0, "", *[""] * len(names)])  # a row without an evaluation
        for i, step in enumerate(steps):
            writer.writerow([step, unique[i], *[calls[n][i] for n in names]])
    return run


def test_usage_curves_average_runs_on_common_steps(tmp_path):
    from raps.analysis.plots import usage_curves

    a = _write_metrics(tmp_path / "a", [10, 20, 30], {"grasp": [4, 6, 8], "lift": [6, 4, 2]}, [2, 2, 1])
    # Evaluates at other steps, stops earlier, and has no lift in its set.
    b = _write_metrics(tmp_path / "b", [15, 25], {"grasp": [2, 4], "push": [8, 6]}, [3, 3])
    grid, calls, unique = usage_curves([a, b])
    assert list(grid) == [10, 15, 20, 25, 30] and list(calls) == ["grasp", "lift", "push"]
    np.testing.assert_allclose(calls["grasp"][0], [4, 5, 6, 7, 8])  # run a, interpolated at 15 and 25
    np.testing.assert_allclose(calls["grasp"][1], [np.nan, 2, 3, 4, np.nan])  # NaN outside b's range
    assert np.isnan(calls["lift"][1]).all() and np.isnan(calls["push"][0]).all()
    np.testing.assert_allclose(unique, [[2, 2, 2, 1.5, 1], [np.nan, 3, 3, 3, np.nan]])


def test_plot_usage_rejects_runs_without_eval_usage(tmp_path, capsys):
    old = tmp_path / "old"
    old.mkdir()
    (old / "metrics.csv").write_text("env_steps,eval_success,usage_grasp\n10,0.0,5\n")
    assert main(["plot", str(old), "--usage", "--out", str(tmp_path / "p.png")]) == 2
    assert "no evaluation usage" in capsys.readouterr().err
