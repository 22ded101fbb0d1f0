"""Kitchen suite: the real Franka Kitchen scene with a mocap weld, primitives and raw control."""

import gymnasium as gym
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


@pytest.mark.parametrize("control", ["primitives", "raw", "joint_velocity"])
def test_check_env(control):
    check_env(raps.make("kitchen-slide-cabinet", control=control, obs="state"), skip_render_check=True)


def test_pixels_from_the_papers_camera():
    o, _ = raps.make("kitchen-kettle", obs="pixels").reset(seed=0)
    assert o.shape == (64, 64, 3) and o.dtype == np.uint8 and o.std() > 10


def test_pixels_use_simplified_geometry_close_to_full_detail():
    from raps.render import FastRenderer

    env = raps.make("kitchen-kettle", obs="pixels")
    task = env.unwrapped.task
    obs, _ = env.reset(seed=0)
    drawn = env.unwrapped._obs_renderer.model
    assert drawn is not task.model and drawn.mesh_facenum.sum() < 0.2 * drawn.nmeshface
    assert task.model.mesh_facenum.sum() == task.model.nmeshface  # the simulated scene keeps every face
    full = FastRenderer(task.model, 64, 64, task.defaults.camera).render(task.data)
    assert np.abs(obs.astype(float) - full).mean() < 1.5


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
    from raps.scripted import start_options
    from raps.scripted.kitchen import SOLUTIONS

    env = raps.make(task, obs="state")  # one env, re-reset per seed (resets are tested deterministic)
    for seed in range(seeds):
        env.reset(seed=seed, options=start_options(seed))  # each seed its own hand start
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


# multitask-2 (its other four subtasks) with make test-slow: ~25 CPU s.
@pytest.mark.parametrize(
    "task", ["kitchen-multitask-1", pytest.param("kitchen-multitask-2", marks=pytest.mark.slow)]
)
def test_scripted_multitask_solutions_reach_return_4(task):
    runs = list(_scripted_runs(task))
    assert all(used <= 15 for _, used, _ in runs)
    assert all(success == (ret == 4.0) for success, _, ret in runs)  # +1 once per subtask, max 4
    assert sum(ret == 4.0 for _, _, ret in runs) >= 16  # >= 80% of 20 seeds


def test_seeded_starts_move_the_hand():
    from raps.scripted import start_options

    starts = []
    for seed in (0, 1):
        env = raps.make("kitchen-kettle", obs="state")
        env.reset(seed=seed, options=start_options(seed))
        starts.append(env.unwrapped.arm.ee_pos())
    assert 0.005 < np.linalg.norm(starts[0] - starts[1]) < 0.11


# ---- control="joint_velocity": the scene's native 9-D actuation ------------------------------------


def _joint_velocity_env(task="kitchen-microwave", **kw):
    return raps.make(task, control="joint_velocity", obs="state", **kw)


def test_joint_velocity_layout():
    env = _joint_velocity_env()
    assert env.action_space.shape == (9,) and env.action_space.dtype == np.float32
    assert env.unwrapped.horizon == 280
    _, r, _, truncated, info = env.step(np.zeros(9, np.float32))
    assert info["low_level_steps"] == 40 and info["primitive"] == "joint_velocity"
    assert r == 0.0 and not truncated and not info["success"]
    assert gym.make("raps/kitchen-microwave-v0", control="joint_velocity").action_space.shape == (9,)


def test_joint_velocity_only_for_kitchen_and_values_checked():
    with pytest.raises(ValueError, match="offered by kitchen tasks only"):
        raps.make("metaworld-reach", control="joint_velocity", obs="state")
    with pytest.raises(ValueError, match="joint_velocity"):  # the message lists the allowed values
        raps.make("kitchen-microwave", control="joint-velocity", obs="state")


def test_joint_velocity_matches_gymnasium_robotics_kitchen():
    from gymnasium_robotics.envs.franka_kitchen.kitchen_env import KitchenEnv

    native = KitchenEnv(robot_noise_ratio=0.0, object_noise_ratio=0.0)
    native.reset(seed=0)
    env = _joint_velocity_env()
    data = env.unwrapped.task.data
    for a in np.random.default_rng(0).uniform(-1, 1, (8, 9)).astype(np.float32):
        native.step(a.astype(np.float64))
        env.step(a)
    # Same servos, scaling and frame skip; only the summation order of the extra (inactive) weld differs.
    np.testing.assert_allclose(data.qpos, native.data.qpos, atol=1e-9)
    np.testing.assert_allclose(data.qvel, native.data.qvel, atol=1e-9)
    native.close()


