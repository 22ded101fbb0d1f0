"""Each primitive's motion matches its command, on Meta-World's mocap-welded Sawyer."""

import numpy as np
import pytest

import raps
from raps.arms.rotations import quat_angle, quat_mul
from raps.primitives import PRIMITIVE_NAMES

AXES = {
    "lift": (2, 1),
    "drop": (2, -1),
    "push": (1, 1),
    "pull": (1, -1),
    "shift_right": (0, 1),
    "shift_left": (0, -1),
}


def make(**kw):
    kw.setdefault("primitive_set", PRIMITIVE_NAMES)
    return raps.make("metaworld-reach", obs="state", seed=0, **kw)


@pytest.fixture(scope="module")
def env():
    return make()


def step(env, name, *args):
    u = env.unwrapped
    before = u.arm.ee_pos()
    _, _, _, _, info = env.step(u.encode_action(name, *args))
    return u.arm.ee_pos() - before, info


@pytest.mark.parametrize("name", list(AXES))
@pytest.mark.parametrize("dist", [0.02, 0.05])
def test_directional_moves_follow_world_axes(env, name, dist):
    env.reset(seed=0)
    if name == "drop":
        step(env, "lift", 0.1)
    axis, sign = AXES[name]
    delta, info = step(env, name, dist)
    assert (
        info["primitive"] == name
        and info["low_level_steps"]
        == env.unwrapped.primitives[env.unwrapped.codec.index(name)].low_level_steps
    )
    assert delta[axis] * sign == pytest.approx(dist, abs=0.02 if dist == 0.05 else 0.005)
    off_axis = np.delete(delta, axis)
    assert np.all(np.abs(off_axis) < 0.01)


def test_lift_five_centimetres(env):
    env.reset(seed=0)
    delta, _ = step(env, "lift", 0.05)
    assert delta[2] == pytest.approx(0.05, abs=0.02)


def test_move_delta_ee_pose(env):
    env.reset(seed=0)
    delta, _ = step(env, "move_delta_ee_pose", 0.06, -0.04, 0.05)
    np.testing.assert_allclose(delta, [0.06, -0.04, 0.05], atol=0.01)


def test_grasp_closes_and_release_opens(env):
    env.reset(seed=0)
    u = env.unwrapped
    open_before = u.arm.gripper()
    step(env, "grasp", 1.0)
    closed = u.arm.gripper()
    step(env, "release", 1.0)
    assert closed < open_before - 0.3 and u.arm.gripper() > closed + 0.3


def test_grasp_amount_is_proportional(env):
    env.reset(seed=0)
    u = env.unwrapped
    step(env, "grasp", 0.3)
    partial = u.arm.gripper_cmd
    assert partial == pytest.approx(0.3)
    step(env, "grasp", 1.0)
    assert u.arm.gripper_cmd == pytest.approx(1.0)


@pytest.mark.parametrize("name,axis", [("x_twist", (1.0, 0.0, 0.0)), ("y_twist", (0.0, 1.0, 0.0))])
@pytest.mark.parametrize("theta", [0.5, -0.8])
def test_twists_rotate_about_hand_axes(env, name, axis, theta):
    env.reset(seed=0)
    u = env.unwrapped
    step(env, "lift", 0.1)
    q0 = u.arm.ee_quat()
    step(env, name, theta)
    q1 = u.arm.ee_quat()
    assert np.degrees(quat_angle(q0, q1)) == pytest.approx(np.degrees(abs(theta)), abs=5.0)
    # The rotation axis, seen in the hand frame, is the commanded one.
    rel = quat_mul(q0 * np.array([1, -1, -1, -1]), q1)
    rel_axis = rel[1:] / np.linalg.norm(rel[1:]) * np.sign(rel[0]) * np.sign(theta)
    assert np.dot(rel_axis, axis) > 0.95


def test_top_grasp_moves_descends_and_closes(env):
    env.reset(seed=0)
    u = env.unwrapped
    delta, _ = step(env, "top_grasp", 0.05, 0.03, 0.08, 1.0)
    np.testing.assert_allclose(delta, [0.05, 0.03, -0.08], atol=0.012)
    assert u.arm.gripper_cmd == 1.0 and u.arm.gripper() < 0.5


def test_top_z_grasp_descends_and_closes(env):
    env.reset(seed=0)
    delta, _ = step(env, "top_z_grasp", 0.06, 1.0)
    assert delta[2] == pytest.approx(-0.06, abs=0.01)
    assert env.unwrapped.arm.gripper() < 0.5


def test_angled_forward_grasp_twists_then_moves(env):
    env.reset(seed=0)
    u = env.unwrapped
    step(env, "lift", 0.1)
    q0 = u.arm.ee_quat()
    env.step(u.encode_action("angled_forward_grasp", 0.4, 0.05, 0.04, 1.0))
    assert np.degrees(quat_angle(q0, u.arm.ee_quat())) == pytest.approx(np.degrees(0.4), abs=5.0)
    assert u.arm.gripper_cmd == 1.0


def test_six_dof_dummy_rotates(env):
    e = make(dummy="6dof")
    u = e.unwrapped
    step(e, "lift", 0.1)
    q0 = u.arm.ee_quat()
    delta, _ = step(e, "move_delta_ee_pose", 0.02, 0.0, 0.0, 0.0, 0.0, 0.5)
    assert np.degrees(quat_angle(q0, u.arm.ee_quat())) == pytest.approx(np.degrees(0.5), abs=5.0)


def test_targets_are_clipped_to_the_workspace(env):
    env.reset(seed=0)
    u = env.unwrapped
    for _ in range(3):
        step(env, "lift", 0.3)
    assert u.arm.ee_pos()[2] <= u.arm.workspace_high[2] + 0.01


def test_mocap_arm_takes_absolute_targets(env):
    """`Arm.start_phase` takes the end-effector target itself (absolute, already inside the workspace):
    the mocap arm moves its body so that the end effector, not the hand body, arrives there."""
    env.reset(seed=0)
    arm = env.unwrapped.arm
    target = arm.ee_pos() + [0.04, -0.03, 0.05]
    arm.start_phase(target, None, -1.0, 300)
    arm.step(300)
    assert np.linalg.norm(arm.ee_pos() - target) < 0.005


def test_stop_tolerance_saves_steps_at_same_accuracy():
    fixed, early = make(), make(stop_tolerance=0.005)
    for e in (fixed, early):
        e.reset(seed=0)
    _, info_fixed = step(fixed, "push", 0.1)
    delta_early, info_early = step(early, "push", 0.1)
    assert info_early["low_level_steps"] < info_fixed["low_level_steps"]
    assert delta_early[1] == pytest.approx(0.1, abs=0.01)
    assert info_early["pos_error"] < 0.005 + 1e-9
