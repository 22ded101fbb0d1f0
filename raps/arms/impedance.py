"""Operational-space impedance control of a mocap-welded MuJoCo arm through joint torques (for VICES).

The mocap suites (Meta-World's Sawyer, the Kitchen Franka) normally drag the hand with a mocap weld.
`TorqueImpedance` switches that weld off and drives the arm's joints with torques instead, as VICES
(Martin-Martin et al., IROS 2019) does: every simulator step it computes an operational-space
controller (Khatib 1987) with the commanded per-axis stiffness and damping,

    F = Lambda (kp * e - kd * v),     tau = J^T F + N^T M (kp_null (q_rest - q) - kd_null dq) + c,

where e, v are the end effector's pose error and velocity (position m, rotation vector rad, world
frame), Lambda = (J M^-1 J^T)^-1 the task-space inertia, so kp is a stiffness per unit of task-space
mass (s^-2: kp = omega^2 of the closed loop) and kd = 2 zeta sqrt(kp); N = I - J^T Jbar^T projects a
weak posture servo toward the joint configuration at `engage` (robosuite's nullspace gains, kp 10) into
the null space of the task, and c cancels the bias forces: Coriolis/centrifugal and gravity from
MuJoCo's `qfrc_bias`, minus what the model's gravity compensation (`qfrc_gravcomp`, e.g. the Kitchen
arm links) already supplies, so gravity is never compensated twice.

Jacobian: `mj_jac` at the end-effector point (between the fingertips, as `MocapArm.ee_pos`) attached to
the hand body; mass matrix: `mj_fullM`, the arm's block. The scenes' viscous joint damping (Sawyer 10,
Franka 100 / 10 N m s/rad) was tuned for their weld and position servos; left in, it would dominate the
commanded damping, so the controller cancels it (+D dq). MuJoCo integrates joint damping implicitly
(Euler and implicit integrators), which turns that cancellation into an extra inertia h D per joint
(h = timestep), so the controller's mass matrix is M + h D, the inertia the integrator realises.

Torques go through `data.qfrc_applied` on the arm's joints, clipped to per-joint limits (the real
robots': Sawyer 80/80/40/40/9/9/9, Franka 87/87/87/87/12/12/12 N m). `qfrc_applied` enters MuJoCo's
force balance exactly as a gear-1 motor actuator's force does, and it composes with the suites' models
as shipped: Meta-World's env checks every control vector against its model's 2 gripper actuators, so a
recompiled model with seven arm motors would break its own reset. Each step runs `mj_step1`, the
controller, then `mj_step2`, so the controller reads positions and velocities of the same instant.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from raps.arms.mocap import MocapArm

#: Null-space posture servo (s^-2, critically damped), robosuite's OSC default.
NULLSPACE_STIFFNESS = 10.0


@dataclass(frozen=True)
class TorqueArmConfig:
    """Which joints a `TorqueImpedance` drives, their torque limits, and the weld it replaces."""

    #: The arm's joints, base to wrist (the gripper's joints stay on their own actuators).
    joints: tuple[str, ...]
    #: Largest joint torque (N m), one per joint.
    torque_limits: tuple[float, ...]
    #: The equality constraint that welds the hand to the mocap body, by name; None: the weld that
    #: holds the arm's mocap body (Meta-World's is unnamed).
    weld: str | None = None


class TorqueImpedance:
    """Task-space impedance control of `arm`'s robot by joint torques; see the module docstring.

    `engage()` (after every reset) switches the weld off and makes the current joint configuration the
    posture target; `run(...)` then executes low-level steps (one controller update + one `mj_step`).
    """

    def __init__(self, arm: MocapArm, config: TorqueArmConfig):
        model = arm.model
        if len(config.joints) != len(config.torque_limits):
            raise ValueError(
                f"TorqueArmConfig needs one torque limit per joint, got {len(config.joints)} joints and "
                f"{len(config.torque_limits)} limits"
            )
        self.arm, self.model, self.data, self.config = arm, model, arm.data, config
        joint_ids = [model.joint(name).id for name in config.joints]
        self.dofs = np.array([model.jnt_dofadr[j] for j in joint_ids])
        qpos = np.array([model.jnt_qposadr[j] for j in joint_ids])
        self.torque_limits = np.asarray(config.torque_limits, dtype=np.float64)
        self.weld = _find_weld(model, config.weld, model.body(arm.config.mocap_body).id)
        self._hand = model.body(arm.config.hand_body).id
        self._damping = model.dof_damping[self.dofs].copy()
        # The inertia the integrator realises once the damping is cancelled (see the module docstring).
        implicit_damping = model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4 and not (
            model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
        )
        self._added_inertia = np.diag(model.opt.timestep * self._damping * float(implicit_damping))
        # Arm joints are one contiguous block of dofs in both scenes; slices keep the hot path cheap.
        first = int(self.dofs[0])
        if not np.array_equal(self.dofs, np.arange(first, first + len(self.dofs))):
            raise ValueError(f"the arm joints {config.joints} must be consecutive degrees of freedom")
        self._block = slice(first, first + len(self.dofs))
        if not np.all(np.diff(qpos) == 1):
            raise ValueError(f"the arm joints {config.joints} must be hinge or slide joints in sequence")
        self._qpos = slice(int(qpos[0]), int(qpos[-1]) + 1)
        self._jac = np.zeros((6, model.nv))
        self._mass = np.zeros((model.nv, model.nv))
        self._rest = self.data.qpos[self._qpos].copy()
        self._null_kp = NULLSPACE_STIFFNESS
        self._null_kd = 2.0 * np.sqrt(NULLSPACE_STIFFNESS)

    def engage(self) -> None:
        """Switch the weld off (until the next `mj_resetData`) and hold the current posture."""
        self.data.eq_active[self.weld] = 0
        self.data.qfrc_applied[self.dofs] = 0.0
        self._rest = self.data.qpos[self._qpos].copy()

    def torque(self, target_pos, target_quat, kp: np.ndarray, kd: np.ndarray) -> np.ndarray:
        """Joint torques (N m, clipped to the limits) for the current state (positions and velocities
        must be up to date, as after `mj_step1`)."""
        model, data, block = self.model, self.data, self._block
        ee = self.arm.ee_pos()
        mujoco.mj_jac(model, data, self._jac[:3], self._jac[3:], ee, self._hand)
        jac = self._jac[:, block]
        mujoco.mj_fullM(model, self._mass, data.qM)
        mass = self._mass[block, block] + self._added_inertia
        dq = data.qvel[block]
        velocity = jac @ dq
        error = np.concatenate([target_pos - ee, rotation_error(target_quat, data.xquat[self._hand])])
        accel = kp * error - kd * velocity
        minv_jt = np.linalg.solve(mass, jac.T)
        # One solve with Lambda^-1 = J M^-1 J^T gives the wrench Lambda a and Jbar^T = Lambda J M^-1.
        solved = _solve_spd(jac @ minv_jt, np.column_stack([accel, minv_jt.T]))
        wrench, jbar_t = solved[:, 0], solved[:, 1:]
        posture = mass @ (self._null_kp * (self._rest - data.qpos[self._qpos]) - self._null_kd * dq)
        posture -= jac.T @ (jbar_t @ posture)  # N^T = I - J^T Jbar^T
        bias = data.qfrc_bias[block] - data.qfrc_gravcomp[block] + self._damping * dq
        tau = jac.T @ wrench + posture + bias
        return np.clip(tau, -self.torque_limits, self.torque_limits)

    def run(self, target_pos, target_quat, kp, damping_ratio, gripper_cmd: float, steps: int) -> None:
        """`steps` low-level steps toward the pose (world frame: m; quaternion w, x, y, z) with per-axis
        stiffness `kp` (6, s^-2) and damping ratio (6), position axes first, holding `gripper_cmd`
        (-1 open .. +1 closed) on the gripper's own actuators."""
        model, data, applied, block = self.model, self.data, self.data.qfrc_applied, self._block
        target_pos = np.asarray(target_pos, dtype=np.float64)
        target_quat = np.asarray(target_quat, dtype=np.float64)
        kp = np.asarray(kp, dtype=np.float64)
        kd = 2.0 * np.sqrt(kp) * np.asarray(damping_ratio, dtype=np.float64)
        self.arm.set_gripper(gripper_cmd)
        for _ in range(steps):
            mujoco.mj_step1(model, data)
            applied[block] = self.torque(target_pos, target_quat, kp, kd)
            mujoco.mj_step2(model, data)


