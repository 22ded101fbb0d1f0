"""A MuJoCo arm whose hand is welded to a mocap body (Meta-World's Sawyer, the Kitchen Franka).

Control: each phase plans a smooth straight-line path for the mocap body (minimum-jerk-like
smoothstep profile that arrives after `reach_fraction` of the phase's steps, then holds) and the weld
drags the hand along it. The path starts from the hand's *measured* pose plus the free-space offset
calibrated at reset (gravity sag under the weld), so a hand that was blocked by contact does not carry
the mocap's lead into the next primitive. The whole path is computed once per phase, which keeps the
per-step cost to one array copy and one `mj_step`.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from raps.arms.rotations import normalize, slerp


@dataclass(frozen=True)
class MocapArmConfig:
    """Names and numbers that tie the generic mocap arm to one robot model."""

    mocap_body: str
    hand_body: str
    #: Sites whose midpoint is the end-effector point (between the fingertips).
    ee_sites: tuple[str, ...]
    #: Actuator names of the gripper and their ctrl values when fully open / fully closed.
    gripper_actuators: tuple[str, ...]
    gripper_open_ctrl: tuple[float, ...]
    gripper_closed_ctrl: tuple[float, ...]
    #: Two bodies (finger pads) whose distance measures the opening, and the distance that counts as open.
    finger_bodies: tuple[str, str]
    finger_open_distance: float
    #: Bounds of the mocap body (world frame, m): the end-effector workspace follows from them at reset
    #: (see `bounds_frame`), and the mocap body never leaves them (a safety bound, see `start_phase`).
    mocap_low: tuple[float, float, float]
    mocap_high: tuple[float, float, float]
    #: Share of a phase's steps spent travelling; the rest lets the hand settle on the target.
    reach_fraction: float = 0.6
    #: Whether `mocap_low/high` bound the mocap body ("hand") or the end-effector point ("ee").
    bounds_frame: str = "hand"


class MocapArm:
    """`Arm` adapter for a mocap-welded hand. See `raps.arms.base.Arm` for the contract."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, config: MocapArmConfig):
        self.model, self.data, self.config = model, data, config
        mocap_body = model.body(config.mocap_body).id
        self._mocap_id = int(model.body_mocapid[mocap_body])
        if self._mocap_id < 0:
            raise ValueError(f"body {config.mocap_body!r} is not a mocap body")
        self._hand_id = model.body(config.hand_body).id
        self._ee_site_ids = [model.site(s).id for s in config.ee_sites]
        self._grip_act_ids = np.array([model.actuator(a).id for a in config.gripper_actuators])
        self._grip_open = np.array(config.gripper_open_ctrl, dtype=np.float64)
        self._grip_closed = np.array(config.gripper_closed_ctrl, dtype=np.float64)
        self._finger_ids = [model.body(b).id for b in config.finger_bodies]
        self.mocap_low = np.array(config.mocap_low, dtype=np.float64)
        self.mocap_high = np.array(config.mocap_high, dtype=np.float64)
        self.workspace_low, self.workspace_high = self.mocap_low.copy(), self.mocap_high.copy()
        # Views into MjData: writing them moves the mocap body without any copies.
        self._mocap_pos = data.mocap_pos[self._mocap_id]
        self._mocap_quat = data.mocap_quat[self._mocap_id]
        self._offset = np.zeros(3)
        self._offset_calibrated: np.ndarray | None = None
        self._path: np.ndarray | None = None
        self._quat_path: np.ndarray | None = None
        self._i = 0
        self._reach = 0
        self.gripper_cmd = -1.0

    # ---- read-only state -------------------------------------------------------------------
    def ee_pos(self) -> np.ndarray:
        return self.data.site_xpos[self._ee_site_ids].mean(axis=0)

    def ee_quat(self) -> np.ndarray:
        return self.data.xquat[self._hand_id].copy()

    def hand_pos(self) -> np.ndarray:
        return self.data.xpos[self._hand_id].copy()

    def gripper(self) -> float:
        a, b = self.data.xpos[self._finger_ids[0]], self.data.xpos[self._finger_ids[1]]
        return float(np.clip(np.linalg.norm(a - b) / self.config.finger_open_distance, 0.0, 1.0))

    def mocap_quat(self) -> np.ndarray:
        return self._mocap_quat.copy()

    # ---- control -----------------------------------------------------------------------------
    def reset(self) -> None:
        """Read the gripper command back and (once) calibrate the free-space hand-to-mocap offset."""
        mujoco.mj_forward(self.model, self.data)
        if self._offset_calibrated is None:
            self._offset_calibrated = self._settled_offset()
        self._offset = self._offset_calibrated
        # The mocap bounds limit the hand body; the end-effector point hangs below it, so its
        # workspace is the same box shifted by the hand-to-fingertips offset.
        ee_from_mocap = self.ee_pos() - (self.data.xpos[self._hand_id] + self._offset)
        bounds = np.array(self.config.mocap_low), np.array(self.config.mocap_high)
        if self.config.bounds_frame == "ee":
            self.workspace_low, self.workspace_high = bounds
            self.mocap_low, self.mocap_high = bounds[0] - ee_from_mocap, bounds[1] - ee_from_mocap
        else:
            self.mocap_low, self.mocap_high = bounds
            self.workspace_low, self.workspace_high = bounds[0] + ee_from_mocap, bounds[1] + ee_from_mocap
        ctrl = self.data.ctrl[self._grip_act_ids]
        span = self._grip_closed - self._grip_open
        self.gripper_cmd = float(np.clip(np.mean(2.0 * (ctrl - self._grip_open) / span - 1.0), -1.0, 1.0))
        self._path = self._quat_path = None
        self._i = self._reach = 0

    def _settled_offset(self, steps: int = 800) -> np.ndarray:
        """Mocap-minus-hand position once the hand has settled under a still mocap body (the weld's
        steady-state sag), measured on a scratch copy so the episode's own state is untouched."""
        scratch = copy.copy(self.data)
        for _ in range(steps):
            mujoco.mj_step(self.model, scratch)
        mujoco.mj_forward(self.model, scratch)
        return scratch.mocap_pos[self._mocap_id] - scratch.xpos[self._hand_id]

    def set_gripper(self, cmd: float) -> None:
        self.gripper_cmd = float(np.clip(cmd, -1.0, 1.0))
        frac = 0.5 * (self.gripper_cmd + 1.0)
        self.data.ctrl[self._grip_act_ids] = self._grip_open + frac * (self._grip_closed - self._grip_open)

    def start_phase(self, target_pos, target_quat, gripper_cmd, steps) -> None:
        self.set_gripper(gripper_cmd)
        start = self.data.xpos[self._hand_id] + self._offset
        # The mocap body carries the hand: its goal is the end-effector target moved by the current
        # end-effector-to-mocap offset. That offset turns with the hand (twists), so a target inside the
        # end-effector workspace can still ask the mocap body to leave its own box (`mocap_low/high`,
        # e.g. Meta-World's mocap limits); the box is a safety bound on the actuated body.
        goal = start + (target_pos - self.ee_pos())
        goal = np.minimum(np.maximum(goal, self.mocap_low), self.mocap_high)
        self._reach = max(1, int(round(self.config.reach_fraction * steps)))
        s = smoothstep(self._reach)
        self._path = start + s[:, None] * (goal - start)
        self._quat_path = None
        if target_quat is not None:
            self._quat_path = slerp(self._mocap_quat.copy(), normalize(np.asarray(target_quat, float)), s)
        self._i = 0

    def step(self, n: int = 1) -> None:
        # Hot path: locals only; once the path is done the mocap body just stays where it is.
        model, data, path, quat_path = self.model, self.data, self._path, self._quat_path
        mocap_pos, mocap_quat, step = self._mocap_pos, self._mocap_quat, mujoco.mj_step
        i, reach = self._i, self._reach
        for _ in range(n):
            if i < reach:
                mocap_pos[:] = path[i]
                if quat_path is not None:
                    mocap_quat[:] = quat_path[i]
                i += 1
            step(model, data)
        self._i = i


def smoothstep(n: int) -> np.ndarray:
    """Fractions 0 < s_1 < ... < s_n = 1 with zero velocity at both ends (3t^2 - 2t^3)."""
    t = np.arange(1, n + 1, dtype=np.float64) / n
    return t * t * (3.0 - 2.0 * t)
