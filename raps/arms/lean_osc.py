"""A lean operational-space controller for the robosuite suite's arms: robosuite's OSC_POSITION law, as
the suite configures it, computed from MuJoCo's own functions at MuJoCo's speed.

robosuite's `env.step` spends most of an OSC iteration in its controller's Python (per simulator step:
its state update, Jacobian and mass-matrix copies, three pseudo-inverses, its composite controller's
bookkeeping and action-limit queries) rather than in MuJoCo (see `raps bench robosuite-overhead`).
`LeanOscArm` runs the same law with two MuJoCo calls and one compiled function per simulator step:

- per OSC iteration (the policy step): the goal position is the site's current position plus the scaled
  action (robosuite's "achieved" goal update in the world frame: the action clipped to the controller's
  input range and mapped linearly onto its output range, i.e. at most `output_max` metres per axis);
  the goal orientation is the site's current orientation (position-only OSC holds the orientation it
  has at each iteration); the gripper command goes through robosuite's own gripper model
  (`format_action`, which ramps some grippers' commands), then its GRIP controller's mapping onto the
  actuators' range (from that controller's settings), a value that does not depend on the state and
  is held over the iteration, as robosuite's per-step calls give.
- per simulator step (`substeps` of them, between MuJoCo's `mj_step1` and `mj_step2` as robosuite's
  lite-physics loop does): with J the 6 x n site Jacobian of the arm's joints (`mj_jacSite`), M the arm
  block of the joint-space mass matrix (`mj_fullM`), v = (J_site - J_center) qvel the site's velocity
  relative to robosuite's arm "center" site (which turns with the first joint on some arms),
  e = (goal - x, orientation error 0.5 sum_i r_i x r*_i) and f = kp e - kd v (kd = 2 sqrt(kp) zeta),
  A = J M^-1 J^T: the task torques are J^T [A_pp^-1 f_p ; A_rr^-1 f_r] (position and orientation
  decoupled), plus the bias forces (`qfrc_bias`: gravity, Coriolis), plus the null-space posture term
  N^T M (k (q0 - q) - 2 sqrt(k) qd) with k = 10, q0 the joints at robosuite's reset and
  N^T = I - J^T A^-1 J M^-1 (so N^T M g = M g - J^T A^-1 J g), clipped to the actuators' control range
  and written into robosuite's arm actuators.

The per-step linear algebra (M's Cholesky factor, A, the three small solves, the torques) is one numba
function (numba comes with robosuite), compiled on first use (a few seconds) and cached on disk; a
numpy path with robosuite's pseudo-inverses runs without numba and where A is not positive definite.
Measured: the same actuator values as robosuite's controller to ~1e-13 on all seven arms of the suite,
~7x robosuite's `env.step` on Lift and Door (`raps bench robosuite-overhead`).

The physics, the model, the grippers, the objects and `_check_success` stay robosuite's: only the
arm's torques are computed here. The gains, ranges, joint and actuator indexes and the posture q0 are
read from robosuite's own controller objects (rebuilt at each reset), never restated. Settings the law
here does not implement raise `NotCovered` (a ValueError) naming the setting: variable impedance,
orientation control, absolute or base-frame input, goal interpolation, position limits, coupled
position/orientation, full-physics (non-lite) stepping, "desired" goal updates, other controller types,
mobile or multi-arm robots.
"""

from __future__ import annotations

import mujoco
import numpy as np

from raps.arms.osc import OscArm

#: robosuite's null-space posture gain (its `nullspace_torques` default); kv is critical damping.
NULLSPACE_KP = 10.0


class NotCovered(ValueError):
    """The robot or controller setting is one the lean controller does not implement."""


