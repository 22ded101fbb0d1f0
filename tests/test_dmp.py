"""control="dmp": NDP-style dynamic movement primitives as the action space, on every suite."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import raps
from raps.controls.dmp import Dmp, DmpLayout
from raps.scripted import start_options
from raps.scripted.skills import run_skill_solution

TASKS = ["metaworld-drawer-close", "kitchen-microwave", "robosuite-lift"]
#: (horizon, low-level steps per decision, raw horizon x raw low-level steps per raw action).
TIMING = {
    "metaworld-drawer-close": (100, 25, 500 * 5),
    "kitchen-microwave": (56, 200, 280 * 40),
    "robosuite-lift": (100, 5, 500 * 1),
}
#: A free-space goal offset from the reset pose (m) within one decision's reach, and the distance
#: (m) the hand may still be from it after two decisions of the arm's servo.
MOVE = {
    "metaworld-drawer-close": ([0.015, -0.015, 0.02], 0.005),
    "kitchen-microwave": ([0.15, 0.15, 0.1], 0.005),
    "robosuite-lift": ([0.01, -0.01, -0.015], 0.01),
}
WEIGHTS = np.array([[0.0, 0.02, 0.04, 0.02, 0.0, -0.01], [0.01] * 6, [0.05, -0.05, 0.05, -0.05, 0.05, -0.05]])
#: Dmp().rollout([0, 0, 0], [0.1, -0.05, 0.02], WEIGHTS, 10), recorded when the DMP was written.
RECORDED = np.array(
    [
        [0.0410468953, -0.0149822189, 0.0116432471],
        [0.0812633636, -0.0294541609, 0.0192915304],
        [0.1022328294, -0.0369098172, 0.0210279196],
        [0.1113711210, -0.0404345725, 0.0210062503],
        [0.1140925440, -0.0422259869, 0.0206429082],
        [0.1133045703, -0.0432958607, 0.0202459410],
        [0.1108218149, -0.0440558483, 0.0198155493],
        [0.1078819936, -0.0446665847, 0.0192248687],
        [0.1052162478, -0.0451910431, 0.0184291717],
        [0.1031233066, -0.0456553148, 0.0175304941],
    ]
)


def _env(task, **kw):
    return raps.make(task, control="dmp", obs="state", **kw)


def _integrate_step_by_step(dmp: Dmp, y0, goal, weights, samples):
    """The DMP's equations integrated one semi-implicit Euler substep at a time (the reference the
    closed-form rollout must equal)."""
    substeps = -(-dmp.min_substeps // samples)
    dt = 1.0 / (samples * substeps)
    c, h = dmp.basis()
    y, z, x = np.array(y0, float), np.zeros(len(y0)), 1.0
    out = []
    for _ in range(samples):
        for _ in range(substeps):
            psi = np.exp(-h * (x - c) ** 2)
            f = dmp.alpha_z * dmp.beta_z * x * (weights @ psi) / psi.sum()
            z = z + dt * (dmp.alpha_z * (dmp.beta_z * (goal - y) - z) + f)
            y = y + dt * z
            x = x - dt * dmp.alpha_x * x
        out.append(y.copy())
    return np.array(out)


def test_zero_weights_give_a_smooth_point_to_point_move_that_ends_at_the_goal():
    start, goal = np.array([0.2, -0.1, 0.3]), np.array([0.5, 0.1, 0.25])
    path = Dmp().rollout(start, goal, np.zeros((3, 6)), 200)
    assert np.linalg.norm(path[-1] - goal) < 2e-4 * np.linalg.norm(goal - start)
    progress = (path - start) / (goal - start)  # per axis: 0 at the start, 1 at the goal
    assert np.allclose(progress, progress[:, :1])  # a straight line
    speed = np.diff(np.r_[[0.0], progress[:, 0]])
    assert np.all(speed > -1e-12) and progress[:, 0].max() <= 1.0 + 1e-9  # monotone, no overshoot
    assert speed[0] < 0.2 * speed.max()  # starts from rest
    peak = int(np.argmax(speed))
    assert np.all(np.diff(speed[: peak + 1]) >= 0) and np.all(np.diff(speed[peak:]) <= 1e-12)  # one bump


def test_known_weights_reproduce_the_recorded_curve():
    dmp = Dmp()
    path = dmp.rollout([0.0, 0.0, 0.0], [0.1, -0.05, 0.02], WEIGHTS, 10)
    assert np.allclose(path, RECORDED, atol=1e-9)
    for samples in (5, 25, 200):  # the closed form is the step-by-step integration, at every sampling
        args = ([0.1, 0.2, 0.3], [-0.1, 0.3, 0.2], WEIGHTS)
        assert np.allclose(
            dmp.rollout(*args, samples), _integrate_step_by_step(dmp, *args, samples), atol=1e-12
        )


def test_weights_are_displacements_in_metres():
    """A constant weight w shifts the attractor by x(t) w: the path bulges by a fraction of w along an
    axis the goal does not move in, and opposite weights bulge the other way."""
    dmp = Dmp()
    up = np.zeros((3, 6))
    up[2] = 0.05
    path = dmp.rollout(np.zeros(3), [0.1, 0.0, 0.0], up, 50)
    assert 0.2 * 0.05 < path[:, 2].max() < 0.05
    assert np.allclose(dmp.rollout(np.zeros(3), [0.1, 0.0, 0.0], -up, 50)[:, 2], -path[:, 2])
    with pytest.raises(ValueError, match="basis"):
        Dmp(n_basis=1)


def test_layout_encodes_physical_units():
    layout = DmpLayout(reach=0.02)
    assert layout.size == 22 and len(layout.names()) == 22
    action = layout.encode([0.01, -0.03, 0.0], WEIGHTS * 0.1, 1.0)
    offset, weights, gripper = layout.decode(action)
    assert np.allclose(offset, [0.01, -0.02, 0.0]) and np.allclose(weights, WEIGHTS * 0.1) and gripper == 1.0
    with pytest.raises(ValueError, match="shape"):
        layout.encode([0, 0, 0], np.zeros((3, 5)))


@pytest.mark.parametrize("task", TASKS)
def test_episode_covers_the_raw_baselines_low_level_steps(task):
    env = _env(task)
    horizon, steps, raw_total = TIMING[task]
    u = env.unwrapped
    assert env.action_space.shape == (22,) and u.horizon == horizon and horizon * steps == raw_total
    _, _, _, _, info = env.step(np.zeros(22, np.float32))
    assert info["primitive"] == "dmp" and info["primitive_index"] == -1
    assert info["low_level_steps"] == steps and info["args"].shape == (22,)
    with pytest.raises(ValueError):
        env.step(np.full(22, np.inf, np.float32))


@pytest.mark.parametrize("task", TASKS)
def test_the_arm_servos_along_the_plan_to_the_goal(task):
    env = _env(task)
    u = env.unwrapped
    skill = u.task.skill
    offset, tolerance = MOVE[task]
    goal = u.arm.ee_pos() + offset
    env.step(skill.layout.encode(offset, None, -1.0))
    plan = skill.last_path
    assert plan.shape == (TIMING[task][1], 3) and np.allclose(plan[-1], goal, atol=1e-4)
    env.step(skill.layout.encode(goal - u.arm.ee_pos(), None, -1.0))
    assert np.linalg.norm(u.arm.ee_pos() - goal) < tolerance


def test_known_weights_shape_the_hand_path():
    """Weights that bulge the plan up lift the hand off the straight line it takes without them."""
    heights = {}
    for bulge in (0.0, 1.0):
        env = _env("kitchen-microwave")
        u = env.unwrapped
        layout, arm = u.task.skill.layout, u.arm
        start = arm.ee_pos().copy()
        weights = np.zeros((3, 6))
        weights[2] = bulge * layout.reach * 0.5
        plan, gripper = u.task.skill.plan(layout.encode([0.2, -0.1, 0.0], weights, -1.0))
        top = start[2]
        for point in plan:  # the decision's servo loop, watched step by step
            arm.start_phase(point, None, gripper, 1)
            arm.step(1)
            top = max(top, arm.ee_pos()[2])
        heights[bulge] = top - start[2]
        if bulge:
            assert heights[bulge] > 0.5 * (plan[:, 2].max() - start[2])
    assert heights[0.0] < 0.01 and heights[1.0] > 0.05, heights


@pytest.mark.parametrize("task", TASKS)
def test_same_actions_bit_identical(task):
    runs = []
    for _ in range(2):
        env = _env(task, seed=5)
        env.reset(seed=5)
        rng = np.random.default_rng(1)
        trace = []
        for _ in range(4):
            obs, reward, _, _, info = env.step(rng.uniform(-1, 1, 22).astype(np.float32))
            trace.append((obs.tobytes(), reward, info["success"], info["args"].tobytes()))
        runs.append(trace)
        env.close()
    assert runs[0] == runs[1]


@pytest.mark.parametrize("task", TASKS)
def test_check_env(task):
    check_env(_env(task), skip_render_check=True)


# Seeds 0-9 in CI, 10-19 with make test-slow: >= 18 of 20 together, as before.
@pytest.mark.parametrize(
    "seeds", [range(10), pytest.param(range(10, 20), marks=pytest.mark.slow)], ids=["0-9", "10-19"]
)
def test_metaworld_drawer_close_scripted_20_placements(seeds):
    wins = 0
    for seed in seeds:
        env = _env("metaworld-drawer-close", seed=seed)
        wins += run_skill_solution(env, "metaworld-drawer-close")[0]
        env.close()
    assert wins >= 9, wins  # >= 90%


# Seeds 0-9 in CI, 10-19 with make test-slow: >= 18 of 20 together, as before.
@pytest.mark.parametrize(
    "seeds", [range(10), pytest.param(range(10, 20), marks=pytest.mark.slow)], ids=["0-9", "10-19"]
)
def test_kitchen_microwave_scripted_20_seeds(seeds):
    env = _env("kitchen-microwave")
    wins = 0
    for seed in seeds:
        env.reset(options=start_options(seed))
        wins += run_skill_solution(env, "kitchen-microwave")[0]
    assert wins >= 9, wins  # >= 90%


def test_a_multi_task_env_counts_a_subtask_complete_at_a_probe_inside_a_dmp_decision():
    pytest.importorskip("gymnasium_robotics")
    env = raps.make("kitchen-multitask-1", control="dmp", obs="state")
    env.reset(seed=0)
    task, probes = env.unwrapped.task, []

    def completed():  # the microwave is open at the decision's second probe only, undone by its end
        probes.append(1)
        return frozenset({"microwave"}) if len(probes) == 2 else frozenset()

    task.completed = completed
    _, reward, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert len(probes) > 2 and reward == 1.0 and info["completed_tasks"] == ["microwave"]
