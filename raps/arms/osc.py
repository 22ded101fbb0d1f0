"""An `Arm` over a robosuite robot and its operational-space position controller (OSC_POSITION).

One low-level step is one *OSC iteration*: a new controller goal (robosuite's "policy step"), then the
`substeps` simulator steps that robosuite runs per control step (control_timestep / model_timestep),
each recomputing the OSC torques. The loop is the one robosuite's own `env.step` runs, without its
per-step observables and reward: we drive the robot through its public `control()` method and step the
simulation with `step1` / `step2` (robosuite's `lite_physics` path), so the physics is robosuite's.

Goals are commanded in the world frame: each iteration asks the controller to move by
`clip(target - ee, -max_delta, max_delta)`, i.e. a proportional servo onto the phase's target that
saturates at the controller's largest delta per step (`output_max`). Orientation is not controlled
(OSC position control holds the orientation it starts with), so a phase that asks to turn the hand is
rejected. Nothing here depends on which robot it is: the arm, its gripper, their joint indices and the
end-effector site all come from robosuite's `Robot` object.
"""

from __future__ import annotations

import mujoco
import numpy as np


class OscArm:
    """`Arm` adapter for a single-arm robosuite robot. See `raps.arms.base.Arm` for the contract.

    sim: robosuite's `MjSim` (its `.model._model` / `.data._data` are the MuJoCo structs).
    robot: robosuite's `Robot` (env.robots[0]) with an OSC_POSITION arm controller and a 1-DoF gripper.
    workspace_low / workspace_high: box (world frame, m) end-effector targets lie in.
    substeps: simulator steps per OSC iteration.
    """

    #: Gain entries a variable-impedance controller expects before the 4-D action (see osc_impedance.py).
    impedance_dims = 0

    def __init__(self, sim, robot, workspace_low, workspace_high, substeps: int):
        if robot.action_dim != 4 + self.impedance_dims:
            raise ValueError(
                f"OscArm needs a 3-D OSC position controller + a 1-DoF gripper (4-D action), got "
                f"{robot.action_dim}-D for {type(robot.robot_model).__name__}"
            )
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        self.sim, self.robot = sim, robot
        self.model, self.data = sim.model._model, sim.data._data
        self.controller = robot.part_controllers["right"]
        self.max_delta = np.asarray(self.controller.output_max[:3], dtype=np.float64)
        self.substeps = int(substeps)
        self.workspace_low = np.asarray(workspace_low, dtype=np.float64)
        self.workspace_high = np.asarray(workspace_high, dtype=np.float64)
        self._site = int(robot.eef_site_id["right"])
        self._grip_qpos = np.asarray(robot._ref_gripper_joint_pos_indexes["right"], dtype=int)
        self._open = self._closed = None
        self._action = np.zeros(4)
        self._goal = self.ee_pos()
        self.gripper_cmd = -1.0

    # ---- read-only state -------------------------------------------------------------------
    def ee_pos(self) -> np.ndarray:
        return self.data.site_xpos[self._site].copy()

    def ee_quat(self) -> np.ndarray:
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, self.data.site_xmat[self._site])
        return q

    def gripper(self) -> float:
        """Opening in the gripper's joint space: 1 at the measured open state, 0 at the state it reaches
        closing on nothing (holding an object reads in between; for linkage grippers such as the
        Robotiq's the scale is not linear in finger distance)."""
        if self._open is None:
            raise RuntimeError("OscArm.calibrate_gripper() must run before gripper() is read")
        frac = (self.data.qpos[self._grip_qpos][self._moving] - self._closed) / (self._open - self._closed)
        return float(np.clip(frac.mean(), 0.0, 1.0))

    def calibrate_gripper(self, iterations: int = 40) -> None:
        """Measure the gripper's open and closed joint states by commanding it fully open, then fully
        closed, with the hand held still. It runs on the live simulation, so the task resets afterwards.
        (robosuite's gripper joint ranges do not say which end is open: some are unlimited, some couple
        several joints.)"""
        states = []
        for cmd in (-1.0, 1.0):
            action = np.array([0.0, 0.0, 0.0, cmd])
            for _ in range(iterations):
                self.control(action)
            states.append(self.data.qpos[self._grip_qpos].copy())
        opened, closed = states
        self._moving = np.abs(opened - closed) > 1e-3
        if not self._moving.any():
            raise ValueError(f"the gripper of {type(self.robot.robot_model).__name__} did not move")
        self._open, self._closed = opened[self._moving], closed[self._moving]

    # ---- control -----------------------------------------------------------------------------
    def reset(self) -> None:
        """After robosuite's reset: hold the hand where it is, command the gripper open."""
        self.gripper_cmd = -1.0
        self._goal = self.ee_pos()

    def start_phase(self, target_pos, target_quat, gripper_cmd, steps) -> None:
        if target_quat is not None:
            raise ValueError(
                "OSC position control does not turn the hand; rotation primitives need another Arm"
            )
        self.gripper_cmd = float(np.clip(gripper_cmd, -1.0, 1.0))
        self._goal = np.array(target_pos, dtype=np.float64)  # the servo's goal is the target itself

    def step(self, n: int = 1) -> None:
        action, goal, max_delta = self._action, self._goal, self.max_delta
        for _ in range(n):
            action[:3] = np.clip((goal - self.data.site_xpos[self._site]) / max_delta, -1.0, 1.0)
            action[3] = self.gripper_cmd
            self.control(action)

    def control(self, action: np.ndarray) -> None:
        """One OSC iteration with robosuite's normalized 4-D action (dx, dy, dz in [-1, 1] of
        `max_delta`, gripper in [-1, 1]), as robosuite's `env.step` runs it."""
        sim, robot = self.sim, self.robot
        for k in range(self.substeps):
            sim.step1()
            robot.control(action, policy_step=k == 0)
            sim.step2()
