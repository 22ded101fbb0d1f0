"""Hindsight experience replay: the goal condition matches Meta-World's success, the goal-dict env, and
SAC + HER training end to end with exact resume."""

import csv
import dataclasses
import pickle

import numpy as np
import pytest

import raps
from raps.agents.sb3.her import GoalObservation
from raps.train import TrainConfig, train

HER_TASK = "metaworld-sweep-into"


def rows(run):
    with open(run / "metrics.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("task", ["metaworld-sweep-into", "metaworld-hand-insert"])
def test_goal_condition_is_metaworlds_own_success(task):
    """Along random and scripted episodes, the object-goal test says what Meta-World's success says."""
    from raps.scripted import solutions

    env = raps.make(task, obs="state", seed=1)
    task_ = env.unwrapped.task
    condition = task_.goal_condition()
    verdicts = []
    for episode in range(4):
        state, _ = env.reset()
        if episode == 0:
            actions = solutions()[task](env.unwrapped)
        else:
            actions = (env.action_space.sample() for _ in range(5))
        for _, action in zip(range(5), actions):
            state, _, _, _, _ = env.step(action)
            verdicts.append((bool(condition.success(state[4:7], state[36:39])), task_.success()))
    assert all(mine == theirs for mine, theirs in verdicts)
    assert any(theirs for _, theirs in verdicts) and not all(theirs for _, theirs in verdicts)


def test_goal_observation_splits_the_state_and_relabels_rewards():
    env = GoalObservation(raps.make(HER_TASK, obs="state", seed=2))
    obs, _ = env.reset()
    assert {k: v.shape for k, v in obs.items()} == {
        "observation": (36,),
        "achieved_goal": (3,),
        "desired_goal": (3,),
    }
    assert env.observation_space.contains(obs)
    state = env.unwrapped._observe()
    np.testing.assert_array_equal(obs["achieved_goal"], state[4:7])
    np.testing.assert_array_equal(obs["desired_goal"], state[36:39])
    goal = obs["desired_goal"]
    achieved = np.stack([goal + [0.04, 0.0, 0.0], goal + [0.0, 0.06, 0.0], goal + [0.0, 0.0, 0.3]])
    # sweep-into's target takes the object's height: only the xy distance counts, radius 5 cm.
    np.testing.assert_array_equal(env.compute_reward(achieved, np.stack([goal] * 3), {}), [1.0, 0.0, 1.0])


def test_goal_observation_rewards_the_end_state_as_relabeled_goals_are():
    from raps.scripted import solutions

    env = GoalObservation(raps.make(HER_TASK, obs="state", seed=1))
    obs, _ = env.reset()
    rewards = []
    for action in solutions()[HER_TASK](env.unwrapped):
        obs, reward, _, _, _ = env.step(action)
        assert reward == env.compute_reward(obs["achieved_goal"], obs["desired_goal"], {})
        rewards.append(reward)
    assert rewards[-1] == 1.0 and rewards[0] == 0.0


def test_goal_observation_needs_a_goal_task():
    with pytest.raises(ValueError, match="object-goal distance"):
        GoalObservation(raps.make("metaworld-drawer-close", obs="state", seed=0))


def her_config(run_dir, total, **kw) -> TrainConfig:
    from tiny_run import tiny

    base = tiny(run_dir, "sac", kw.pop("control", "primitives"), total=total, task=HER_TASK, horizon=5, **kw)
    return dataclasses.replace(base, sac=dataclasses.replace(base.sac, her=True))


@pytest.mark.train_smoke
@pytest.mark.parametrize("control", ["primitives", "raw"])
def test_her_trains_and_resumes_exactly(tmp_path, control):
    full = train(her_config(tmp_path / "full", 80, control=control))
    train(her_config(tmp_path / "part", 40, control=control))
    part = train(her_config(tmp_path / "part", 80, control=control, resume=True))
    drop = ("wall_time", "cpu_time", "cpu_share")
    assert [{k: v for k, v in r.items() if k not in drop} for r in rows(full)] == [
        {k: v for k, v in r.items() if k not in drop} for r in rows(part)
    ]
    with open(full / "checkpoints" / "step_80" / "replay_buffer.pkl", "rb") as f:
        buffer = pickle.load(f)
    assert type(buffer).__name__ == "HerReplayBuffer" and set(buffer.observations) == {
        "observation",
        "achieved_goal",
        "desired_goal",
    }
    from stable_baselines3.common.save_util import load_from_zip_file

    _, a, _ = load_from_zip_file(full / "checkpoints" / "step_80" / "model.zip", device="cpu")
    _, b, _ = load_from_zip_file(part / "checkpoints" / "step_80" / "model.zip", device="cpu")
    assert a["policy"].keys() == b["policy"].keys()
    assert all(np.array_equal(a["policy"][k].numpy(), b["policy"][k].numpy()) for k in a["policy"])


@pytest.mark.parametrize(
    "change,match",
    [
        ({"reward": "dense"}, "sparse success rewards of state observations"),
        ({"obs": "pixels"}, "sparse success rewards of state observations"),
        ({"task": "metaworld-drawer-close"}, "drawer-close has none"),
        ({"algo": "ppo"}, "SAC replay buffer"),
        ({"sac_demos": 2}, "do not combine"),
        ({"sac_her_strategy": "past"}, "her_strategy='past' is not allowed"),
        ({"sac_learning_starts": 3}, r"learning_starts \(3\) must be at least the episode length \(5\)"),
    ],
)
def test_bad_her_configs(tmp_path, change, match):
    cfg = her_config(tmp_path / "bad", 20)
    sac_changes = {k.removeprefix("sac_"): v for k, v in change.items() if k.startswith("sac_")}
    cfg = dataclasses.replace(cfg, sac=dataclasses.replace(cfg.sac, **sac_changes))
    cfg = dataclasses.replace(cfg, **{k: v for k, v in change.items() if not k.startswith("sac_")})
    with pytest.raises(ValueError, match=match):
        train(cfg)
    assert not (tmp_path / "bad").exists()
