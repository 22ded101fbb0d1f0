"""Kitchen suite: the real Franka Kitchen scene with a mocap weld, primitives and raw control."""

import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import raps
from raps.arms.rotations import quat_angle

TASKS = [t for t in raps.list_tasks() if t.startswith("kitchen-")]


def test_nine_kitchen_tasks_and_layout():
    assert len(TASKS) == 9 and "kitchen-multitask-1" in TASKS and "kitchen-top-left-burner" in TASKS
    env = raps.make("kitchen-microwave", obs="state")
    assert env.action_space.shape == (29,)
    assert raps.make("kitchen-microwave", obs="state", control="raw").action_space.shape == (7,)
    assert raps.make("kitchen-microwave", obs="state", control="raw").unwrapped.horizon == 280
    assert raps.make("kitchen-multitask-2", obs="state").unwrapped.horizon == 15


@pytest.mark.parametrize("control", ["primitives", "raw"])
def test_check_env(control):
    check_env(raps.make("kitchen-slide-cabinet", control=control, obs="state"), skip_render_check=True)


def test_pixels_from_the_papers_camera():
    o, _ = raps.make("kitchen-kettle", obs="pixels").reset(seed=0)
    assert o.shape == (64, 64, 3) and o.dtype == np.uint8 and o.std() > 10


def test_weld_holds_the_hand_for_1000_steps():
    env = raps.make("kitchen-microwave", obs="state")
    u = env.unwrapped
    m, d = u.task.model, u.task.data
    hand = m.body("panda0_link7").id
    start = d.xpos[hand].copy()
    for _ in range(1000):
        mujoco.mj_step(m, d)
    assert np.linalg.norm(d.xpos[hand] - start) < 0.001  # the issue asks for 1 cm; the weld does far better


@pytest.mark.parametrize("name", ["x_twist", "y_twist"])
@pytest.mark.parametrize("theta", [0.5, -1.0])
def test_twists_rotate_the_hand_by_the_commanded_angle(name, theta):
    env = raps.make("kitchen-microwave", obs="state")
    u = env.unwrapped
    q0 = u.arm.ee_quat()
    env.step(u.encode_action(name, theta))
    assert np.degrees(quat_angle(q0, u.arm.ee_quat())) == pytest.approx(np.degrees(abs(theta)), abs=5.0)


@pytest.mark.parametrize("name,axis,sign", [("lift", 2, 1), ("push", 1, 1), ("shift_left", 0, -1)])
def test_moves_follow_world_axes(name, axis, sign):
    env = raps.make("kitchen-microwave", obs="state")
    u = env.unwrapped
    p0 = u.arm.ee_pos()
    env.step(u.encode_action(name, 0.1))
    delta = u.arm.ee_pos() - p0
    assert delta[axis] * sign == pytest.approx(0.1, abs=0.02) and np.abs(np.delete(delta, axis)).max() < 0.01


def test_gripper_actuated():
    env = raps.make("kitchen-microwave", obs="state")
    u = env.unwrapped
    env.step(u.encode_action("grasp", 1.0))
    closed = u.arm.gripper()
    env.step(u.encode_action("release", 1.0))
    assert closed < 0.3 and u.arm.gripper() > 0.8


def test_determinism_and_bad_actions():
    actions = np.random.default_rng(0).uniform(-1, 1, (3, 29)).astype(np.float32)

    def run():
        env = raps.make("kitchen-hinge-cabinet", obs="state", seed=0)
        return [env.step(a)[0] for a in actions]

    assert all(np.array_equal(a, b) for a, b in zip(run(), run()))
    env = raps.make("kitchen-hinge-cabinet", obs="state")
    for bad in (np.full(29, np.nan), np.zeros(28)):
        with pytest.raises(ValueError):
            env.step(bad)


@pytest.mark.parametrize("task", TASKS)
def test_every_task_resets_and_steps(task):
    env = raps.make(task, obs="state")
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(obs))
    _, r, _, _, info = env.step(env.action_space.sample())
    assert not info.get("sim_unstable") and r == 0.0  # nothing is solved by the initial state
    if task.startswith("kitchen-multitask"):
        assert info["completed_tasks"] == []
    raw = raps.make(task, obs="state", control="raw")
    _, _, _, _, info = raw.step(np.zeros(7, np.float32))
    assert info["low_level_steps"] == 40


SINGLE = [t for t in TASKS if "multitask" not in t]


def _scripted_runs(task: str, seeds: int = 20):
    """(success at any step, primitives used, episode return) of the scripted solution per seed."""
    from raps.scripted.kitchen import SOLUTIONS, perturb_start

    env = raps.make(task, obs="state")  # one env, re-reset per seed (resets are tested deterministic)
    for seed in range(seeds):
        env.reset(seed=seed)
        perturb_start(env.unwrapped, seed)
        success, used, ret = False, 0, 0.0
        for action in SOLUTIONS[task](env.unwrapped):
            _, reward, terminated, truncated, info = env.step(action)
            success, used, ret = success or info["success"], used + 1, ret + reward
            if terminated or truncated:
                break
        yield success, used, ret


@pytest.mark.parametrize("task", SINGLE)
def test_scripted_single_task_solutions(task):
    runs = list(_scripted_runs(task))
    assert all(used <= 5 for _, used, _ in runs)
    assert sum(success for success, _, _ in runs) >= 18  # >= 90% of 20 seeds


@pytest.mark.parametrize("task", ["kitchen-multitask-1", "kitchen-multitask-2"])
def test_scripted_multitask_solutions_reach_return_4(task):
    runs = list(_scripted_runs(task))
    assert all(used <= 15 for _, used, _ in runs)
    assert all(success == (ret == 4.0) for success, _, ret in runs)  # +1 once per subtask, max 4
    assert sum(ret == 4.0 for _, _, ret in runs) >= 16  # >= 80% of 20 seeds


def test_start_perturbation_moves_the_hand():
    from raps.scripted.kitchen import perturb_start

    starts = []
    for seed in (0, 1):
        env = raps.make("kitchen-kettle", obs="state")
        env.reset(seed=seed)
        perturb_start(env.unwrapped, seed)
        starts.append(env.unwrapped.arm.ee_pos())
    assert 0.005 < np.linalg.norm(starts[0] - starts[1]) < 0.11
