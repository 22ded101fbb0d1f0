"""Bad training configs fail with a clear message before a run directory exists."""

import dataclasses

import pytest
from tiny_run import TASK, tiny

from raps.cli import main
from raps.train import train


@pytest.mark.parametrize(
    "argv,match",
    [
        (["train", "--task", "metaworld-nope", "--total-steps", "5"], "unknown task"),
        (["train", "--total-steps", "0"], "total_steps must be a positive integer"),
        (["train", "--resume", "--force"], "exclude each other"),
        (["eval", "--run", "/nonexistent"], "not a run directory"),
    ],
)
def test_bad_cli_values(argv, match, capsys):
    assert main(argv) == 2
    assert match in capsys.readouterr().err


def test_bad_choice_rejected_by_parser(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--algo", "dqn"])


def test_joint_velocity_is_kitchen_only(tmp_path):
    with pytest.raises(ValueError, match="joint_velocity"):
        train(tiny(tmp_path / "run", "sac", "joint_velocity"))


@pytest.mark.parametrize(
    "demos,control,task,match",
    [
        (-1, "primitives", TASK, "non-negative integer"),
        (2, "raw", TASK, "control='primitives'"),
        (2, "primitives", "metaworld-reach", "no scripted solution"),
    ],
)
def test_bad_demonstration_settings(tmp_path, demos, control, task, match):
    import dataclasses

    base = tiny(tmp_path / "d", "sac", control, task=task)
    with pytest.raises(ValueError, match=match):
        train(dataclasses.replace(base, sac=dataclasses.replace(base.sac, demos=demos)))


def test_bc_steps_need_demonstrations(tmp_path):
    import dataclasses

    base = tiny(tmp_path / "b", "sac", "primitives")
    for change in ({"bc_steps": 10}, {"demo_start_noise": 0.1}):
        with pytest.raises(ValueError, match="act on demonstrations: set sac.demos > 0"):
            train(dataclasses.replace(base, sac=dataclasses.replace(base.sac, **change)))
    with pytest.raises(ValueError, match="bc_learning_rate must be a positive finite number"):
        train(dataclasses.replace(base, sac=dataclasses.replace(base.sac, demos=1, bc_learning_rate=0.0)))
    with pytest.raises(ValueError, match="is a SAC option"):
        train(dataclasses.replace(base, algo="ppo", sac=dataclasses.replace(base.sac, demos=1)))
    with pytest.raises(ValueError, match="obs='state' only"):
        train(dataclasses.replace(base, obs="pixels", sac=dataclasses.replace(base.sac, demos=1)))


def test_dense_reward_needs_a_shaped_reward(tmp_path, capsys):
    pytest.importorskip("gymnasium_robotics")
    run = tmp_path / "run"
    argv = ["train", "--task", "kitchen-microwave", "--reward", "dense", "--run-dir", str(run)]
    assert main(argv) == 2
    assert (
        "reward='dense' is not offered by kitchen-microwave; it offers ['sparse']" in capsys.readouterr().err
    )
    assert not run.exists()


@pytest.mark.parametrize(
    "explore,algo,control,match",
    [
        (1.5, "sac", "primitives", "probability between 0 and 1"),
        (0.3, "sac", "raw", "SAC over primitives"),
        (0.3, "ppo", "primitives", "SAC over primitives"),
    ],
)
def test_bad_primitive_exploration(tmp_path, explore, algo, control, match):
    import dataclasses

    base = tiny(tmp_path / "d", algo, control)
    with pytest.raises(ValueError, match=match):
        train(dataclasses.replace(base, sac=dataclasses.replace(base.sac, primitive_explore=explore)))
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize(
    "noise,algo,control,match",
    [
        (0.8, "sac", "primitives", "between 0 and 0.5"),
        (0.2, "dreamer", "primitives", "SAC and PPO"),
    ],
)
def test_bad_exploring_starts(tmp_path, noise, algo, control, match):
    import dataclasses

    with pytest.raises(ValueError, match=match):
        train(dataclasses.replace(tiny(tmp_path / "d", algo, control), start_noise=noise))
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize(
    "noise,fraction,match",
    [(0.2, 0.0, r"share in \(0, 1\]"), (0.2, 1.5, "share"), (0.0, 0.5, "set start_noise")],
)
def test_bad_start_fraction(tmp_path, noise, fraction, match):
    import dataclasses

    cfg = dataclasses.replace(
        tiny(tmp_path / "d", "sac", "primitives"), start_noise=noise, start_fraction=fraction
    )
    with pytest.raises(ValueError, match=match):
        train(cfg)
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize(
    "feature, change, expected",
    [
        (
            "sac.her",
            {"algo": "ppo", "sac": {"her": True}},
            "sac.her is a SAC replay buffer that relabels sparse success rewards of state observations: it "
            "supports algo='sac', obs='state' and reward='sparse' only; got algo='ppo'",
        ),
        (
            "sac.demos",
            {"obs": "pixels", "control": "raw", "sac": {"demos": 1}},
            "it supports algo='sac', control='primitives' and obs='state' only; "
            "got control='raw', obs='pixels'",
        ),
        (
            "start_noise",
            {"algo": "dreamer", "start_noise": 0.1},
            "it supports algo in ['sac', 'ppo'] and control in ['primitives', 'raw', 'vices', 'dmp', "
            "'spirl', 'parrot'] only; got algo='dreamer'",
        ),
    ],
)
def test_support_messages_come_from_the_table(feature, change, expected):
    """One table says what each feature supports; the message names the feature, why, every limit and
    what the config has instead."""
    import dataclasses

    from raps.agents.sb3.options import SUPPORT
    from raps.train import TrainConfig, validate

    sac = dataclasses.replace(TrainConfig().sac, **change.pop("sac", {}))
    with pytest.raises(ValueError) as error:
        validate(TrainConfig(task=TASK, sac=sac, **change))
    assert str(error.value).startswith(f"{feature} {SUPPORT[feature].purpose}:")
    assert str(error.value).endswith(expected)


def test_the_support_table_decides(monkeypatch):
    import dataclasses

    from raps.agents.sb3.options import SUPPORT, Support
    from raps.train import TrainConfig, validate

    cfg = TrainConfig(
        task=TASK, algo="ppo", sac=dataclasses.replace(TrainConfig().sac, primitive_explore=0.3)
    )
    with pytest.raises(ValueError, match="sac.primitive_explore applies to SAC over primitives"):
        validate(cfg)
    monkeypatch.setitem(SUPPORT, "sac.primitive_explore", Support("reads the table", algo=("sac", "ppo")))
    validate(cfg)  # the table allows it now: no other check says otherwise


def test_evaluation_offsets_are_refused_under_joint_velocity_control():
    pytest.importorskip("gymnasium_robotics")
    from raps.train import TrainConfig, validate

    cfg = TrainConfig(task="kitchen-microwave", control="joint_velocity", obs="state", eval_starts="offsets")
    with pytest.raises(ValueError, match="eval_starts='offsets' moves the hand through the mocap weld"):
        validate(cfg)
    validate(dataclasses.replace(cfg, eval_starts="reset"))
