"""control="vices": variable impedance control in end-effector space (Martin-Martin et al., IROS 2019),
one of the paper's skill baselines, as a low-level action space.

Each action holds for one raw control period (Meta-World 5, Kitchen 40 simulator steps, robosuite one
OSC iteration), so an episode has the suite's raw horizon. Layout, every entry in [-1, 1]:

    [dx, dy, dz, (droll, dpitch, dyaw,) kp per axis, damping ratio per axis, gripper]

* the pose delta is scaled like the suite's raw action (Meta-World 1 cm, Kitchen 2 cm and 0.05 rad,
  robosuite its OSC max delta) and taken from the hand's measured pose, the world frame, clipped to
  the workspace; orientation is in the action where the raw action has it (Kitchen), else the
  controller holds the hand's orientation at reset (robosuite: where it is) with fixed gains;
* stiffness kp in [10, 1000] s^-2, log-scaled (a = 0 gives 100): a stiffness per unit of task-space mass,
  so kp = omega^2 of the closed loop, the same numbers on every arm. From omega = 3.2 rad/s (0.5 Hz: a
  1 cm deviation asks for 0.1 m/s^2, compliant enough to yield in contact) to 32 rad/s (5 Hz: settles in
  ~0.13 s at zeta = 1, about ten Meta-World control steps; stiffer than this is position control and the
  9-12 N m wrist torque limits saturate on cm errors). The log scale gives soft and stiff the same
  resolution (robosuite's own limits are linear 0-300);
* damping ratio zeta in [0.1, 2.0], linear (the original implementation's damping range): kd =
  2 zeta sqrt(kp), from strongly underdamped to overdamped;
* the gripper command as in raw control (-1 open .. +1 closed).
Orientation axes that are not in the action get kp 150 s^-2 and zeta 1 (robosuite's OSC defaults).

The law itself runs in an `ImpedanceDriver`: joint torques on the mocap suites' arms
(`raps.arms.impedance.TorqueImpedance`, weld off) and robosuite's own variable-impedance OSC there
(`raps.arms.osc_impedance.VariableImpedanceOscArm`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from gymnasium import spaces

from raps.arms.base import Arm, clip_to_workspace
from raps.arms.rotations import normalize, quat_mul, rpy_quat


@dataclass(frozen=True)
class GainRange:
    """Maps an action entry in [-1, 1] onto [low, high], geometrically (`log`) or linearly."""

    low: float
    high: float
    log: bool = False

    def scale(self, a: np.ndarray) -> np.ndarray:
        u = 0.5 * (np.asarray(a, dtype=np.float64) + 1.0)
        if self.log:
            return self.low * (self.high / self.low) ** u
        return self.low + u * (self.high - self.low)

    def unscale(self, value) -> np.ndarray:
        """The action entry that gives `value` (inverse of `scale`); out-of-range values raise."""
        value = np.asarray(value, dtype=np.float64)
        if np.any(value < self.low) or np.any(value > self.high):
            raise ValueError(f"gain {value} is outside [{self.low}, {self.high}]")
        if self.log:
            u = np.log(value / self.low) / np.log(self.high / self.low)
        else:
            u = (value - self.low) / (self.high - self.low)
        return 2.0 * u - 1.0


#: Stiffness per unit task-space mass (s^-2) and damping ratio ranges of the action (module docstring).
STIFFNESS = GainRange(10.0, 1000.0, log=True)
DAMPING_RATIO = GainRange(0.1, 2.0)
#: Gains of the orientation axes that are not in the action (robosuite's OSC defaults).
HELD_STIFFNESS, HELD_DAMPING_RATIO = 150.0, 1.0


class ImpedanceDriver(Protocol):
    """What VICES needs below the `Arm` interface: run an end-effector impedance law."""

    def engage(self) -> None:
        """Switch the arm to impedance control (after every reset)."""
        ...

    def run(self, target_pos, target_quat, kp, damping_ratio, gripper_cmd: float, steps: int) -> None:
        """`steps` low-level steps toward the pose with 6 per-axis gains (position axes first)."""
        ...


@dataclass(frozen=True)
class VicesLayout:
    """The action layout of one suite: what a full-scale pose entry means, whether rotation is in it."""

    #: Hand translation (m) of an action entry of 1 (the suite's raw action scale).
    translation_step: float
    #: Hand rotation (rad) of an orientation entry of 1; None: orientation is not in the action.
    rotation_step: float | None = None

    @property
    def axes(self) -> int:
        return 3 if self.rotation_step is None else 6

    @property
    def size(self) -> int:
        return 3 * self.axes + 1

    def names(self) -> list[str]:
        pose = ["dx", "dy", "dz", "droll", "dpitch", "dyaw"][: self.axes]
        axes = ["x", "y", "z", "roll", "pitch", "yaw"][: self.axes]
        return [*pose, *(f"kp_{a}" for a in axes), *(f"zeta_{a}" for a in axes), "gripper"]

    def encode(self, delta_pos, kp, damping_ratio, gripper: float, delta_rot=None) -> np.ndarray:
        """The action for a pose delta (m, rad: clipped to one action's reach), per-axis gains (scalars
        or one per action axis, physical units) and a gripper command in [-1, 1]."""
        n = self.axes
        pose = np.asarray(delta_pos, dtype=np.float64) / self.translation_step
        if n == 6:
            rot = np.zeros(3) if delta_rot is None else np.asarray(delta_rot, dtype=np.float64)
            pose = np.r_[pose, rot / self.rotation_step]
        elif delta_rot is not None:
            raise ValueError("this suite's VICES action has no orientation entries (delta_rot must be None)")
        kp = STIFFNESS.unscale(np.broadcast_to(kp, (n,)))
        zeta = DAMPING_RATIO.unscale(np.broadcast_to(damping_ratio, (n,)))
        action = np.r_[np.clip(pose, -1.0, 1.0), kp, zeta, np.clip(gripper, -1.0, 1.0)]
        return action.astype(np.float32)


class VicesControl:
    """The VICES action space on `arm` through `driver` (see the module docstring).

    arm: read-only pose and the workspace the target is clipped to.
    period: low-level steps one action runs (the raw control period); horizon: actions per episode.
    success: the task's success test, read after each action.
    """

    name = "vices"

    def __init__(
        self,
        arm: Arm,
        driver: ImpedanceDriver,
        layout: VicesLayout,
        *,
        period: int,
        horizon: int,
        success: Callable[[], bool],
    ):
        if period < 1 or horizon < 1:
            raise ValueError(f"period and horizon must be >= 1, got {period} and {horizon}")
        self.arm, self.driver, self.layout = arm, driver, layout
        self.low_level_steps, self.horizon, self._success = int(period), int(horizon), success
        self.action_space = spaces.Box(-1.0, 1.0, (layout.size,), np.float32)
        self._held_quat = np.array([1.0, 0.0, 0.0, 0.0])
        #: Called after every action with the low-level steps it ran, e.g. to record.
        self.on_step: Callable[[int], None] | None = None

    def reset(self) -> None:
        """After the task's reset: engage the impedance law and hold the hand's current orientation."""
        self.driver.engage()
        self._held_quat = np.asarray(self.arm.ee_quat(), dtype=np.float64).copy()

    def decode(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
        """(target position, target quaternion, kp (6), damping ratio (6), gripper) of a valid action."""
        layout, arm, n = self.layout, self.arm, self.layout.axes
        a = np.asarray(action, dtype=np.float64)
        target = clip_to_workspace(arm, arm.ee_pos() + layout.translation_step * a[:3])
        kp = np.full(6, HELD_STIFFNESS)
        zeta = np.full(6, HELD_DAMPING_RATIO)
        kp[:n] = STIFFNESS.scale(a[n : 2 * n])
        zeta[:n] = DAMPING_RATIO.scale(a[2 * n : 3 * n])
        if n == 6:
            turn = rpy_quat(*(layout.rotation_step * a[3:6]))
            quat = normalize(quat_mul(turn, np.asarray(arm.ee_quat(), dtype=np.float64)))
        else:
            quat = self._held_quat
        return target, quat, kp, zeta, float(a[-1])

    def step(self, action: np.ndarray) -> bool:
        target, quat, kp, zeta, gripper = self.decode(action)
        self.driver.run(target, quat, kp, zeta, gripper, self.low_level_steps)
        if self.on_step is not None:
            self.on_step(self.low_level_steps)
        return bool(self._success())
