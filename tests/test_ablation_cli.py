"""Primitive ablations from `raps train` (appendix Figs 14, 15): --dummy and --primitive-set reach the
config, the training and eval envs and `raps eval`; bad values fail before a run directory exists."""

import dataclasses
import json

import pytest
from tiny_run import TASK, tiny

from raps.cli import main
from raps.train import TrainConfig, config_from_json, default_run_dir, derive, make_env, train, validate

# A SAC run over primitives of 10 steps from state: one evaluation, no update, seconds.
TINY_FLAGS = [
    "--task", TASK, "--obs", "state", "--total-steps", "10", "--horizon", "5", "--eval-every", "10",
    "--eval-episodes", "1", "--log-every", "10", "--checkpoint-every", "10", "--no-video", "--no-progress",
    "--device", "cpu", "--sac.learning-starts", "10", "--sac.batch-size", "16", "--sac.buffer-size", "100",
    "--sac.net-arch", "32", "32",
]  # fmt: skip


def _config(run):
    return json.loads((run / "config.json").read_text())["config"]


@pytest.mark.train_smoke
def test_cli_flags_land_in_config_and_envs(tmp_path, capsys):
    run = tmp_path / "six"
    flags = ["--primitive-set", "grasp,lift,move_delta_ee_pose", "--dummy", "6dof", "--run-dir", str(run)]
    assert main(["train", *TINY_FLAGS, *flags]) == 0
    saved = _config(run)
    assert saved["primitive_set"] == ["grasp", "lift", "move_delta_ee_pose"] and saved["dummy"] == "6dof"
    # 3 scores + grasp 1 + lift 1 + the 6-DOF dummy's 6 arguments.
    from raps.agents.sb3.models import algo_class

    model = algo_class("sac").load(run / "checkpoints" / "step_10" / "model.zip", device="cpu")
    assert model.action_space.shape == (11,)
    with open(run / "metrics.csv") as f:
        header = f.readline().strip().split(",")
    assert [c for c in header if c.startswith("usage_")] == [
        "usage_grasp",
        "usage_lift",
        "usage_move_delta_ee_pose",
    ]
    # raps eval rebuilds the env from the saved config.
    assert main(["eval", "--run", str(run), "--episodes", "1"]) == 0
    out = json.loads((run / f"eval_{TASK}.json").read_text())
    assert out["dummy"] == "6dof" and out["primitive_set"] == saved["primitive_set"]
    assert set(out["usage"]) <= {"grasp", "lift", "move_delta_ee_pose"} and sum(out["usage"].values()) == 5


@pytest.mark.train_smoke
def test_no_dummy_removes_it_from_the_set(tmp_path):
    cfg = tiny(
        tmp_path / "none", "sac", "primitives", total=10, primitive_set=("grasp,lift,move_delta_ee_pose",)
    )
    run = train(dataclasses.replace(cfg, dummy="none"))
    loaded = config_from_json(json.loads((run / "config.json").read_text()))
    assert loaded.primitive_set == ("grasp", "lift", "move_delta_ee_pose") and loaded.dummy == "none"
    env = make_env(loaded, derive(loaded), 0)
    assert [p.name for p in env.unwrapped.primitives] == ["grasp", "lift"]
    assert env.action_space.shape == (4,)  # 2 scores + 2 arguments
    env.close()


def test_default_run_dirs_and_labels_name_the_ablation():
    from raps.analysis.plots import _primitives_label

    base = TrainConfig(task=TASK)
    assert default_run_dir(base).name == f"{TASK}-sac-primitives-state-s0"
    ablated = dataclasses.replace(base, dummy="none", primitive_set=("grasp,lift",))
    assert default_run_dir(ablated).name == f"{TASK}-sac-primitives-state-s0-dummy-none-set-grasp+lift"
    assert (
        _primitives_label({"dummy": "none", "primitive_set": ["grasp", "lift"]}) == " no dummy set grasp,lift"
    )
    assert _primitives_label({"dummy": "6dof"}) == " dummy 6dof" and _primitives_label({}) == ""


