"""The paper's six Meta-World tasks, solved by scripted primitive sequences over 20 seeds each."""

import pytest

import raps
from raps.scripted import run_solution
from raps.scripted.metaworld import SOLUTIONS

SEEDS = range(20)
REQUIRED = {task: 0.9 for task in SOLUTIONS}


@pytest.mark.parametrize("task", sorted(SOLUTIONS))
def test_scripted_solution_success_rate(task):
    wins = 0
    for seed in SEEDS:
        env = raps.make(task, obs="state", seed=seed)
        success, used, _ = run_solution(env, task)
        assert used <= 5
        wins += success
    assert wins / len(SEEDS) >= REQUIRED[task], f"{task}: {wins}/{len(SEEDS)}"
