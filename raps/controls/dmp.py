"""control="dmp": dynamic movement primitives as the action space, NDP-style (Neural Dynamic Policies,
Bahl et al., NeurIPS 2020), one of the paper's skill baselines.

Each decision the policy outputs a DMP's goal offset and forcing-term weights; the DMP is integrated
from the hand's current position and the arm servos along the resulting path, one path point per
low-level step, through the same `Arm.start_phase` / `Arm.step` servo the primitives use (the mocap
weld, robosuite's OSC). Orientation is held. Per Cartesian axis (world frame), in normalized time
t in [0, 1] over one decision (tau = 1):

    dz/dt = alpha_z (beta_z (g - y) - z) + f(x),   dy/dt = z,   dx/dt = -alpha_x x,   x(0) = 1,
    f(x) = alpha_z beta_z * x * sum_i psi_i(x) w_i / sum_i psi_i(x),   psi_i = exp(-h_i (x - c_i)^2),

starting at rest at the hand's position y0, goal g = y0 + offset (clipped to the workspace).
Settings: alpha_z = 25, beta_z = alpha_z / 4 (critically damped; NDP's default a_z, whose RL scripts
use 5-15 per task: 25 lets a zero-weight move settle on its goal within the decision, residual 5e-5 of
its length), alpha_x = 1 and the basis of NDP (centres c_i = exp(-alpha_x i / (N - 1)), widths
h_i = N^1.5 / (c_i alpha_x)), N = 6 basis functions per axis (NDP's Meta-World and Kitchen runs: enough
for one bump or S-curve per axis within a decision, and the action stays 22-D, close to the size SAC
and PPO handle on the raw baselines). Unlike NDP, the forcing term is scaled by the constant
alpha_z beta_z instead of (g - y0): a weight is then a displacement in metres (a constant w shifts the
attractor by x w) and it means the same whatever the goal offset, also along an axis the goal does not
move in (with (g - y0) scaling a move along y could not bulge in z). Integration: semi-implicit Euler,
`substeps` per low-level step (at least 250 per decision; 10 per step on Meta-World, NDP's l = 10).

Decisions and horizon follow NDP's T = 5: one decision spans 5 raw control periods (Meta-World 25,
Kitchen 200 simulator steps, robosuite 5 OSC iterations), and an episode has raw horizon / 5 decisions
(100, 56, 100), so it covers the raw baseline's low-level steps exactly. The goal offset and the
weights reach (per axis, in metres) as far as a move primitive travels in a decision's low-level
steps: its move range over its step budget (Meta-World 0.3 m / 300 steps: 2.5 cm, Kitchen 0.5 m / 300:
33 cm, robosuite Lift 0.3 m / 100: 1.5 cm, Door 0.3 m / 40: 3.75 cm), a pace the arm's servo is tuned
to follow (a DMP front-loads its motion: the peak speed of a zero-weight move is ~4.6 reach per
decision). The raw actions' largest step would not do: robosuite's 5 cm per OSC iteration is a
controller goal offset, of which the arm covers < 1 cm. Success is probed after every raw control
period, as often as raw control probes it. Layout, every entry in [-1, 1]:

    [goal dx, dy, dz, weights x (N), weights y (N), weights z (N), gripper]
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import numpy as np
from gymnasium import spaces

from raps.arms.base import Arm, clip_to_workspace

#: Raw control periods per DMP decision (NDP's T).
RAW_STEPS_PER_DECISION = 5


@dataclass(frozen=True)
class Dmp:
    """A discrete DMP per Cartesian axis (see the module docstring for the equations)."""

    n_basis: int = 6
    alpha_z: float = 25.0
    alpha_x: float = 1.0
    #: Euler substeps per decision, at least (the rollout rounds up to whole substeps per sample).
    min_substeps: int = 250

    def __post_init__(self):
        if self.n_basis < 2:
            raise ValueError(f"a DMP needs at least 2 basis functions, got {self.n_basis}")

    @property
    def beta_z(self) -> float:
        return self.alpha_z / 4.0

    def basis(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres c_i and widths h_i of the radial basis functions in phase x (NDP's placement)."""
        c = np.exp(-self.alpha_x * np.linspace(0.0, 1.0, self.n_basis))
        return c, self.n_basis**1.5 / c / self.alpha_x

    def forcing(self, x: float, weights: np.ndarray) -> np.ndarray:
        """f(x) for each axis; `weights` has shape (axes, n_basis), in metres."""
        c, h = self.basis()
        psi = np.exp(-h * (x - c) ** 2)
        return self.alpha_z * self.beta_z * x * (weights @ psi) / psi.sum()

    def rollout(self, y0, goal, weights, samples: int) -> np.ndarray:
        """Positions at t = 1/samples, 2/samples, ..., 1 (shape (samples, axes)), from rest at `y0`."""
        y0, goal = np.asarray(y0, dtype=np.float64), np.asarray(goal, dtype=np.float64)
        weights = np.asarray(weights, dtype=np.float64).reshape(len(y0), self.n_basis)
        if samples < 1:
            raise ValueError(f"samples must be >= 1, got {samples}")
        phase, from_start, from_forcing = _response(self, samples)
        c, h = self.basis()
        psi = np.exp(-h * (phase[:, None] - c) ** 2)
        forcing = (self.alpha_z * self.beta_z * phase / psi.sum(axis=1))[:, None] * (psi @ weights.T)
        return goal + np.outer(from_start, y0 - goal) + from_forcing @ forcing


