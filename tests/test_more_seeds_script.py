"""scripts/more_seeds.py: the stage-2 experiment file of a many-task sweep, from the committed
metaworld-50 archive (seed 0 of 5 tasks finished there; button-press is the one with progress)."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

pytest.importorskip("yaml")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import more_seeds  # noqa: E402

from raps.sweep.experiment import load  # noqa: E402
from raps.sweep.results import load_records, trial_metrics  # noqa: E402

ARCHIVE = ROOT / "docs/results/metaworld-50/sweep"
STAGE_ONE = ROOT / "experiments/metaworld-50.yaml"


def test_stage_two_adds_the_seeds_on_the_tasks_with_progress_only(tmp_path, capsys):
    _, records = load_records(ARCHIVE)
    done = [r for r in records if r.status == "done"]
    with_progress = sorted({r.params["task"] for r in done if trial_metrics(r).get("progress", 0) > 0})
    assert with_progress  # the archive has a task with progress (button-press)
    out = tmp_path / "stage2.yaml"
    argv = [str(ARCHIVE), str(STAGE_ONE), "--out", str(out), "--seeds", "1", "2", "--partial"]
    assert more_seeds.main(argv) == 0
    one, two = load(STAGE_ONE, "cpu"), load(out, "cpu")
    assert two.name == "metaworld-50-seeds"
    # Stage 1's trials unchanged (so --reuse takes them), then exactly the new seeds on those tasks.
    assert [t.id for t in two.trials()[: len(one.trials())]] == [t.id for t in one.trials()]
    added = two.trials()[len(one.trials()) :]
    assert sorted({t.params["task"] for t in added}) == with_progress
    assert len(added) == len(with_progress) * 2 * 2 and {t.params["seed"] for t in added} == {1, 2}
    assert all(t.overrides["max_cpu_minutes"] == 10 for t in added)  # the scale's settings hold
    assert "new trials" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="exists; pass --force"):
        more_seeds.main(argv)


def test_stage_two_refuses_an_unfinished_stage_one_and_old_seeds(tmp_path):
    # An archive with the first trial unfinished (its done marker gone) stands for a running stage 1.
    archive = tmp_path / "sweep"
    shutil.copytree(ARCHIVE, archive)
    first = sorted((archive / "trials").iterdir())[0]
    (first / "done.json").unlink()
    task = load_records(archive)[1][0].params["task"]
    out = tmp_path / "stage2.yaml"
    with pytest.raises(SystemExit, match=f"stage 1 is not finished: no finished run of {task} "):
        more_seeds.main([str(archive), str(STAGE_ONE), "--out", str(out)])
    with pytest.raises(SystemExit, match=r"--seeds \[0\] are stage 1's own seeds"):
        more_seeds.main([str(archive), str(STAGE_ONE), "--out", str(out), "--partial", "--seeds", "0", "1"])
    assert not out.exists()
