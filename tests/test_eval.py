"""`raps eval`: usage reports, per-setting output files, the best policy kept by SAC/PPO runs."""

import json

import pytest
from tiny_run import TASK, rows, tiny

from raps.cli import main
from raps.train import train

pytestmark = pytest.mark.train_smoke  # every test here trains


def test_eval_reports_usage(tmp_path, capsys):
    run = train(tiny(tmp_path / "e", "sac", "primitives", total=20))
    assert main(["eval", "--run", str(run), "--episodes", "2"]) == 0
    out = json.loads((run / f"eval_{TASK}.json").read_text())
    assert out["episodes"] == 2 and sum(out["usage"].values()) == 10 and 1 <= out["unique_per_episode"] <= 5
    # Another task seed writes its own file, next to the first.
    assert main(["eval", "--run", str(run), "--episodes", "1", "--seed", "3"]) == 0
    assert json.loads((run / f"eval_{TASK}_seed3.json").read_text())["seed"] == 3
    assert json.loads((run / f"eval_{TASK}.json").read_text()) == out


def test_eval_videos_are_named_by_their_setting_and_never_replace_the_run_s(tmp_path, capsys):
    run = train(tiny(tmp_path / "v", "sac", "primitives", total=20))
    (run / "videos").mkdir()
    training_video = run / "videos" / "eval_step_20.mp4"  # where the run's own final video goes
    training_video.write_bytes(before := b"the run's video")
    for _ in range(2):
        assert main(["eval", "--run", str(run), "--episodes", "1", "--seed", "3", "--video"]) == 0
    names = sorted(p.name for p in (run / "videos").glob("*.mp4"))
    assert names == sorted(
        [training_video.name, "raps_eval_step_20_seed3.mp4", "raps_eval_step_20_seed3-2.mp4"]
    )
    assert training_video.read_bytes() == before


SWEEP = "metaworld-sweep-into"


def test_best_policy_is_kept_and_evaluated(tmp_path, capsys):
    # The dense reward makes evaluations differ in return, so "best" is a real choice among them.
    run = train(tiny(tmp_path / "b", "sac", "primitives", total=80, reward="dense", task=SWEEP))
    scored = [r for r in rows(run) if r["eval_success"] != ""]
    assert len({r["eval_return"] for r in scored}) > 1
    best_row = max(scored, key=lambda r: (float(r["eval_success"]), float(r["eval_return"])))
    best = json.loads((run / "best" / "eval.json").read_text())
    assert (best["success"], best["return_mean"]) == (
        float(best_row["eval_success"]),
        float(best_row["eval_return"]),
    )
    assert best["step"] == int(best_row["env_steps"])  # the first evaluation with that score
    assert not (run / "best.tmp").exists() and not (run / "best.old").exists()
    assert main(["eval", "--run", str(run), "--episodes", "1", "--checkpoint", "best"]) == 0
    out = json.loads((run / f"eval_{SWEEP}_best.json").read_text())
    assert out["checkpoint"] == f"best (step {best['step']})"
    # The policy in best/ is the one that scored: evaluating it again (deterministic env) gives that return,
    # which the latest policy does not (its return differs).
    assert out["return_mean"] == pytest.approx(best["return_mean"])
    if float(scored[-1]["eval_return"]) != best["return_mean"]:
        assert main(["eval", "--run", str(run), "--episodes", "1"]) == 0
        latest = json.loads((run / f"eval_{SWEEP}.json").read_text())
        assert latest["return_mean"] != pytest.approx(best["return_mean"])

    # Resume: the interrupted run ends with the same best policy as the uninterrupted one.
    train(tiny(tmp_path / "p", "sac", "primitives", total=40, reward="dense", task=SWEEP))
    part = train(tiny(tmp_path / "p", "sac", "primitives", total=80, reward="dense", task=SWEEP, resume=True))
    resumed = json.loads((part / "best" / "eval.json").read_text())
    assert {k: v for k, v in resumed.items() if k != "wall_time"} == {
        k: v for k, v in best.items() if k != "wall_time"
    }


def test_best_policy_errors(tmp_path, capsys):
    run = train(tiny(tmp_path / "d", "dreamer", "primitives", total=20))
    assert main(["eval", "--run", str(run), "--checkpoint", "best"]) == 2
    assert "kept for SAC and PPO runs" in capsys.readouterr().err
