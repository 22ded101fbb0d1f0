"""scripts/demos_arm.py: the demonstrations arm's experiment file of a many-task sweep, from its sweep (a
hand-written sweep directory of a small experiment at the committed plans' placement)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import demos_arm  # noqa: E402
from handmade_sweep import write_sweep  # noqa: E402

from raps.sweep import fields  # noqa: E402
from raps.sweep.archive import reusable_trials  # noqa: E402
from raps.sweep.experiment import load  # noqa: E402

PLANS = ROOT / "docs" / "results" / "metaworld-50" / "plans"
# basketball: its committed plan at this placement takes 9 decisions, more than the horizon (5).
EXPERIMENT = """\
name: unit-demos
base: {algo: sac, obs: state, reward: sparse, task_seed: 42, sac.batch_size: 16}
grid:
  task: [metaworld-drawer-close, metaworld-reach, metaworld-basketball]
  control: [primitives, raw]
claims:
  - claim: Primitives make progress on more tasks
    metric: progress
    left: {control: primitives}
    op: ">"
    right: {control: raw}
    across: task
scales:
  cpu:
    base: {eval_count: 2}
    grid:
      seed: [0]
    when:
      - if: {control: primitives}
        set: {total_steps: 20}
      - if: {control: raw}
        set: {total_steps: 40}
  full:
    base: {algo: dreamer, obs: pixels, total_steps: 100}
    grid:
      seed: [0, 1]
"""
#: The runs whose late evaluations all succeeded (solved).
SOLVED = {("metaworld-drawer-close", "primitives"), ("metaworld-reach", "raw")}


def _sweep(tmp_path: Path, unfinished: tuple = ()) -> tuple[Path, Path]:
    """The experiment file and a sweep directory of it, every trial done but `unfinished` ones."""
    path = tmp_path / "unit-demos.yaml"
    path.write_text(EXPERIMENT)
    exp = load(path, "cpu")
    directory = tmp_path / "sweeps" / "unit-demos-cpu"
    success = {(task, control): 1.0 for task, control in SOLVED}
    write_sweep(directory, exp, lambda p: success.get((p["task"], p["control"]), 0.0), unfinished)
    return path, directory


def _argv(sweep: Path, path: Path, out: Path, *more: str) -> list[str]:
    return [str(sweep), str(path), "--plans", str(PLANS), "--out", str(out), *more]


def test_the_arm_runs_where_a_plan_exists_and_plain_rl_did_not_solve(tmp_path, capsys):
    path, sweep = _sweep(tmp_path)
    out = tmp_path / "demos.yaml"
    assert demos_arm.main(_argv(sweep, path, out)) == 0
    printed = capsys.readouterr().out
    assert "left out metaworld-drawer-close: plain RL solved it (1 of 1 runs)" in printed
    assert "left out metaworld-basketball: sac.demo_plans: no successful plan in" in printed
    assert "its plans there take [9] decisions, more than the horizon 5" in printed
    source, written = load(path, "cpu"), load(out, "cpu")
    assert written.name == "unit-demos-demos"
    rl = [t for t in written.trials() if t.params["variant"] == "rl"]
    demos = [t for t in written.trials() if t.params["variant"] == "plan-demos"]
    # The source's trials unchanged in what they train (so --reuse takes them), then the one new trial.
    assert [fields.build_config(t.overrides) for t in rl] == [
        fields.build_config(t.overrides) for t in source.trials()
    ]
    assert [(t.params["task"], t.params["control"], t.params["seed"]) for t in demos] == [
        ("metaworld-reach", "primitives", 0)
    ]
    (demo,) = demos
    assert demo.overrides["sac.demos"] == 20 and demo.overrides["sac.bc_steps"] == 2000
    assert demo.overrides["sac.self_imitation"] == 5.0 and demo.overrides["total_steps"] == 20
    assert Path(demo.overrides["sac.demo_plans"]) == PLANS
    found = reusable_trials(written.trials(), [sweep])
    assert sorted(found) == sorted(t.id for t in rl)
    # Every claim now picks plain RL, and one claim at the scale is about the arm's tasks (against 0).
    claims = written.claims
    assert all(c["left"]["variant"] == "rl" and c["right"]["variant"] == "rl" for c in claims[:-1])
    assert claims[-1]["left"] == {"control": "primitives", "variant": "plan-demos"}
    assert claims[-1]["right"] == 0 and claims[-1]["metric"] == "solved" and claims[-1]["across"] == "task"
    assert out.read_text().startswith("# Written by scripts/demos_arm.py from")
    # The other scale still loads: the same trials as the source's there, no arm.
    full = load(out, "full")
    assert [t.params["variant"] for t in full.trials()] == ["rl"] * len(load(path, "full").trials())
    assert [c["left"]["variant"] for c in full.claims] == ["rl"]


def test_the_script_refuses_what_it_cannot_do(tmp_path):
    path, sweep = _sweep(tmp_path, unfinished=(("metaworld-reach", "primitives"),))
    out = tmp_path / "demos.yaml"
    with pytest.raises(SystemExit, match="no finished run over primitives of metaworld-reach"):
        demos_arm.main(_argv(sweep, path, out))
    # --partial: reach has no finished run, so nothing is left to add.
    assert demos_arm.main(_argv(sweep, path, out, "--partial")) == 1 and not out.exists()
    # A later seed still to run: a task with one finished run is not chosen on it without --partial.
    (tmp_path / "seeds").mkdir()
    path, sweep = _sweep(tmp_path / "seeds")
    path.write_text(EXPERIMENT.replace("      seed: [0]", "      seed: [0, 1]"))
    exp = load(path, "cpu")
    data = json.loads((sweep / "sweep.json").read_text())
    data["fingerprint"] = exp.fingerprint()
    for t in exp.trials():
        data["trials"].setdefault(t.id, {"params": t.params, "argv": t.argv})
    (sweep / "sweep.json").write_text(json.dumps(data))
    with pytest.raises(SystemExit, match="primitive trials still to finish"):
        demos_arm.main(_argv(sweep, path, out))
    assert demos_arm.main(_argv(sweep, path, out, "--partial")) == 0
    assert [t.params["task"] for t in load(out, "cpu").trials() if t.params["variant"] == "plan-demos"] == [
        "metaworld-reach"
    ]
    out.unlink()
    (tmp_path / "done").mkdir()
    path, sweep = _sweep(tmp_path / "done")
    with pytest.raises(SystemExit, match="--seeds must be distinct seeds of the grid's own"):
        demos_arm.main(_argv(sweep, path, out, "--seeds", "3"))
    out.write_text("mine\n")
    with pytest.raises(SystemExit, match="exists; pass --force"):
        demos_arm.main(_argv(sweep, path, out))
    assert out.read_text() == "mine\n"
    assert demos_arm.main(_argv(sweep, path, out, "--force")) == 0
    # Its own output has variants already: not a source (under the source's name, to pass the name check).
    again = tmp_path / "again.yaml"
    again.write_text(out.read_text().replace("name: unit-demos-demos", "name: unit-demos"))
    with pytest.raises(SystemExit, match="already has variants"):
        demos_arm.main(_argv(sweep, again, tmp_path / "again-out.yaml"))
    with pytest.raises(SystemExit, match="not a directory of plan files"):
        demos_arm.main(
            [str(sweep), str(path), "--plans", str(tmp_path / "none"), "--out", str(tmp_path / "x")]
        )
