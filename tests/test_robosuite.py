"""robosuite suite: Lift and Door on several arms through the OSC position arm, primitives and raw control."""

import os

import numpy as np
import pytest

pytest.importorskip("robosuite")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import raps  # noqa: E402
from raps.scripted import run_solution  # noqa: E402

ROBOSUITE_PRIMITIVES = {
    "grasp",
    "release",
    "lift",
    "drop",
    "push",
    "pull",
    "shift_right",
    "shift_left",
    "move_delta_ee_pose",
    "top_z_grasp",
}
#: Randomized seeds per (task, arm) for the scripted solutions: all 20 of the issue run in CI (~3.5 min
#: on 2 cores); RAPS_ROBOSUITE_SEEDS lowers it for quick local runs.
SEEDS = int(os.environ.get("RAPS_ROBOSUITE_SEEDS", "10"))  # CI; the slow test below runs 20
#: The same script on three arms with three different grippers (Franka hand, xArm gripper, Robotiq 85).
SCRIPT_ARMS = ("Panda", "XArm7", "UR5e")


def test_tasks_layout_and_horizons():
    tasks = raps.list_tasks("robosuite")
    assert set(tasks) == {"robosuite-lift", "robosuite-door", "robosuite-stack", "robosuite-pick-place-can"}
    env = raps.make("robosuite-lift", obs="state")
    u = env.unwrapped
    assert env.action_space.shape == (23,) and u.horizon == 5
    assert {p.name for p in u.primitives} == ROBOSUITE_PRIMITIVES
    assert sum(p.num_args for p in u.primitives) == 13
    raw = raps.make("robosuite-door", obs="state", control="raw")
    assert raw.action_space.shape == (4,) and raw.unwrapped.horizon == 500


def test_paper_controller_settings():
    lift = raps.make("robosuite-lift", obs="state").unwrapped.task
    door = raps.make("robosuite-door", obs="state").unwrapped.task
    assert lift.env.control_freq == 40 and door.env.control_freq == 20
    assert np.allclose(lift.arm.max_delta, 0.05) and np.allclose(door.arm.max_delta, 0.1)
    for task in (lift, door):
        assert type(task.arm.controller).__name__ == "OperationalSpaceController"
        assert not task.arm.controller.use_ori  # position only, 3-DOF
        assert task.env.use_camera_obs is False  # pixels are ours, rendered only when an obs is due
    assert np.allclose(door.arm.workspace_low, (-0.3, -0.4, 0.8))
    assert np.allclose(door.arm.workspace_high, (0.0, 0.2, 1.3))


def test_unknown_robot_and_rotation_primitives_are_rejected():
    with pytest.raises(ValueError, match="allowed robots.*XArm7"):
        raps.make("robosuite-lift", obs="state", robot="XArm6")
    with pytest.raises(ValueError, match="x_twist"):
        raps.make("robosuite-lift", obs="state", primitive_set=["grasp", "x_twist"])


@pytest.mark.parametrize("control", ["primitives", "raw"])
def test_check_env(control):
    check_env(raps.make("robosuite-lift", control=control, obs="state"), skip_render_check=True)


def test_pixels_rendered_by_us_at_64():
    env = raps.make("robosuite-door", obs="both")
    o, _ = env.reset(seed=0)
    assert o["pixels"].shape == (64, 64, 3) and o["pixels"].dtype == np.uint8 and o["pixels"].std() > 10
    o2, *_ = env.step(env.unwrapped.encode_action("push", 0.2))
    assert np.abs(o2["pixels"].astype(int) - o["pixels"]).sum() > 0  # the arm moved in the picture


@pytest.mark.parametrize("robot", ["Panda", "XArm7", "UR5e"])
@pytest.mark.parametrize("name,axis,sign", [("drop", 2, -1), ("push", 1, 1), ("shift_left", 0, -1)])
def test_moves_follow_world_axes_on_every_arm(robot, name, axis, sign):
    env = raps.make("robosuite-lift", obs="state", robot=robot)
    u = env.unwrapped
    # Arms start at different heights (the XArm7 above Lift's workspace): first to a common point.
    env.step(u.encode_action("move_delta_ee_pose", *np.clip([0.0, 0.0, 0.93] - u.arm.ee_pos(), -0.3, 0.3)))
    assert np.abs(u.arm.ee_pos() - [0.0, 0.0, 0.93]).max() < 0.01
    p0 = u.arm.ee_pos()
    env.step(u.encode_action(name, 0.08))
    delta = u.arm.ee_pos() - p0
    assert delta[axis] * sign == pytest.approx(0.08, abs=0.01)
    assert np.abs(np.delete(delta, axis)).max() < 0.01


