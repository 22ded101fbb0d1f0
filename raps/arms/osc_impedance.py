"""robosuite's own OSC with variable impedance behind the `OscArm` interface (VICES on robosuite).

robosuite's OSC_POSITION controller with `impedance_mode="variable"` takes, per OSC iteration,
[damping ratio (6), stiffness kp (6), dx, dy, dz] plus the gripper: the same operational-space law as
`raps.arms.impedance` (force = Lambda (kp e - 2 zeta sqrt(kp) v), kp in s^-2), robosuite's code and
gains. `VariableImpedanceOscArm` is an `OscArm` over such a controller: primitives, raw actions and the
gripper calibration send their usual 4-D action and get robosuite's default gains (kp 150, zeta 1 on
every axis, what its fixed-impedance OSC uses), while `run` lets VICES choose the gains each iteration.
Position-only OSC holds the hand's orientation where it is at each iteration, with the orientation
entries of the gains.
"""

from __future__ import annotations

import numpy as np

from raps.arms.osc import OscArm

#: robosuite's fixed-impedance OSC defaults: stiffness (s^-2) and damping ratio on all six axes.
DEFAULT_STIFFNESS, DEFAULT_DAMPING_RATIO = 150.0, 1.0


class VariableImpedanceOscArm(OscArm):
    """`OscArm` for a robosuite robot whose arm controller is OSC_POSITION with variable impedance."""

    impedance_dims = 12

    def __init__(self, sim, robot, workspace_low, workspace_high, substeps: int):
        self._default_gains = np.r_[np.full(6, DEFAULT_DAMPING_RATIO), np.full(6, DEFAULT_STIFFNESS)]
        super().__init__(sim, robot, workspace_low, workspace_high, substeps)

    def control(self, action: np.ndarray) -> None:
        """One OSC iteration with robosuite's normalized 4-D action at the default gains."""
        super().control(np.concatenate([self._default_gains, action]))

    def engage(self) -> None:
        """Nothing to switch: robosuite's controller already drives the joints by torque."""

    def run(self, target_pos, target_quat, kp, damping_ratio, gripper_cmd: float, steps: int) -> None:
        """`steps` OSC iterations toward `target_pos` (world, m; each iteration moves the controller goal
        by at most the max delta) with per-axis stiffness `kp` (6, s^-2) and damping ratio (6);
        `target_quat` is ignored (position control holds the orientation)."""
        self.gripper_cmd = float(np.clip(gripper_cmd, -1.0, 1.0))
        gains = np.concatenate([np.asarray(damping_ratio, float), np.asarray(kp, float)])
        target = np.asarray(target_pos, dtype=np.float64)
        for _ in range(steps):
            delta = np.clip((target - self.ee_pos()) / self.max_delta, -1.0, 1.0)
            OscArm.control(self, np.concatenate([gains, delta, [self.gripper_cmd]]))
