"""Primitive logic on a fake kinematic arm (no simulator): phase budgets, workspace clipping, success
probing at any probed step, early stop, and the multi-task reward/info contract of RapsEnv."""

import mujoco
import numpy as np
import pytest
from gymnasium import spaces

from raps.env import RapsEnv
from raps.primitives import PRIMITIVE_NAMES, build_specs, execute
from raps.primitives.executor import split_steps
from raps.render import CameraSpec
from raps.suites.base import SuiteDefaults, Task

STEPS = {n: 100 for n in PRIMITIVE_NAMES}


class FakeArm:
    """Moves the end effector a fixed fraction of the remaining way per step (first-order lag)."""

    def __init__(self, gain=0.1):
        self.pos = np.zeros(3)
        self.quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.opening = 1.0
        self.gripper_cmd = -1.0
        self.workspace_low, self.workspace_high = np.full(3, -0.2), np.full(3, 0.2)
        self.gain, self.steps_taken, self._target = gain, 0, np.zeros(3)
        self.targets = []  # every phase's target, as handed to the arm

    def ee_pos(self):
        return self.pos.copy()

    def ee_quat(self):
        return self.quat.copy()

    def gripper(self):
        return self.opening

    def start_phase(self, target_pos, target_quat, gripper_cmd, steps):
        self.targets.append(np.array(target_pos))
        self._target = np.array(target_pos)
        self._quat = target_quat
        self.gripper_cmd = gripper_cmd

    def step(self, n=1):
        for _ in range(n):
            self.pos += self.gain * (self._target - self.pos)
            goal_open = 0.5 * (1.0 - self.gripper_cmd)
            self.opening += 0.2 * (goal_open - self.opening)
            if self._quat is not None:
                self.quat = self._quat
            self.steps_taken += 1

    def reset(self):
        self.pos[:] = 0.0


def specs():
    return {s.name: s for s in build_specs(PRIMITIVE_NAMES, STEPS, 0.3)}


def test_split_steps_covers_the_budget():
    assert split_steps(1500, [0.35, 0.35, 0.3]) == [525, 525, 450]
    assert sum(split_steps(101, [1, 1, 1])) == 101


def test_budget_split_over_phases_and_clipping():
    arm, s = FakeArm(), specs()
    out = execute(arm, s["top_grasp"], np.array([0.3, 0.0, 0.1, 1.0]), success_probe=lambda: False)
    assert out.low_level_steps == 100 and arm.steps_taken == 100
    assert arm.pos[0] <= 0.2 + 1e-9  # x target 0.3 clipped to the workspace's 0.2
    assert arm.gripper_cmd == 1.0


def test_arm_gets_absolute_targets_already_inside_the_workspace():
    """The executor is the one owner of the clip: every phase hands the arm an absolute end-effector
    target (start + displacement, clipped), never a displacement for the arm to re-add and clip."""
    arm, s = FakeArm(gain=1.0), specs()
    arm.pos[:] = [0.05, -0.1, 0.0]
    execute(arm, s["top_grasp"], np.array([0.3, -0.05, 0.1, 1.0]), success_probe=lambda: False)
    move, descend, grip = arm.targets
    assert np.allclose(move, [0.2, -0.15, 0.0])  # x: 0.05 + 0.3 clipped to the workspace's 0.2
    assert np.allclose(descend, [0.2, -0.15, -0.1])  # from where the first phase ended
    assert np.allclose(grip, descend)  # a gripper phase holds the hand where it is
    for target in arm.targets:
        assert np.all(target >= arm.workspace_low) and np.all(target <= arm.workspace_high)


def test_phase_rotations_are_typed_values():
    from raps.arms.rotations import axis_angle_quat, quat_mul, rpy_quat
    from raps.primitives import Twist, WorldTurn

    (twist,) = specs()["y_twist"].phases(np.array([0.4]))
    assert twist.rotation == Twist((0.0, 1.0, 0.0), 0.4)
    turn, *_ = specs()["angled_forward_grasp"].phases(np.array([-0.3, 0.1, 0.0, 1.0]))
    assert turn.rotation == Twist((1.0, 0.0, 0.0), -0.3)
    six_dof = build_specs(["move_delta_ee_pose"], STEPS, 0.3, dummy="6dof")[0]
    (move,) = six_dof.phases(np.array([0.1, 0.0, 0.0, 0.2, -0.1, 0.3]))
    assert move.rotation == WorldTurn(0.2, -0.1, 0.3) and move.delta_pos == (0.1, 0.0, 0.0)
    current = axis_angle_quat([0.0, 0.0, 1.0], 0.7)
    assert np.allclose(twist.rotation.target(current), quat_mul(current, axis_angle_quat([0, 1, 0], 0.4)))
    assert np.allclose(move.rotation.target(current), quat_mul(rpy_quat(0.2, -0.1, 0.3), current))
    (lift,) = specs()["lift"].phases(np.array([0.1]))
    assert lift.rotation is None


