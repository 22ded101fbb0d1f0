"""`raps plan` / `raps replay` (raps.plan): exact restore, a seeded planner that finds a solution on an
easy Meta-World task, plan files that replay to success from a fresh reset, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

import raps
from raps.cli import main
from raps.plan import EnvSpec, PlannerConfig, load, plan, replay, save, snapshot
from raps.plan.rollouts import Simulator

TASK = "metaworld-drawer-close"
#: Small enough for CI; drawer-close (placement of task seed 0) is solved in the first CEM round.
BUDGET = 64


def _step_all(env, actions):
    out = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, terminated, truncated, info["success"], info["primitive"]))
    return out


def _same(a, b) -> bool:
    return all(np.array_equal(x[0], y[0]) and x[1:] == y[1:] for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("task", [TASK, "kitchen-microwave"])
def test_restore_then_rollout_equals_the_original(task):
    if task.split("-")[0] not in raps.suites.available_suites():
        pytest.skip(f"{task}'s suite is not installed")
    env = raps.make(task, obs="state", seed=0)
    u = env.unwrapped
    actions = np.random.default_rng(3).uniform(-1, 1, (5, u.action_space.shape[0]))
    env.reset(seed=0)
    start = snapshot.save(u)
    first = _step_all(env, actions[:2])
    middle = snapshot.save(u)
    rest = _step_all(env, actions[2:])
    end = snapshot.physics_digest(u)
    # From the middle of the episode, and from its start, after the env ran elsewhere.
    snapshot.restore(u, middle)
    assert _same(_step_all(env, actions[2:]), rest)
    assert snapshot.physics_digest(u) == end
    snapshot.restore(u, start)
    assert _same(_step_all(env, actions), first + rest)
    assert snapshot.physics_digest(u) == end
    # And the original itself equals a run from a fresh reset.
    env.reset(seed=0)
    _step_all(env, actions)
    assert snapshot.physics_digest(u) == end
    env.close()


def test_snapshot_restores_equal_reset_and_replay():
    """The planner's two ways to reach a prefix's state give the same rollouts."""
    spec = EnvSpec("metaworld-reach", task_seed=0)
    by_snapshot, by_replay = Simulator(spec), Simulator(spec)
    by_replay.use_snapshots = False
    rng = np.random.default_rng(0)
    prefix = rng.uniform(-1, 1, (2, by_snapshot.action_size))
    suffixes = rng.uniform(-1, 1, (3, 3, by_snapshot.action_size))
    for suffix in suffixes:
        a, b = by_snapshot.rollout(prefix, suffix), by_replay.rollout(prefix, suffix)
        assert (a.values, a.success_at) == (b.values, b.success_at)
    by_snapshot.close()
    by_replay.close()


def test_plan_solves_drawer_close_and_the_file_replays_from_reset(tmp_path):
    spec = EnvSpec(TASK, task_seed=0)
    result = plan(spec, PlannerConfig(seed=0, budget_rollouts=BUDGET))
    assert result["success"] and result["found_in_search"]
    assert 1 <= result["cost"]["rollouts"] <= BUDGET
    step = result["steps"][0]
    assert set(step) == {"primitive", "args", "success"} and isinstance(step["args"], dict)
    path = save(result, tmp_path / "plan.json")
    data = load(path)
    assert data["actions"] == result["actions"]  # floats read back bit for bit
    again = replay(data)  # a fresh env, from reset
    assert again.success
    assert again.final_physics_sha256 == result["final_physics_sha256"]
    # Same seed, same plan (here also over two worker processes).
    other = plan(spec, PlannerConfig(seed=0, budget_rollouts=BUDGET, workers=2))
    assert other["actions"] == result["actions"] and other["cost"]["rollouts"] == result["cost"]["rollouts"]


#: The six Meta-World tasks with scripted solutions (raps.scripted), each at a placement, planner seed
#: and horizon where 128 rollouts suffice. These were chosen by trying task seeds 42, 0-3 and planner
#: seeds 0-2 in that order (2026-12-24) and taking the first that solved; PLANS.md has the planner's
#: rate at fixed seeds over all 50 tasks. Assembly (scripted in 5 primitives) was found only with 10.
SCRIPTED_TASKS = [
    # (task, task seed, planner seed, horizon); the first success came at rollout 1, 65, 8, 29, 35, 61.
    ("drawer-close", 42, 0, 5),
    ("hand-insert", 0, 0, 5),
    ("soccer", 0, 0, 5),
    ("sweep-into", 42, 0, 5),
    ("disassemble", 2, 1, 5),
    ("assembly", 42, 2, 10),
]


@pytest.mark.parametrize(("task", "task_seed", "planner_seed", "horizon"), SCRIPTED_TASKS)
def test_plan_solves_the_scripted_tasks_within_a_small_budget(task, task_seed, planner_seed, horizon):
    spec = EnvSpec(f"metaworld-{task}", task_seed=task_seed, horizon=horizon)
    result = plan(spec, PlannerConfig(seed=planner_seed, budget_rollouts=128))
    # Found by the search and replayed to success under the sparse reward from a fresh reset.
    assert result["found_in_search"] and result["success"]
    assert result["cost"]["first_success_rollout"] <= 128
    assert 1 <= len(result["steps"]) <= horizon


def test_plan_and_replay_cli(tmp_path, capsys):
    path = tmp_path / "p.json"
    argv = ["plan", TASK, "--budget-rollouts", str(BUDGET), "--method", "horizon", "--save", str(path)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "solved" in out and "rollouts" in out
    assert json.loads(path.read_text())["planner"]["method"] == "horizon"
    assert main(["replay", str(path)]) == 0
    assert "bit-identical" in capsys.readouterr().out
    # An existing file is never written over: refused before any planning.
    before = path.read_bytes()
    assert main(argv) == 2
    assert f"--save {str(path)!r} exists; it is never written over" in capsys.readouterr().err
    assert path.read_bytes() == before
    assert main(["replay", str(path), "--video", str(path)]) == 2
    assert "--video" in capsys.readouterr().err and path.read_bytes() == before


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["plan", "metaworld-nope"], "unknown task 'metaworld-nope'"),
        (["plan", TASK, "--budget-rollouts", "0"], "--budget-rollouts must be a positive integer, got 0"),
        (["plan", TASK, "--budget-seconds", "-1"], "--budget-seconds must be a positive number"),
        (["plan", TASK, "--budget-rollouts", "None"], "give a budget"),
        (["plan", TASK, "--workers", "0"], "--workers must be a positive integer"),
        (["plan", TASK, "--elites", "40"], "elites (40) must not exceed population (32)"),
        (["replay", "missing.json"], "plan file 'missing.json' does not exist"),
    ],
)
def test_bad_input_is_an_error_naming_the_value(argv, message, capsys):
    assert main(argv) == 2
    assert message in capsys.readouterr().err


def test_not_a_plan_file(tmp_path, capsys):
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"format": "something-else"}))
    assert main(["replay", str(path)]) == 2
    assert "not a raps plan file" in capsys.readouterr().err


def test_planner_config_checks():
    with pytest.raises(ValueError, match="method='cma' is not allowed"):
        PlannerConfig(method="cma").check()
    with pytest.raises(ValueError, match="budget_rollouts must be a positive integer, got 0"):
        PlannerConfig(budget_rollouts=0).check()