@pytest.mark.parametrize(
    "flags, message",
    [
        (
            ["--primitive-set", "grasp,fly"],
            r"unknown primitive\(s\) \['fly'\]; primitives: \['grasp', 'release'",
        ),
        (["--primitive-set", "grasp,grasp"], r"names \['grasp'\] more than once"),
        (["--primitive-set", "move_delta_ee_pose", "--dummy", "none"], "empty once dummy='none'"),
        (["--primitive-set", "grasp,lift", "--dummy", "6dof"], "6dof.*leaves out"),
        (["--control", "raw", "--dummy", "none"], "control='raw' has none"),
        (["--control", "raw", "--primitive-set", "grasp"], "control='raw' has none"),
    ],
)
def test_bad_ablations_fail_before_the_run_dir(tmp_path, capsys, flags, message):
    import re

    run = tmp_path / "bad"
    assert main(["train", *TINY_FLAGS, *flags, "--run-dir", str(run)]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not run.exists()


def test_bad_dummy_lists_the_allowed_values(tmp_path, capsys):
    with pytest.raises(SystemExit):  # tyro rejects it while parsing
        main(["train", "--dummy", "7dof", "--run-dir", str(tmp_path / "x")])
    captured = capsys.readouterr()
    assert all(v in captured.out + captured.err for v in ("3dof", "6dof", "none"))
    with pytest.raises(
        ValueError, match=r"dummy='7dof' is not allowed; choose one of \['3dof', '6dof', 'none'\]"
    ):
        validate(TrainConfig(task=TASK, dummy="7dof"))
    with pytest.raises(ValueError, match="sac.demos runs the suite's scripted solutions"):
        validate(TrainConfig(task=TASK, dummy="none", sac=dataclasses.replace(TrainConfig().sac, demos=1)))
    assert not (tmp_path / "x").exists()


def test_suite_limits_are_named():
    pytest.importorskip("robosuite")
    lift = TrainConfig(task="robosuite-lift")
    with pytest.raises(
        ValueError, match=r"\['x_twist'\] not available on robosuite-lift; its primitives: \["
    ):
        validate(dataclasses.replace(lift, primitive_set=("grasp,x_twist",)))
    with pytest.raises(ValueError, match="6dof.*OSC position control does not"):
        validate(dataclasses.replace(lift, dummy="6dof"))


@pytest.mark.train_smoke
def test_old_configs_without_the_fields_still_load(tmp_path):
    run = train(tiny(tmp_path / "old", "sac", "primitives", total=10))
    data = json.loads((run / "config.json").read_text())
    for key in ("dummy", "primitive_set"):
        del data["config"][key]
    (run / "config.json").write_text(json.dumps(data))
    loaded = config_from_json(data)
    assert loaded.dummy == "3dof" and loaded.primitive_set is None
    assert main(["eval", "--run", str(run), "--episodes", "1"]) == 0
    assert json.loads((run / f"eval_{TASK}.json").read_text())["dummy"] == "3dof"


@pytest.mark.train_smoke
def test_old_configs_keep_the_behaviour_they_were_trained_with(tmp_path):
    """Fields whose new default changes a run (temperature lr, raw actor, Dreamer envs) load as the old
    run had them, so resuming it continues the same experiment."""
    run = train(tiny(tmp_path / "old", "sac", "primitives", total=10))
    data = json.loads((run / "config.json").read_text())
    del data["config"]["sac"]["ent_coef_learning_rate"]
    for key in ("raw_actor_dist", "n_envs"):
        del data["config"]["dreamer"][key]
    loaded = config_from_json(data)
    assert loaded.sac.ent_coef_learning_rate == loaded.sac.learning_rate
    assert loaded.dreamer.raw_actor_dist == "tanh_normal" and loaded.dreamer.n_envs == 10
    fresh = config_from_json(json.loads((run / "config.json").read_text()))
    assert fresh.sac.ent_coef_learning_rate == 1e-4 and fresh.dreamer.raw_actor_dist == "trunc_normal"
