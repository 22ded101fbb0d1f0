"""The skill-baseline controls (vices, dmp) through raps train: plain Box action spaces for SAC, PPO and
Dreamer (its raw-action actor), tiny budgets."""

import csv

import pytest

from raps.agents.dreamer.config import DreamerConfig
from raps.agents.sb3.config import PPOConfig, SACConfig
from raps.train import TrainConfig, derive, train, validate


def _tiny(run_dir, algo, control):
    return TrainConfig(
        task="metaworld-drawer-close",
        algo=algo,
        control=control,
        obs="state",
        total_steps=40,
        run_dir=run_dir,
        device="cpu",
        horizon=10,
        log_every=10,
        eval_every=20,
        eval_episodes=1,
        checkpoint_every=20,
        progress=False,
        video=False,
        sac=SACConfig(learning_starts=10, batch_size=16, buffer_size=1000, net_arch=(32, 32)),
        ppo=PPOConfig(n_envs=2, n_steps=10, n_minibatches=2, n_epochs=1, net_arch=(32, 32)),
        dreamer=DreamerConfig(
            model_hidden=32, deter=16, stoch=8, rssm_hidden=16, batch_size=4, prefill=10, n_envs=2
        ),
    )


# Dreamer over either control is its raw-action actor on a Box; one of them keeps the test short.
@pytest.mark.train_smoke
@pytest.mark.parametrize(
    "algo, control", [("sac", "vices"), ("ppo", "vices"), ("sac", "dmp"), ("ppo", "dmp"), ("dreamer", "dmp")]
)
def test_train_over_skill_controls(tmp_path, algo, control):
    run = train(_tiny(tmp_path / "run", algo, control))
    with open(run / "metrics.csv") as f:
        last = list(csv.DictReader(f))[-1]
    assert int(last["env_steps"]) >= 40
    steps_per_action = {"vices": 5, "dmp": 25}[control]
    assert int(last["low_level_steps"]) == int(last["env_steps"]) * steps_per_action


@pytest.mark.parametrize("control", ["vices", "dmp"])
def test_derived_defaults(control):
    cfg = TrainConfig(task="kitchen-microwave", control=control)
    validate(cfg)
    derived = derive(cfg)
    # VICES keeps the raw horizon; DMP decisions span 5 raw steps (280 / 5); both discount like raw.
    assert derived.horizon == {"vices": 280, "dmp": 56}[control] and derived.gamma == 0.99


def test_raps_tasks_lists_each_suites_controls(capsys):
    from raps.cli import main

    assert main(["tasks", "--controls", "--suite", "kitchen"]) == 0
    kitchen = "kitchen: primitives, raw, joint_velocity, vices, dmp, spirl, parrot"
    assert capsys.readouterr().out.strip() == kitchen
    assert main(["tasks", "--controls", "--suite", "metaworld"]) == 0
    assert capsys.readouterr().out.strip() == "metaworld: primitives, raw, vices, dmp, spirl, parrot"
