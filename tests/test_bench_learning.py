"""`raps bench learning`: every job checked before any runs; both controls with the reward and placement
asked for."""

import json

import pytest
from tiny_run import TASK

# The learning benchmark runs a local Ray sweep: on the Ray tests' pytest-xdist worker, never beside them.
pytestmark = pytest.mark.xdist_group("ray")


@pytest.mark.parametrize(
    "tasks,reward,extra,match",
    [
        (("metaworld-nope",), "sparse", (), "unknown task"),
        ((TASK, "kitchen-microwave"), "dense", (), "is not offered by kitchen-microwave"),
        (("metaworld-sweep-into", TASK), "sparse", ("--sac.her",), "drawer-close has none"),
        ((TASK,), "sparse", ("--sac.no-such-flag", "1"), "bad training arguments"),
        ((TASK,), "sparse", ("--sac.primitive-explore", "0.3"), "over primitives"),
        ((TASK,), "sparse", ("--reward", "dense"), "may not set --reward"),
        ((TASK,), "sparse", ("--run_dir=/tmp/x",), "may not set --run-dir"),
    ],
)
def test_learning_benchmark_checks_every_job_first(tmp_path, tasks, reward, extra, match):
    from raps.bench import learning

    if "kitchen-microwave" in tasks:
        pytest.importorskip("gymnasium_robotics")
    with pytest.raises(ValueError, match=match):
        learning.run(
            tasks=tasks, seeds=(0,), minutes=0.02, out=tmp_path / "out", reward=reward, train_args=extra
        )
    assert not (tmp_path / "out").exists()


@pytest.mark.slow  # ~45 s; a benchmark's own run (`make test-slow`)
@pytest.mark.train_smoke
def test_learning_benchmark_runs_both_controls_with_the_reward_and_placement_asked_for(tmp_path, monkeypatch):
    from raps.bench import learning
    from raps.bench.common import recording

    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    with recording(tmp_path / "bench.md"):
        summary = learning.run(tasks=(TASK,), seeds=(0,), minutes=0.02, out=out, reward="dense", task_seed=3)
    assert set(summary) == {(TASK, "primitives", 0), (TASK, "raw", 0)}
    for control in ("primitives", "raw"):
        (run,) = (out / "learning-dense-t3-cpu" / "runs").glob(f"{TASK}_s0_{control}_*")  # a sweep's trial
        saved = json.loads((run / "config.json").read_text())["config"]
        assert (saved["reward"], saved["control"], saved["seed"], saved["task_seed"]) == (
            "dense",
            control,
            0,
            3,
        )
    report = (tmp_path / "bench.md").read_text()
    assert "raps bench learning --minutes 0.02 --reward dense --task-seed 3" in report
    assert (tmp_path / "plots" / f"learning_{TASK}_dense_t3.png").exists()  # beside the record
    assert not (tmp_path / "docs").exists()
