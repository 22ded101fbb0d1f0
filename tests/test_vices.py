"""control="vices": variable impedance control in end-effector space, on Meta-World, Kitchen, robosuite."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import raps
from raps.arms.impedance import rotation_error
from raps.arms.rotations import axis_angle_quat, quat_angle, quat_mul
from raps.controls.vices import DAMPING_RATIO, STIFFNESS, GainRange
from raps.scripted import start_options
from raps.scripted.skills import run_skill_solution

TASKS = ["metaworld-drawer-close", "kitchen-microwave", "robosuite-lift"]
#: (action size, horizon, low-level steps per action) per task: the raw control's horizon and period.
LAYOUT = {
    "metaworld-drawer-close": (10, 500, 5),
    "kitchen-microwave": (19, 280, 40),
    "robosuite-lift": (10, 500, 1),
}
#: A free-space target offset from the reset pose (m) and the actions allowed to reach it.
REACH = {
    "metaworld-drawer-close": ([0.04, -0.03, 0.05], 150),
    "kitchen-microwave": ([0.1, -0.1, 0.05], 40),
    "robosuite-lift": ([0.05, -0.05, -0.05], 60),
}


def _env(task, **kw):
    return raps.make(task, control="vices", obs="state", **kw)


def test_gain_ranges_scale_and_invert():
    assert STIFFNESS.scale(-1.0) == pytest.approx(10.0) and STIFFNESS.scale(1.0) == pytest.approx(1000.0)
    assert STIFFNESS.scale(0.0) == pytest.approx(100.0)  # log-scaled: the geometric middle
    assert DAMPING_RATIO.scale(-1.0) == pytest.approx(0.1) and DAMPING_RATIO.scale(1.0) == pytest.approx(2.0)
    for gains in (STIFFNESS, DAMPING_RATIO, GainRange(1.0, 3.0)):
        a = np.linspace(-1, 1, 7)
        assert np.allclose(gains.unscale(gains.scale(a)), a)
    with pytest.raises(ValueError, match="outside"):
        STIFFNESS.unscale(5000.0)


def test_rotation_error_is_the_world_frame_rotation_vector():
    current = axis_angle_quat([1.0, 0.0, 0.0], 0.3)
    target = quat_mul(axis_angle_quat([0.0, 0.0, 1.0], 0.5), current)
    assert np.allclose(rotation_error(target, current), [0.0, 0.0, 0.5])
    assert np.allclose(rotation_error(-target, current), [0.0, 0.0, 0.5])  # the short way round
    assert np.allclose(rotation_error(current, current), 0.0)


@pytest.mark.parametrize("task", TASKS)
def test_layout_horizon_and_info(task):
    env = _env(task)
    size, horizon, steps = LAYOUT[task]
    u = env.unwrapped
    assert env.action_space.shape == (size,) and u.horizon == horizon
    assert len(u.task.skill.layout.names()) == size
    action = np.full(size, 1.5, np.float32)  # clipped to 1
    _, _, _, _, info = env.step(action)
    assert info["primitive"] == "vices" and info["primitive_index"] == -1
    assert info["low_level_steps"] == steps and info["num_args"] == size
    assert np.array_equal(info["args"], np.ones(size))
    for bad in (np.full(size, np.nan, np.float32), np.zeros(size + 1, np.float32)):
        with pytest.raises(ValueError):
            env.step(bad)


@pytest.mark.parametrize("task", TASKS)
def test_converges_to_a_constant_target_and_faster_when_stiffer(task):
    env = _env(task)
    u = env.unwrapped
    offset, budget = REACH[task]
    steps_to_1cm = {}
    for kp in (30.0, 300.0):
        env.reset(seed=0)
        target = u.arm.ee_pos() + offset
        errors = []
        for _ in range(budget):
            env.step(u.task.skill.layout.encode(target - u.arm.ee_pos(), kp, 1.0, -1.0))
            errors.append(float(np.linalg.norm(u.arm.ee_pos() - target)))
        errors = np.array(errors)
        steps_to_1cm[kp] = int(np.argmax(errors < 0.01)) if (errors < 0.01).any() else budget
        if kp == 300.0:
            assert errors[-1] < 0.003, (task, errors[-5:])
    assert steps_to_1cm[300.0] < steps_to_1cm[30.0], steps_to_1cm


@pytest.mark.parametrize("task", TASKS)
def test_same_actions_bit_identical(task):
    runs = []
    for _ in range(2):
        env = _env(task, seed=3)
        env.reset(seed=3)
        rng = np.random.default_rng(0)
        trace = []
        for _ in range(8):
            obs, reward, _, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
            trace.append((obs.tobytes(), reward, info["success"], info["args"].tobytes()))
        runs.append(trace)
        env.close()
    assert runs[0] == runs[1]


@pytest.mark.parametrize("task", TASKS)
def test_check_env(task):
    check_env(_env(task), skip_render_check=True)


def test_gymnasium_id_takes_the_control():
    assert gym.make("raps/metaworld-reach-v0", control="vices", obs="state").action_space.shape == (10,)


@pytest.mark.parametrize("task", ["metaworld-drawer-close", "kitchen-microwave"])
def test_mocap_arms_hold_still_by_torque_with_the_weld_off(task):
    """Holding the reset position at moderate stiffness: gravity is compensated once (Kitchen's arm links
    are also gravity-compensated by the model; twice would leave g / kp ~ 10 cm of error), so the hand
    stays put; torques stay within the arm's limits."""
    env = _env(task)
    u = env.unwrapped
    data, impedance = u.task.data, u.task.skill.driver
    assert data.eq_active[impedance.weld] == 0
    start = u.arm.ee_pos().copy()
    for _ in range(200 // LAYOUT[task][2] * 5):
        env.step(u.task.skill.layout.encode(start - u.arm.ee_pos(), 100.0, 1.0, -1.0))
        assert np.all(np.abs(data.qfrc_applied[impedance.dofs]) <= impedance.torque_limits + 1e-9)
    assert np.linalg.norm(u.arm.ee_pos() - start) < 0.002
    # The weld is back on for the task's own reset (it drives Meta-World's hand to its start) and off after.
    env.reset()
    assert data.eq_active[impedance.weld] == 0
    assert raps.make(task, control="raw", obs="state").unwrapped.task.data.eq_active[impedance.weld] == 1


def test_kitchen_orientation_entries_turn_the_hand():
    env = _env("kitchen-microwave")
    u = env.unwrapped
    start = u.arm.ee_quat().copy()
    for _ in range(10):
        env.step(u.task.skill.layout.encode(np.zeros(3), 300.0, 1.0, -1.0, delta_rot=[0.0, 0.0, 0.05]))
    turn = rotation_error(u.arm.ee_quat(), start)
    assert turn[2] > 0.2 and abs(turn[0]) < 0.1 and abs(turn[1]) < 0.1, turn
    assert quat_angle(u.arm.ee_quat(), start) > 0.2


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