@cache
def _response(dmp: Dmp, samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The semi-implicit Euler integration of the (linear) transformation system, once per setting.

    Per axis, with e = y - g and one substep dt: z' = (1 - dt az) z - dt az bz e + dt f and e' = e + dt z'.
    That is s' = A s + b f for s = (e, z), so the positions at the sample substeps are linear in the
    start offset e0 (z0 = 0) and in the forcing values f_j: returns the phase x_j at every substep
    (the value f_j is computed with), the response to e0 (samples,) and to f (samples, substeps).
    """
    substeps = -(-dmp.min_substeps // samples)
    total = samples * substeps
    dt = 1.0 / total
    az, bz = dmp.alpha_z, dmp.beta_z
    a = np.array([[1.0 - dt * dt * az * bz, dt * (1.0 - dt * az)], [-dt * az * bz, 1.0 - dt * az]])
    b = np.array([dt * dt, dt])
    powers = np.empty((total + 1, 2, 2))
    powers[0] = np.eye(2)
    for k in range(total):
        powers[k + 1] = a @ powers[k]
    impulse = powers[:, 0, :] @ b  # e after k substeps from one unit of f: row 0 of A^k times b
    rows = np.arange(1, samples + 1) * substeps
    from_start = powers[rows, 0, 0]
    from_forcing = np.zeros((samples, total))
    for i, k in enumerate(rows):
        from_forcing[i, :k] = impulse[k - 1 :: -1][:k]
    phase = (1.0 - dt * dmp.alpha_x) ** np.arange(total)
    return phase, from_start, from_forcing


@dataclass(frozen=True)
class DmpLayout:
    """Action layout: goal offset (3), weights (3 x n_basis, axis-major), gripper; `reach` metres each."""

    reach: float
    n_basis: int = 6

    @property
    def size(self) -> int:
        return 3 + 3 * self.n_basis + 1

    def names(self) -> list[str]:
        weights = [f"w_{axis}{i}" for axis in "xyz" for i in range(self.n_basis)]
        return ["goal_dx", "goal_dy", "goal_dz", *weights, "gripper"]

    def encode(self, goal_offset, weights=None, gripper: float = -1.0) -> np.ndarray:
        """The action for a goal offset (m), weights (m, shape (3, n_basis); None: zeros) and a gripper
        command in [-1, 1]; values beyond `reach` are clipped."""
        w = np.zeros((3, self.n_basis)) if weights is None else np.asarray(weights, dtype=np.float64)
        if w.shape != (3, self.n_basis):
            raise ValueError(f"weights must have shape (3, {self.n_basis}), got {w.shape}")
        scaled = np.r_[np.asarray(goal_offset, dtype=np.float64), w.ravel()] / self.reach
        return np.r_[np.clip(scaled, -1.0, 1.0), np.clip(gripper, -1.0, 1.0)].astype(np.float32)

    def decode(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        a = np.asarray(action, dtype=np.float64)
        return self.reach * a[:3], self.reach * a[3:-1].reshape(3, self.n_basis), float(a[-1])


class DmpControl:
    """The DMP action space on `arm` (see the module docstring).

    decision_steps: low-level steps per decision; probe_every: low-level steps between success probes;
    horizon: decisions per episode; success: the task's success test.
    """

    name = "dmp"

    def __init__(
        self,
        arm: Arm,
        layout: DmpLayout,
        *,
        decision_steps: int,
        probe_every: int,
        horizon: int,
        success: Callable[[], bool],
        dmp: Dmp | None = None,
    ):
        if decision_steps < 1 or probe_every < 1 or horizon < 1:
            raise ValueError(
                f"decision_steps, probe_every and horizon must be >= 1, got {decision_steps}, "
                f"{probe_every}, {horizon}"
            )
        self.arm, self.layout = arm, layout
        self.dmp = dmp or Dmp(n_basis=layout.n_basis)
        if self.dmp.n_basis != layout.n_basis:
            raise ValueError(f"the DMP has {self.dmp.n_basis} basis functions, the layout {layout.n_basis}")
        self.low_level_steps, self.probe_every, self.horizon = decision_steps, probe_every, horizon
        self._success = success
        self.action_space = spaces.Box(-1.0, 1.0, (layout.size,), np.float32)
        #: The last decision's planned path (low-level steps x 3, world frame, m), for tests and plots.
        self.last_path: np.ndarray | None = None
        #: Called after every low-level step with the number of steps just run (1), e.g. to record.
        self.on_step: Callable[[int], None] | None = None

    def reset(self) -> None:
        self.last_path = None

    def plan(self, action: np.ndarray) -> tuple[np.ndarray, float]:
        """The path (one point per low-level step, clipped to the workspace) and gripper of an action."""
        arm = self.arm
        offset, weights, gripper = self.layout.decode(action)
        start = np.asarray(arm.ee_pos(), dtype=np.float64).copy()
        goal = clip_to_workspace(arm, start + offset)
        path = self.dmp.rollout(start, goal, weights, self.low_level_steps)
        return clip_to_workspace(arm, path), gripper

    def step(self, action: np.ndarray) -> bool:
        path, gripper = self.plan(action)
        self.last_path = path
        arm, success = self.arm, False
        for k, point in enumerate(path, start=1):
            arm.start_phase(point, None, gripper, 1)
            arm.step(1)
            if not success and k % self.probe_every == 0:
                success = bool(self._success())
            if self.on_step is not None:
                self.on_step(1)
        return success