@pytest.mark.parametrize("robot", ["Panda", "XArm7"])
def test_gripper_actuated(robot):
    env = raps.make("robosuite-lift", obs="state", robot=robot)
    u = env.unwrapped
    env.step(u.encode_action("grasp", 1.0))
    closed = u.arm.gripper()
    env.step(u.encode_action("release", 1.0))
    assert closed < 0.2 and u.arm.gripper() > 0.8


@pytest.mark.parametrize("task", ["robosuite-lift", "robosuite-door"])
def test_determinism_same_seed_bit_identical(task):
    actions = np.random.default_rng(0).uniform(-1, 1, (3, 23)).astype(np.float32)

    def run(seed):
        env = raps.make(task, obs="both", seed=seed)
        out = [env.reset(seed=seed)[0]]
        for a in actions:
            obs, r, te, tr, info = env.step(a)
            out.append((obs, r, te, tr, {k: v for k, v in info.items() if k != "args"}))
        return out

    def same(a, b):
        if isinstance(a, dict):
            return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
        if isinstance(a, (tuple, list)):
            return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
        return np.array_equal(a, b)

    first = run(3)
    assert same(first, run(3))
    assert not np.array_equal(first[0]["state"], run(4)[0]["state"])  # randomization is on


def test_reset_with_a_seed_repeats_and_without_continues():
    env = raps.make("robosuite-lift", obs="state")
    a = env.reset(seed=7)[0]
    env.step(env.unwrapped.encode_action("push", 0.1))
    b = env.reset(seed=7)[0]
    c = env.reset()[0]
    assert np.array_equal(a, b) and not np.array_equal(b, c)


@pytest.mark.parametrize("control,dim", [("primitives", 23), ("raw", 4)])
def test_bad_actions(control, dim):
    env = raps.make("robosuite-door", obs="state", control=control)
    for bad in (np.full(dim, np.nan), np.full(dim, np.inf), np.zeros(dim + 1), np.zeros((2, dim)), "x"):
        with pytest.raises(ValueError):
            env.step(bad)
    _, _, _, _, info = env.step(np.full(dim, 5.0, np.float32))  # finite, out of range: clipped
    assert not info.get("sim_unstable")


def test_raw_step_is_one_osc_iteration_inside_the_workspace():
    env = raps.make("robosuite-lift", obs="state", control="raw")
    u = env.unwrapped
    p0 = u.arm.ee_pos()
    for _ in range(10):
        _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0, -1.0], np.float32))
    assert info["low_level_steps"] == 1 and info["primitive"] == "raw"
    delta = u.arm.ee_pos() - p0
    # Ten goals 5 cm ahead along +y: the hand follows +y, by less than the ten goals added up (and the
    # Panda, which starts 1.4 cm above Lift's workspace, comes down into it).
    assert 0.03 < delta[1] < 0.5 and abs(delta[0]) < 0.01
    assert u.arm.ee_pos()[2] < u.arm.workspace_high[2] + 0.005
    for _ in range(150):
        env.step(np.array([0.0, 1.0, 0.0, -1.0], np.float32))
    assert u.arm.ee_pos()[1] == pytest.approx(u.arm.workspace_high[1], abs=0.01)  # raw is clipped too


def test_osc_arm_takes_absolute_targets():
    """`Arm.start_phase` takes the end-effector target itself (absolute, already inside the workspace);
    the OSC servo drives the end effector onto it."""
    env = raps.make("robosuite-lift", obs="state")
    arm = env.unwrapped.arm
    target = arm.ee_pos() + [0.05, 0.04, -0.03]
    arm.start_phase(target, None, -1.0, 100)
    arm.step(100)
    assert np.linalg.norm(arm.ee_pos() - target) < 0.01


