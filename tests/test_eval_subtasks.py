"""Evaluation of a multi-task env says which subtasks the policy collects (`completed_tasks`)."""

import itertools

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

import raps
from raps.agents.common import summarize
from raps.agents.dreamer.trainer import run_episode
from raps.agents.sb3.trainer import evaluate
from raps.scripted.kitchen import SOLUTIONS


def test_summarize_shares_each_completed_subtask_over_episodes():
    episodes = [(2.0, False, ["grasp"]), (1.0, False, ["lift"])]
    stats = summarize(episodes, [["kettle", "microwave"], ["microwave"]])
    assert stats["completed_tasks"] == {"microwave": 1.0, "kettle": 0.5}
    assert list(stats["completed_tasks"]) == ["microwave", "kettle"]  # most often first
    assert "completed_tasks" not in summarize(episodes)  # single task: no such key


class ScriptedPolicy:
    """A `model.predict` that plays the task's scripted primitive solution, one episode, then holds the
    hand where it is (a zero move) until the horizon."""

    def __init__(self, venv, task: str):
        env = venv.envs[0].unwrapped
        hold = env.encode_action("move_delta_ee_pose", 0.0, 0.0, 0.0)
        self.actions = itertools.chain(SOLUTIONS[task](env), itertools.repeat(hold))

    def predict(self, obs, deterministic=True):
        return next(self.actions)[None], None


def test_sb3_evaluation_reports_the_subtasks_a_policy_completes():
    task = "kitchen-multitask-1"
    venv = DummyVecEnv([lambda: raps.make(task, obs="state")])
    stats = evaluate(ScriptedPolicy(venv, task), venv, episodes=1)
    # The scripted solution collects all four subtasks of multi-task 1 from the default start.
    assert stats["return_mean"] == 4.0
    subtasks = ("kettle", "light-switch", "microwave", "top-left-burner")
    assert stats["completed_tasks"] == {s: 1.0 for s in subtasks}

    single = DummyVecEnv([lambda: raps.make("kitchen-microwave", obs="state")])
    assert "completed_tasks" not in evaluate(ScriptedPolicy(single, "kitchen-microwave"), single, episodes=1)


def test_dreamer_episode_keeps_the_last_completed_subtasks():
    env = raps.make("kitchen-multitask-2", obs="state")
    _, stats = run_episode(env, None, np.random.default_rng(0), explore=False)
    # +1 reward per newly completed subtask, so the episode's return counts the subtasks it lists.
    assert isinstance(stats["completed_tasks"], list) and len(stats["completed_tasks"]) == stats["return"]
