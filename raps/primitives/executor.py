"""Runs one primitive on an `Arm`: splits its step budget over its phases, turns each phase into an
absolute target clipped to the workspace (the one place a primitive's target is clipped; the arm does
not clip again), probes task success at a fixed interval, and optionally stops a phase early."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from raps.arms.base import Arm, clip_to_workspace
from raps.arms.rotations import quat_angle
from raps.primitives.library import Phase, PrimitiveSpec

#: The early-stop test runs every this many low-level steps (it reads poses, which costs more than a step).
STOP_CHECK_EVERY = 5
#: Rotation tolerance per metre of position tolerance: 1 cm <-> ~5.7 degrees.
ANGLE_TOL_PER_METRE = 10.0


@dataclass
class Outcome:
    low_level_steps: int
    success: bool
    #: Distance (m) between the end effector and the last phase's clipped target at the end.
    final_pos_error: float


def split_steps(total: int, weights: list[float]) -> list[int]:
    w = np.asarray(weights, dtype=np.float64)
    counts = np.floor(total * w / w.sum()).astype(int)
    counts[-1] += total - counts.sum()
    return [max(1, int(c)) for c in counts]


def phase_targets(arm: Arm, phase: Phase) -> tuple[np.ndarray, np.ndarray | None, float]:
    """What `phase` asks of `arm` from its current state: the end-effector target (absolute, world frame,
    clipped to the workspace), the hand orientation (None: keep it) and the gripper command."""
    goal = clip_to_workspace(arm, arm.ee_pos() + np.asarray(phase.delta_pos))
    quat = None if phase.rotation is None else phase.rotation.target(arm.ee_quat())
    grip = arm.gripper_cmd if phase.gripper is None else phase.gripper
    return goal, quat, grip


def run_phase(arm: Arm, phase: Phase, steps: int) -> None:
    """Run `phase` on `arm` for `steps` low-level steps, with no probes and no early stop (e.g. the
    hand's move before an episode, `RapsEnv.reset`'s start_offset)."""
    goal, quat, grip = phase_targets(arm, phase)
    arm.start_phase(goal, quat, grip, steps)
    arm.step(steps)


def execute(
    arm: Arm,
    spec: PrimitiveSpec,
    args: np.ndarray,
    *,
    success_probe: Callable[[], bool],
    probe_every: int = 50,
    stop_tolerance: float | None = None,
    on_step: Callable[[int], None] | None = None,
) -> Outcome:
    """Execute `spec(args)` on `arm`. `success_probe` is called every `probe_every` steps and after the
    last one until it first returns True. `on_step(k)` (if given) runs after every low-level step."""
    phases = spec.phases(args)
    budgets = split_steps(spec.low_level_steps, [p.weight for p in phases])
    executed, success, pos_err = 0, False, 0.0
    for phase, budget in zip(phases, budgets):
        goal, quat, grip = phase_targets(arm, phase)
        arm.start_phase(goal, quat, grip, budget)
        last_opening = arm.gripper()
        # Step in chunks up to the next event (probe, early-stop check, frame), so the arm can run
        # its inner loop without returning to Python bookkeeping every step.
        stride = 1 if on_step is not None else budget
        # A twist swings the fingertips about the hand, so only a phase that translates has a position
        # target (the 6-DOF dummy's phase has both).
        translates = bool(np.any(np.asarray(phase.delta_pos) != 0)) or quat is None
        i, next_check = 0, STOP_CHECK_EVERY
        while i < budget:
            chunk = min(stride, budget - i)
            if not success:
                chunk = min(chunk, probe_every - executed % probe_every)
            if stop_tolerance is not None:
                chunk = min(chunk, next_check - i)  # chunks end at every check, whatever cuts them
            arm.step(chunk)
            i += chunk
            executed += chunk
            if on_step is not None:
                on_step(executed)
            if not success and executed % probe_every == 0:
                success = success_probe()
            if stop_tolerance is not None and i == next_check:
                next_check += STOP_CHECK_EVERY
                if phase.gripper_only:
                    opening = arm.gripper()
                    if i >= 2 * STOP_CHECK_EVERY and abs(opening - last_opening) < stop_tolerance:
                        break
                    last_opening = opening
                elif _pose_reached(arm, goal if translates else None, quat, stop_tolerance):
                    break
        pos_err = float(np.linalg.norm(arm.ee_pos() - goal)) if translates else 0.0
    if not success:
        success = success_probe()
    return Outcome(executed, bool(success), pos_err)


def _pose_reached(arm: Arm, goal: np.ndarray | None, quat: np.ndarray | None, tol: float) -> bool:
    """Within `tol` of the position target (if any) and within the matching angle of the orientation
    target (if any)."""
    if quat is not None and not quat_angle(arm.ee_quat(), quat) < ANGLE_TOL_PER_METRE * tol:
        return False
    return goal is None or float(np.linalg.norm(arm.ee_pos() - goal)) < tol
