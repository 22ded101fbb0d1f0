"""The robot-agnostic interface the primitive library is written against.

A primitive never touches a simulator: it asks the `Arm` where the end effector is, then hands it a
sequence of *phases* (target pose + gripper command + a number of low-level steps) and steps it. Any
arm that implements this protocol (a mocap-welded MuJoCo arm, an OSC-controlled robosuite arm, a real
robot driver) gets the whole primitive library for free.

Targets flow one way: whoever plans a target (the primitive executor, the skill controls, a raw step)
brings it inside the workspace once, with `clip_to_workspace`, and hands the arm an absolute, already
clipped end-effector position; the arm converts it to its own actuation and does not clip it again.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Arm(Protocol):
    """An end-effector-controlled arm with a parallel gripper.

    Frames and units: positions in the suite's world frame (metres), quaternions (w, x, y, z).
    Gripper command: -1 opens fully, +1 closes fully; `gripper()` reads 0 (closed) .. 1 (open).
    """

    #: Lower / upper corner of the box end-effector targets must lie in (world frame, m).
    workspace_low: np.ndarray
    workspace_high: np.ndarray
    #: The gripper command currently held, in [-1, 1].
    gripper_cmd: float

    def ee_pos(self) -> np.ndarray:
        """End-effector point (between the fingertips), world frame, metres; shape (3,)."""
        ...

    def ee_quat(self) -> np.ndarray:
        """Hand orientation as a unit quaternion (w, x, y, z); shape (4,)."""
        ...

    def gripper(self) -> float:
        """Gripper opening, 0 = closed .. 1 = fully open."""
        ...

    def start_phase(
        self, target_pos: np.ndarray, target_quat: np.ndarray | None, gripper_cmd: float, steps: int
    ) -> None:
        """Plan the next `steps` low-level steps: bring the end effector to `target_pos` (absolute, world
        frame, m, already inside the workspace: the caller clipped it), turn the hand to `target_quat`
        (None: keep the current orientation command), and hold `gripper_cmd` (in [-1, 1])."""
        ...

    def step(self, n: int = 1) -> None:
        """Execute `n` low-level steps of the current phase (each: one controller update + one sim step)."""
        ...

    def reset(self) -> None:
        """Re-synchronise internal controller state after the simulation was reset."""
        ...


def clip_to_workspace(arm: Arm, pos: np.ndarray) -> np.ndarray:
    """`pos` (world frame, m) brought inside the arm's workspace box: the one clip a target gets."""
    return np.minimum(np.maximum(pos, arm.workspace_low), arm.workspace_high)