def test_joint_velocity_determinism():
    actions = np.random.default_rng(1).uniform(-1, 1, (5, 9)).astype(np.float32)

    def run():
        env = raps.make("kitchen-kettle", control="joint_velocity", obs="both", seed=3)
        return [env.reset(seed=3)[0]] + [env.step(a)[0] for a in actions]

    for a, b in zip(run(), run()):
        assert np.array_equal(a["state"], b["state"]) and np.array_equal(a["pixels"], b["pixels"])


def test_joint_velocity_moves_joints_in_the_commanded_direction():
    env = _joint_velocity_env()
    qpos = env.unwrapped.task.data.qpos

    def moved(action) -> np.ndarray:
        env.reset(seed=0)
        start = qpos[:7].copy()
        for _ in range(2):
            env.step(action)
        return qpos[:7] - start

    # Without gravity compensation the arm sags a little under zero velocity (as natively), so each
    # command is compared with the zero command.
    still = moved(np.zeros(9, np.float32))
    for joint in range(7):
        action = np.zeros(9, np.float32)
        action[joint] = 1.0
        assert moved(action)[joint] > still[joint] + 0.05, joint
    action = np.zeros(9, np.float32)
    action[0] = -1.0
    assert moved(action)[0] < still[0] - 0.05


def test_joint_velocity_turns_the_weld_off():
    env = _joint_velocity_env()
    task = env.unwrapped.task
    m, d = task.model, task.data
    weld = m.equality("raps_weld").id
    hand = m.body("panda0_link7").id
    assert d.eq_active[weld] == 0 and m.eq_active0[weld] == 0
    assert np.array_equal(m.actuator_gainprm[:7, 0], [870] * 4 + [120] * 3)  # the native arm servos

    def hand_travel(task, step) -> float:
        task.data.mocap_pos[0] += [0.2, 0.0, 0.0]
        start = task.data.xpos[hand].copy()
        step()
        return float(np.linalg.norm(task.data.xpos[hand] - start))

    assert hand_travel(task, lambda: env.step(np.zeros(9, np.float32))) < 0.01  # the servos hold the arm
    env.reset(seed=0)
    assert d.eq_active[weld] == 0
    welded = raps.make("kitchen-microwave", obs="state").unwrapped.task  # each env compiles its own model
    assert welded.data.eq_active[weld] == 1 and welded.model.actuator_gainprm[0, 0] == 0.0
    assert hand_travel(welded, lambda: mujoco.mj_step(welded.model, welded.data, nstep=40)) > 0.1


def test_joint_velocity_bad_actions_and_clipping():
    env = _joint_velocity_env()
    for bad in (np.full(9, np.nan), np.full(9, np.inf), np.zeros(8), np.zeros((9, 1)), ["a"] * 9):
        with pytest.raises(ValueError):
            env.step(bad)

    def after(action):
        env.reset(seed=0)
        return env.step(action)[0]

    big = np.full(9, 5.0, np.float32)
    assert np.array_equal(after(big), after(np.ones(9, np.float32)))


def test_joint_velocity_success_detection():
    env = _joint_velocity_env()
    task = env.unwrapped.task
    task.data.qpos[22] = -0.75  # the microwave door at its goal (gymnasium-robotics' OBS_ELEMENT_GOALS)
    _, r, _, _, info = env.step(np.zeros(9, np.float32))
    assert info["success"] and r == 1.0
    multi = _joint_velocity_env("kitchen-multitask-1")
    multi.unwrapped.task.data.qpos[22] = -0.75
    _, r, _, _, info = multi.step(np.zeros(9, np.float32))
    assert r == 1.0 and info["completed_tasks"] == ["microwave"] and not info["success"]


def test_kitchen_benchmarks_run_from_the_cli(tmp_path, monkeypatch):
    from raps.bench import overhead
    from raps.bench.common import recording
    from raps.cli import parse

    for name in ("overhead", "render", "episode"):
        assert parse(["bench", name, "--task", "kitchen-microwave"]).task == "kitchen-microwave"
    with recording(tmp_path / "bench.md"):
        result = overhead.run("kitchen-microwave", repeats=2)
    assert result["ratio"] > 0 and "kitchen-microwave" in (tmp_path / "bench.md").read_text()