def test_success_counts_at_any_probed_step():
    arm, s = FakeArm(), specs()
    calls = []

    def probe():
        calls.append(arm.steps_taken)
        return arm.steps_taken == 40  # true only transiently

    out = execute(arm, s["lift"], np.array([0.1]), success_probe=probe, probe_every=20)
    assert out.success and calls == [20, 40]  # probing stops once it succeeded


def test_probe_after_last_step_when_never_on_the_grid():
    arm, s = FakeArm(), specs()
    calls = []
    execute(
        arm,
        s["lift"],
        np.array([0.1]),
        success_probe=lambda: calls.append(arm.steps_taken) or False,
        probe_every=1000,
    )
    assert calls == [100]


@pytest.mark.parametrize("tol", [0.01, 0.002])
def test_stop_tolerance_stops_early_within_tolerance(tol):
    arm, s = FakeArm(), specs()
    out = execute(arm, s["push"], np.array([0.1]), success_probe=lambda: False, stop_tolerance=tol)
    assert out.low_level_steps < 100 and out.final_pos_error < tol


def test_the_stop_check_keeps_firing_when_probes_cut_the_steps_off_its_grid():
    # Probes every 7 steps cut the phase at 7, 12, 14, ...: the early-stop test must still run every 5.
    arm, s = FakeArm(), specs()
    out = execute(
        arm, s["push"], np.array([0.1]), success_probe=lambda: False, probe_every=7, stop_tolerance=0.01
    )
    reference = execute(
        FakeArm(), s["push"], np.array([0.1]), success_probe=lambda: False, stop_tolerance=0.01
    )
    assert out.low_level_steps == reference.low_level_steps < 100 and out.final_pos_error < 0.01


def test_a_6dof_dummy_move_stops_only_once_position_and_angle_are_reached():
    # The fake arm turns at once but moves with a lag: reaching the angle alone must not stop the move.
    six = {x.name: x for x in build_specs(PRIMITIVE_NAMES, STEPS, 0.3, dummy="6dof")}
    args = np.array([0.1, 0.0, 0.0, 0.3, 0.0, 0.0])
    arm = FakeArm()
    out = execute(arm, six["move_delta_ee_pose"], args, success_probe=lambda: False, stop_tolerance=0.01)
    assert 5 < out.low_level_steps < 100
    assert 0.0 < out.final_pos_error < 0.01 and arm.pos[0] > 0.09  # the error is reported, not 0
    full = execute(FakeArm(), six["move_delta_ee_pose"], args, success_probe=lambda: False)
    assert full.low_level_steps == 100 and 0.0 < full.final_pos_error < out.final_pos_error


class FakeMultiTask(Task):
    """A multi-task suite with a fake arm: subtask k completes once the hand's x passes 0.05 * (k + 1)."""

    defaults = SuiteDefaults(
        primitive_set=PRIMITIVE_NAMES[:9],
        low_level_steps=STEPS,
        move_range=0.3,
        horizon=15,
        raw_horizon=50,
        camera=CameraSpec(),
    )
    subtasks = ("a", "b", "c")

    def __init__(self):
        self.model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        self.data = mujoco.MjData(self.model)
        self.arm = FakeArm(gain=0.2)
        self.arm.workspace_high = np.full(3, 1.0)
        self.raw_action_space = spaces.Box(-1, 1, (3,), np.float32)
        self.state_space = spaces.Box(-np.inf, np.inf, (3,), np.float32)

    def reset(self):
        self.arm.reset()

    def state(self):
        return self.arm.pos.astype(np.float32)

    def completed(self):
        return frozenset(n for k, n in enumerate(self.subtasks) if self.arm.pos[0] > 0.05 * (k + 1))


def test_multitask_reward_counts_newly_completed_subtasks():
    env = RapsEnv(FakeMultiTask(), obs="state")
    env.reset(seed=0)
    assert env.horizon == 15
    _, r1, _, _, info1 = env.step(env.encode_action("shift_right", 0.12))
    assert r1 == 2.0 and info1["completed_tasks"] == ["a", "b"] and not info1["success"]
    _, r2, _, _, info2 = env.step(env.encode_action("shift_left", 0.1))  # moving back undoes nothing
    assert r2 == 0.0 and info2["completed_tasks"] == ["a", "b"]
    _, r3, _, _, info3 = env.step(env.encode_action("shift_right", 0.2))
    assert r3 == 1.0 and info3["success"] and info3["completed_tasks"] == ["a", "b", "c"]
