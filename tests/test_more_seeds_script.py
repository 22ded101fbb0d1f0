"""scripts/more_seeds.py: the stage-2 experiment file of a many-task sweep, from a finished stage 1 (a
hand-written sweep directory of a small experiment: progress on one task only)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import more_seeds  # noqa: E402
from handmade_sweep import write_sweep  # noqa: E402

from raps.sweep.experiment import load  # noqa: E402

STAGE_ONE = """\
name: unit-tasks
base: {algo: sac, obs: state, sac.batch_size: 16}
grid:
  task: [metaworld-drawer-close, metaworld-reach, metaworld-push]
  control: [primitives, raw]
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
"""
#: Where a run made progress (an evaluation after the first update succeeded).
PROGRESS = {("metaworld-reach", "raw"), ("metaworld-push", "primitives"), ("metaworld-push", "raw")}


def _stage_one(tmp_path: Path, unfinished: tuple = ()) -> tuple[Path, Path]:
    """The experiment file and a sweep directory of it with every trial done (but `unfinished` ones)."""
    path = tmp_path / "unit-tasks.yaml"
    path.write_text(STAGE_ONE)
    exp = load(path, "cpu")
    directory = tmp_path / "sweeps" / "unit-tasks-cpu"
    success = {(task, control): 1.0 for task, control in PROGRESS}
    write_sweep(directory, exp, lambda p: success.get((p["task"], p["control"]), 0.0), unfinished)
    return path, directory


def test_stage_two_adds_the_seeds_on_the_tasks_with_progress_only(tmp_path, capsys):
    path, sweep = _stage_one(tmp_path)
    out = tmp_path / "stage2.yaml"
    argv = [str(sweep), str(path), "--out", str(out), "--seeds", "1", "2"]
    assert more_seeds.main(argv) == 0
    one, two = load(path, "cpu"), load(out, "cpu")
    assert two.name == "unit-tasks-seeds"
    # Stage 1's trials unchanged (so --reuse takes them), then exactly the new seeds on those tasks.
    assert [t.id for t in two.trials()[: len(one.trials())]] == [t.id for t in one.trials()]
    added = two.trials()[len(one.trials()) :]
    assert [(t.params["task"], t.params["control"], t.params["seed"]) for t in added] == [
        (task, control, seed)
        for task in ("metaworld-reach", "metaworld-push")
        for control in ("primitives", "raw")
        for seed in (1, 2)
    ]
    assert all(
        t.overrides["total_steps"] == {"primitives": 20, "raw": 40}[t.params["control"]] for t in added
    )
    assert "2 tasks x 2 new seeds: 8 new trials" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="exists; pass --force"):
        more_seeds.main(argv)
    # A stage-2 file is not a stage-1 file: a third stage from it is refused, and nothing is written.
    again = tmp_path / "stage3.yaml"
    with pytest.raises(SystemExit, match="already has extra_grids"):
        more_seeds.main([str(sweep), str(out), "--out", str(again), "--seeds", "3"])
    assert not again.exists()


def test_stage_two_refuses_an_unfinished_stage_one_old_seeds_and_another_experiments_sweep(tmp_path):
    path, sweep = _stage_one(tmp_path, unfinished=(("metaworld-reach", "primitives"),))
    out = tmp_path / "stage2.yaml"
    with pytest.raises(
        SystemExit, match=r"stage 1 is not finished: no finished run of metaworld-reach \(prim"
    ):
        more_seeds.main([str(sweep), str(path), "--out", str(out)])
    # --partial chooses from the runs so far (reach has progress in its finished raw run).
    assert more_seeds.main([str(sweep), str(path), "--out", str(out), "--partial"]) == 0
    out.unlink()
    for extra, match in (
        (["--seeds", "0", "1"], r"--seeds \[0\] are stage 1's own seeds"),
        (["--seeds", "1", "1"], r"--seeds repeats a seed"),
    ):
        with pytest.raises(SystemExit, match=match):
            more_seeds.main([str(sweep), str(path), "--out", str(out), "--partial", *extra])
    changed = tmp_path / "changed.yaml"
    changed.write_text(STAGE_ONE.replace("total_steps: 40", "total_steps: 41"))
    with pytest.raises(SystemExit, match="its trials are not this file's"):
        more_seeds.main([str(sweep), str(changed), "--out", str(out), "--partial"])
    other = ROOT / "docs/results/metaworld-six/sweep"
    with pytest.raises(
        SystemExit, match="is a sweep of 'metaworld-six' at the 'cpu' scale, not of 'unit-tasks'"
    ):
        more_seeds.main([str(other), str(path), "--out", str(out), "--partial"])
    assert not out.exists()