def check_covered(robot) -> None:
    """Raise `NotCovered` naming what the lean controller does not cover in `robot`'s configuration."""
    name = type(robot.robot_model).__name__
    problems = []
    if type(robot).__name__ != "FixedBaseRobot":
        problems.append(f"robot class {type(robot).__name__} (only fixed-base single-arm robots)")
    if list(robot.arms) != ["right"]:
        problems.append(f"arms {list(robot.arms)} (only one arm, 'right')")
    parts = set(robot.part_controllers)
    if not parts <= {"right", "right_gripper"}:
        problems.append(f"controlled parts {sorted(parts)} (only the arm and its gripper)")
    arm = robot.part_controllers.get("right")
    if arm is not None:
        if type(arm).__name__ != "OperationalSpaceController":
            problems.append(f"arm controller {type(arm).__name__} (only OSC)")
        else:
            settings = {
                "impedance_mode": (arm.impedance_mode, "fixed"),
                "control_ori (OSC_POSE)": (arm.use_ori, False),
                "input_type": (arm.input_type, "delta"),
                "input_ref_frame": (arm.input_ref_frame, "world"),
                "goal_update_mode": (getattr(arm, "_goal_update_mode", "achieved"), "achieved"),
                "uncouple_pos_ori": (arm.uncoupling, True),
                "lite_physics": (arm.lite_physics, True),
                "interpolation": (
                    arm.interpolator_pos is not None or arm.interpolator_ori is not None,
                    False,
                ),
                "position_limits": (arm.position_limits is not None, False),
                "orientation_limits": (arm.orientation_limits is not None, False),
                "reference sites": (arm.num_ref_sites, 1),
            }
            for key, (value, wanted) in settings.items():
                if value != wanted:
                    problems.append(f"{key}={value!r} (covered: {wanted!r})")
    grip = robot.part_controllers.get("right_gripper")
    if grip is not None and (type(grip).__name__ != "SimpleGripController" or grip.interpolator is not None):
        problems.append(f"gripper controller {type(grip).__name__} with interpolation (only GRIP, none)")
    if problems:
        raise NotCovered(
            f"the lean OSC does not cover {name}'s configuration: {'; '.join(problems)}; "
            "use controller='robosuite' (robosuite's own controller) for it"
        )


