"""Hindsight experience replay (HER) for SAC over a task whose success is "object near the goal".

SB3's `HerReplayBuffer` relabels stored transitions with goals the object actually reached later in
the same episode and asks the env for the sparse reward of each relabeled goal; `GoalObservation` gives
it the dict observation and the `compute_reward` it needs, both from the task's `GoalCondition`.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class GoalObservation(gym.Wrapper):
    """A state-observation RapsEnv as a goal-conditioned env: observation = the state without the goal,
    achieved_goal = the object's position, desired_goal = the goal's; reward = `compute_reward` of the
    state a step ends in, so that real and relabeled goals are rewarded alike."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        condition = env.unwrapped.task.goal_condition()
        if condition is None:
            raise ValueError(
                "HER needs a task whose success is an object-goal distance (Task.goal_condition); "
                "this task has none"
            )
        if not isinstance(env.observation_space, spaces.Box):
            raise ValueError("HER works on state observations (obs='state')")
        self.condition = condition
        box = env.observation_space
        self._keep = np.ones(box.shape[0], dtype=bool)
        self._keep[condition.desired] = False

        def part(index):
            return spaces.Box(box.low[index], box.high[index], dtype=box.dtype)

        self.observation_space = spaces.Dict(
            {
                "observation": part(self._keep),
                "achieved_goal": part(condition.achieved),
                "desired_goal": part(condition.desired),
            }
        )

    def _split(self, state: np.ndarray) -> dict:
        c = self.condition
        return {
            "observation": state[self._keep],
            "achieved_goal": state[c.achieved].copy(),
            "desired_goal": state[c.desired].copy(),
        }

    def reset(self, **kwargs):
        state, info = self.env.reset(**kwargs)
        return self._split(state), info

    def step(self, action):
        state, _, terminated, truncated, info = self.env.step(action)
        obs = self._split(state)
        # The reward of the state the step ended in, by the same test that rewards relabeled goals (the
        # env's own sparse reward also counts a success passed through during a primitive).
        reward = float(self.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
        return obs, reward, terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """The sparse reward (1 on success) of achieved / desired goal batches, as HER relabels them."""
        return self.condition.success(achieved_goal, desired_goal).astype(np.float32)
