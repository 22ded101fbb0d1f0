import numpy as np
import pytest

import raps
import raps.suites

TASKS = [t for t in raps.list_tasks() if t.startswith("metaworld-")]


def test_fifty_tasks():
    assert len(TASKS) == 50


def test_task_list_is_metaworlds_own():
    # The names are data (no Meta-World import at `import raps`); they must stay Meta-World's MT50.
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS

    assert TASKS == sorted(f"metaworld-{name.removesuffix('-v3')}" for name in ALL_V3_ENVIRONMENTS)


@pytest.mark.parametrize("task", TASKS)
def test_task_resets_and_steps(task):
    env = raps.make(task, obs="state", seed=1)
    obs, _ = env.reset(seed=1)
    assert obs.shape == (39,) and np.all(np.isfinite(obs))
    rng = np.random.default_rng(0)
    for _ in range(2):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, 25).astype(np.float32))
        assert np.all(np.isfinite(obs)) and info["low_level_steps"] > 0 and not info.get("sim_unstable")
    raw = raps.make(task, obs="state", control="raw", seed=1)
    obs, *_ = raw.step(np.zeros(4, np.float32))
    assert obs.shape == (39,)
    # The static facts, read without building a simulation, are the built envs'.
    facts = raps.suites.info(task)
    assert facts.horizon("primitives") == env.unwrapped.horizon
    assert facts.horizon("raw") == raw.unwrapped.horizon
    assert facts.rewards == env.unwrapped.task.rewards
    assert facts.goal_condition == env.unwrapped.task.goal_condition()