class LeanOscArm(OscArm):
    """`OscArm` whose OSC iterations compute robosuite's OSC_POSITION torques themselves (see the module
    docstring); the same interface, action and arguments as `OscArm`."""

    def __init__(self, sim, robot, workspace_low, workspace_high, substeps: int):
        check_covered(robot)
        super().__init__(sim, robot, workspace_low, workspace_high, substeps)
        m = self.model
        arm = robot.part_controllers["right"]
        self._site_ref = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, arm.ref_name)
        self._qpos = np.asarray(arm.qpos_index, dtype=int)
        self._qvel = np.asarray(arm.qvel_index, dtype=int)
        n = len(self._qvel)
        self._jac = np.zeros((6, m.nv))
        self._mfull = np.zeros((m.nv, m.nv))
        # robosuite's velocity error is the site's velocity relative to the arm's "center" site (on the
        # first link for some arms, e.g. XArm7 and IIWA, where it turns with joint 1): J_vel = J - J_center.
        center = f"{arm.naming_prefix}{arm.part_name}_center"
        self._center = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, center)
        if self._center < 0:
            name = type(robot.robot_model).__name__
            raise NotCovered(f"the lean OSC needs robosuite's {center!r} site, which {name} lacks")
        if m.body_weldid[m.site_bodyid[self._center]] != 0:
            self._jac_center = np.zeros((6, m.nv))
            self._vjac = np.zeros((6, m.nv))
        else:  # welded to the world: no velocity
            self._jac_center = None
            self._vjac = self._jac
        self._arm_act = np.asarray(robot._ref_actuators_indexes_dict["right"], dtype=int)
        self._grip_act = np.asarray(robot._ref_actuators_indexes_dict.get("right_gripper", []), dtype=int)
        rng = m.actuator_ctrlrange
        self._tau_lo, self._tau_hi = rng[self._arm_act, 0].copy(), rng[self._arm_act, 1].copy()
        self._grip_lo, self._grip_hi = rng[self._grip_act, 0].copy(), rng[self._grip_act, 1].copy()
        a = self._arm_act
        self._act = (
            slice(int(a[0]), int(a[0]) + len(a)) if np.array_equal(a, np.arange(a[0], a[0] + len(a))) else a
        )
        self._goal_pos = np.zeros(3)
        self._goal_ori = np.eye(3)
        self._tau = np.zeros(n)
        self._sync()

    def _sync(self) -> None:
        """Read the gains, ranges and posture from robosuite's controllers (rebuilt at every reset)."""
        robot = self.robot
        arm = robot.part_controllers["right"]
        check_covered(robot)
        self.controller = arm
        self._kp = np.asarray(arm.kp, dtype=np.float64).copy()
        self._kd = np.asarray(arm.kd, dtype=np.float64).copy()
        in_lo, in_hi = np.asarray(arm.input_min, float), np.asarray(arm.input_max, float)
        out_lo, out_hi = np.asarray(arm.output_min, float), np.asarray(arm.output_max, float)
        self._in_lo, self._in_hi = in_lo, in_hi
        self._in_mid, self._out_mid = (in_hi + in_lo) / 2, (out_hi + out_lo) / 2
        self._scale = np.abs(out_hi - out_lo) / np.abs(in_hi - in_lo)
        self._q0 = np.asarray(arm.initial_joint, dtype=np.float64).copy()
        self._grip_ctrl = robot.part_controllers.get("right_gripper")
        self._gripper = robot.gripper["right"] if self._grip_ctrl is not None else None
        if self._grip_ctrl is not None:
            g = self._grip_ctrl
            lo, hi = np.asarray(g.actuator_min, float), np.asarray(g.actuator_max, float)
            self._grip_bias, self._grip_weight = (hi + lo) / 2, (hi - lo) / 2
            self._grip_scaling = None
            if g.use_action_scaling:
                g_lo, g_hi = np.asarray(g.input_min, float), np.asarray(g.input_max, float)
                o_lo, o_hi = np.asarray(g.output_min, float), np.asarray(g.output_max, float)
                scale = np.abs(o_hi - o_lo) / np.abs(g_hi - g_lo)
                self._grip_scaling = (g_lo, g_hi, (g_hi + g_lo) / 2, scale, (o_hi + o_lo) / 2)
        # MjData's arrays are views of buffers that live as long as the MjData: bound once per reset.
        d, site = self.data, self._site_ref
        self._qM, self._ctrl = d.qM, d.ctrl
        self._kernel_args = (
            self._mfull, self._jac, self._vjac, d.qpos, d.qvel, d.qfrc_bias,
            d.site_xpos[site], d.site_xmat[site], self._goal_pos, self._goal_ori, self._kp, self._kd,
            self._q0, self._qpos, self._qvel, self._tau_lo, self._tau_hi, self._tau,
        )  # fmt: skip

    def reset(self) -> None:
        super().reset()
        self._sync()

    def control(self, action: np.ndarray) -> None:
        """One OSC iteration with robosuite's normalized 4-D action (dx, dy, dz, gripper), the law of
        robosuite's OSC_POSITION and gripper controllers (see the module docstring)."""
        m, d = self.model, self.data
        for k in range(self.substeps):
            mujoco.mj_step1(m, d)
            if k == 0:
                self._set_goal(action)
            self._apply_torques()
            mujoco.mj_step2(m, d)

    def _set_goal(self, action: np.ndarray) -> None:
        d = self.data
        delta = np.clip(action[:3], self._in_lo, self._in_hi)
        self._goal_pos[:] = d.site_xpos[self._site_ref] + (delta - self._in_mid) * self._scale + self._out_mid
        self._goal_ori[:] = d.site_xmat[self._site_ref].reshape(3, 3)
        if self._gripper is not None:
            # robosuite's gripper model maps (and, for some grippers, ramps) the command; its GRIP
            # controller's law maps that onto the actuators' range, the same value at every sim step.
            cmd = self._gripper.format_action(np.asarray(action[3:4], dtype=np.float64))
            if self._grip_scaling is not None:  # else the command is the actuator value
                g_lo, g_hi, g_in_mid, g_scale, g_out_mid = self._grip_scaling
                cmd = (np.clip(cmd, g_lo, g_hi) - g_in_mid) * g_scale + g_out_mid
                cmd = self._grip_bias + self._grip_weight * cmd
            d.ctrl[self._grip_act] = np.clip(cmd, self._grip_lo, self._grip_hi)

    def _apply_torques(self) -> None:
        m, d = self.model, self.data
        jac = self._jac
        mujoco.mj_jacSite(m, d, jac[:3], jac[3:], self._site_ref)
        if self._jac_center is not None:
            jc = self._jac_center
            mujoco.mj_jacSite(m, d, jc[:3], jc[3:], self._center)
            np.subtract(jac, jc, out=self._vjac)
        mujoco.mj_fullM(m, self._mfull, self._qM)
        kernel = _compiled()
        if kernel is None or not kernel(*self._kernel_args):
            self._torques_numpy()
        self._ctrl[self._act] = self._tau

    def _torques_numpy(self) -> None:
        """The same torques with numpy's pseudo-inverses: where numba is missing, and where A (or its
        blocks) is not positive definite (a singular Jacobian), as robosuite's pinv treats it."""
        d, jac = self.data, self._jac
        J, M = jac[:, self._qvel], self._mfull[np.ix_(self._qvel, self._qvel)]
        q, qd = d.qpos[self._qpos], d.qvel[self._qvel]
        v = self._vjac @ d.qvel  # the site's velocity relative to the arm's center site
        f = np.empty(6)
        f[:3] = self._goal_pos - d.site_xpos[self._site_ref]
        f[3:] = _orientation_error(self._goal_ori, d.site_xmat[self._site_ref].reshape(3, 3))
        f = self._kp * f - self._kd * v
        A = J @ np.linalg.solve(M, J.T)  # J M^-1 J^T
        g = NULLSPACE_KP * (self._q0 - q) - 2.0 * np.sqrt(NULLSPACE_KP) * qd
        w = np.r_[np.linalg.pinv(A[:3, :3]) @ f[:3], np.linalg.pinv(A[3:, 3:]) @ f[3:]]
        tau = J.T @ (w - np.linalg.pinv(A) @ (J @ g)) + M @ g + d.qfrc_bias[self._qvel]
        self._tau[:] = np.clip(tau, self._tau_lo, self._tau_hi)