def _success_rate(task, robot, seeds):
    env = raps.make(task, obs="state", robot=robot, seed=0)
    wins = 0
    for seed in range(seeds):
        env.reset(seed=seed)
        success, used, _ = run_solution(env, task)
        assert used <= 5
        wins += success
    return wins / seeds


@pytest.mark.parametrize("robot", SCRIPT_ARMS)
@pytest.mark.parametrize("task", ["robosuite-lift", "robosuite-door"])
def test_scripted_solution_same_script_every_arm(task, robot):
    assert _success_rate(task, robot, SEEDS) >= 0.9


@pytest.mark.slow
@pytest.mark.parametrize("robot", SCRIPT_ARMS)
@pytest.mark.parametrize("task", ["robosuite-lift", "robosuite-door"])
def test_scripted_solution_same_script_every_arm_20_seeds(task, robot):
    assert _success_rate(task, robot, 20) >= 0.9


@pytest.mark.parametrize("task,robot", [("robosuite-stack", "XArm7"), ("robosuite-pick-place-can", "Panda")])
def test_scripted_beyond_the_paper(task, robot):
    # Stack and PickPlaceCan (not in the paper) with the same primitives: 5 seeds, one arm each, in CI;
    # the slow test below runs 20 seeds on both arms (measured 20/20 each, docs/reproduction.md).
    assert _success_rate(task, robot, 5) >= 0.8


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["Panda", "XArm7"])
@pytest.mark.parametrize("task", ["robosuite-stack", "robosuite-pick-place-can"])
def test_scripted_beyond_the_paper_20_seeds(task, robot):
    assert _success_rate(task, robot, 20) >= 0.9


def test_every_task_checks_out():
    for task in raps.list_tasks("robosuite"):
        env = raps.make(task, obs="state")
        check_env(env, skip_render_check=True)
        assert not env.unwrapped.task.success()  # nothing is solved by the initial state


def test_train_on_one_arm_eval_on_another(tmp_path):
    import json

    from raps.agents.sb3 import SACConfig
    from raps.cli import main
    from raps.train import TrainConfig, derive, make_env, train

    cfg = TrainConfig(
        task="robosuite-door",
        robot="XArm7",
        algo="sac",
        total_steps=10,
        run_dir=tmp_path / "run",
        device="cpu",
        log_every=5,
        eval_every=10,
        eval_episodes=1,
        checkpoint_every=10,
        progress=False,
        video=False,
        sac=SACConfig(learning_starts=5, batch_size=4, buffer_size=100, net_arch=(16, 16)),
    )
    run = train(cfg)
    derived = derive(cfg)
    assert make_env(cfg, derived, 0).unwrapped.task.robot == "XArm7"
    assert make_env(cfg, derived, 0, robot="UR5e").unwrapped.task.robot == "UR5e"
    assert main(["eval", "--run", str(run), "--episodes", "1", "--robot", "UR5e"]) == 0
    stats = json.loads((run / "eval_robosuite-door_UR5e.json").read_text())
    assert stats["robot"] == "UR5e" and 0.0 <= stats["success"] <= 1.0
    assert json.loads((run / "config.json").read_text())["config"]["robot"] == "XArm7"


@pytest.mark.parametrize("task", ["robosuite-lift", "robosuite-door"])
def test_dense_reward_is_robosuites_shaped_reward(task):
    """reward="dense": robosuite's `reward_shaping=True` reward, 1.0 on success, between 0 and 1 before."""
    from raps.scripted import solutions

    env = raps.make(task, obs="state", robot="Panda", reward="dense", seed=0)
    steps = []
    for action in solutions()[task](env.unwrapped):
        _, reward, _, _, info = env.step(action)
        steps.append((reward, info["success"]))
    assert steps[-1] == (1.0, True)
    before = [r for r, s in steps if not s]
    assert before and all(0.0 < r < 1.0 for r in before) and len(set(before)) > 1
    sparse = raps.make(task, obs="state", robot="Panda", seed=0)
    _, reward, _, _, _ = sparse.step(sparse.action_space.sample())
    assert reward == 0.0