def _find_weld(model: mujoco.MjModel, name: str | None, mocap_body: int) -> int:
    if name is not None:
        weld = model.equality(name).id
        if model.eq_type[weld] != mujoco.mjtEq.mjEQ_WELD:
            raise ValueError(f"equality {name!r} is not a weld")
        return weld
    for i in range(model.neq):
        ends = (model.eq_obj1id[i], model.eq_obj2id[i])
        if model.eq_type[i] == mujoco.mjtEq.mjEQ_WELD and mocap_body in ends:
            return i
    raise ValueError(f"no weld holds the mocap body {model.body(mocap_body).name!r}")


def _solve_spd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a^-1 b, falling back to the least-squares solution where `a` is singular (the arm stretched out)."""
    try:
        return np.linalg.solve(a, b)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(a, b, rcond=1e-6)[0]


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, rad, world frame, the short way round) that turns `current` into
    `target` (unit quaternions, w, x, y, z)."""
    tw, tx, ty, tz = target
    cw, cx, cy, cz = current
    # q = target * conj(current)
    w = tw * cw + tx * cx + ty * cy + tz * cz
    v = np.array(
        [
            -tw * cx + tx * cw - ty * cz + tz * cy,
            -tw * cy + tx * cz + ty * cw - tz * cx,
            -tw * cz - tx * cy + ty * cx + tz * cw,
        ]
    )
    if w < 0.0:
        w, v = -w, -v
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return 2.0 * v
    return (2.0 * np.arctan2(s, w) / s) * v