def _orientation_error(goal: np.ndarray, current: np.ndarray) -> np.ndarray:
    """0.5 sum_i (r_i x r*_i) over the columns of the current (r) and goal (r*) rotations: the vee of the
    skew part of R* R^T (robosuite's orientation error)."""
    S = goal @ current.T
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


def _make_kernel():  # noqa: C901 - the kernel's dense loops, compiled as one function
    """The per-step linear algebra as one numba function (small dense loops, no LAPACK dispatch), or
    None without numba (robosuite's own dependency; the numpy path then runs)."""
    try:
        import numba
    except ImportError:  # pragma: no cover - robosuite needs numba
        return None

    jit = numba.njit(cache=True, nogil=True)

    @jit
    def chol(A, n):
        """In-place lower Cholesky factor of A[:n, :n]; False if A is not positive definite."""
        for j in range(n):
            s = A[j, j]
            for k in range(j):
                s -= A[j, k] * A[j, k]
            if not s > 1e-300:
                return False
            A[j, j] = np.sqrt(s)
            for i in range(j + 1, n):
                t = A[i, j]
                for k in range(j):
                    t -= A[i, k] * A[j, k]
                A[i, j] = t / A[j, j]
        return True

    @jit
    def chol_solve(L, n, b):
        """b <- (L L^T)^-1 b in place."""
        for i in range(n):
            t = b[i]
            for k in range(i):
                t -= L[i, k] * b[k]
            b[i] = t / L[i, i]
        for i in range(n - 1, -1, -1):
            t = b[i]
            for k in range(i + 1, n):
                t -= L[k, i] * b[k]
            b[i] = t / L[i, i]

    @jit
    def kernel(  # noqa: C901 - one compiled function: a call per simulator step
        Mfull,
        jac,
        vjac,
        qpos,
        qvel,
        bias,
        x,
        xmat,
        goal_pos,
        goal_ori,
        kp,
        kd,
        q0,
        qpos_i,
        qvel_i,
        lo,
        hi,
        tau,
    ):
        n, nv = qvel_i.size, qvel.size
        M = np.empty((n, n))
        L = np.empty((n, n))
        J = np.empty((6, n))
        for a in range(n):
            for b in range(n):
                M[a, b] = Mfull[qvel_i[a], qvel_i[b]]
                L[a, b] = M[a, b]
            for r in range(6):
                J[r, a] = jac[r, qvel_i[a]]
        # Task-space force: kp e - kd v, e = (goal - x, orientation error), v = vjac qvel.
        f = np.empty(6)
        for r in range(6):
            s = 0.0
            for c in range(nv):
                s += vjac[r, c] * qvel[c]
            f[r] = -kd[r] * s
        for i in range(3):
            f[i] += kp[i] * (goal_pos[i] - x[i])
        S = np.empty((3, 3))  # goal R* times current R^T (xmat: row-major 3x3)
        for a in range(3):
            for b in range(3):
                S[a, b] = goal_ori[a, 0] * xmat[3 * b] + goal_ori[a, 1] * xmat[3 * b + 1]
                S[a, b] += goal_ori[a, 2] * xmat[3 * b + 2]
        f[3] += kp[3] * 0.5 * (S[2, 1] - S[1, 2])
        f[4] += kp[4] * 0.5 * (S[0, 2] - S[2, 0])
        f[5] += kp[5] * 0.5 * (S[1, 0] - S[0, 1])
        # A = J M^-1 J^T through M's Cholesky factor.
        if not chol(L, n):
            return False
        X = np.empty((n, 6))
        col = np.empty(n)
        for r in range(6):
            for a in range(n):
                col[a] = J[r, a]
            chol_solve(L, n, col)
            for a in range(n):
                X[a, r] = col[a]
        A = np.empty((6, 6))
        for r in range(6):
            for c in range(6):
                s = 0.0
                for a in range(n):
                    s += J[r, a] * X[a, c]
                A[r, c] = s
        # Decoupled task wrench: A_pp^-1 f_p, A_rr^-1 f_r.
        P = np.empty((3, 3))
        w = np.empty(3)
        for blk in range(2):
            o = 3 * blk
            for a in range(3):
                w[a] = f[o + a]
                for b in range(3):
                    P[a, b] = A[o + a, o + b]
            if not chol(P, 3):
                return False
            chol_solve(P, 3, w)
            for a in range(3):
                f[o + a] = w[a]
        # Null-space posture: g = k (q0 - q) - 2 sqrt(k) qd; N^T M g = M g - J^T A^-1 J g.
        k = NULLSPACE_KP
        kv = 2.0 * np.sqrt(k)
        g = np.empty(n)
        for a in range(n):
            g[a] = k * (q0[a] - qpos[qpos_i[a]]) - kv * qvel[qvel_i[a]]
        h = np.empty(6)
        for r in range(6):
            s = 0.0
            for a in range(n):
                s += J[r, a] * g[a]
            h[r] = s
        if not chol(A, 6):
            return False
        chol_solve(A, 6, h)
        for a in range(n):
            s = bias[qvel_i[a]]
            for r in range(6):
                s += J[r, a] * (f[r] - h[r])
            for b in range(n):
                s += M[a, b] * g[b]
            tau[a] = min(max(s, lo[a]), hi[a])
        return True

    return kernel


_KERNEL: list = []


def _compiled():
    """The kernel, made at its first use: importing numba (and the scipy it loads) costs ~1 s, which
    `import raps` and the torch-free configs must not pay."""
    if not _KERNEL:
        _KERNEL.append(_make_kernel())
    return _KERNEL[0]
