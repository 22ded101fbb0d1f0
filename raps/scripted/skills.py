"""Hand-tuned (not learned) solutions over the skill-baseline action spaces, control="vices" and
control="dmp": they show that both can express a solution of Meta-World drawer-close and Kitchen
microwave.

Privileged state picks waypoints (the same ones the primitive scripts use); a closed-loop follower then
turns each into actions of the control mode: VICES steps toward the waypoint with fixed stiff,
critically damped gains (orientation, where it is in the action, servoed back to the reset
orientation); DMP decisions take the waypoint (within one decision's reach) as their goal, with zero
forcing weights. A waypoint is done once the hand is within its tolerance or its step budget is spent;
`("grip", cmd, steps)` holds the hand still while the gripper moves.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from raps.arms.impedance import rotation_error
from raps.env import RapsEnv


@dataclass(frozen=True)
class Waypoint:
    """Move the end effector to `target` (world, m) holding `gripper`; done within `tolerance` (m)."""

    target: np.ndarray
    gripper: float = -1.0
    tolerance: float = 0.01
    max_steps: int = 100


@dataclass(frozen=True)
class Grip:
    """Hold the hand where it is and command the gripper for `steps` actions."""

    command: float
    steps: int


#: VICES gains of the scripts: stiff (kp 300 s^-2, omega 17 rad/s) and critically damped.
SCRIPT_STIFFNESS, SCRIPT_DAMPING_RATIO = 1000.0, 1.0


class _Follower:
    """Turns waypoints into actions of the env's control mode ("vices" or "dmp")."""

    def __init__(self, env: RapsEnv):
        if env.control not in ("vices", "dmp"):
            raise ValueError(f"skill scripts need control='vices' or 'dmp', got {env.control!r}")
        self.env, self.layout = env, env.task.skill.layout
        self.start_quat = env.arm.ee_quat().copy()

    def action(self, target: np.ndarray, gripper: float) -> np.ndarray:
        delta = np.asarray(target, dtype=np.float64) - self.env.arm.ee_pos()
        if self.env.control == "dmp":
            return self.layout.encode(delta, None, gripper)
        turn = None
        if self.layout.rotation_step is not None:
            turn = rotation_error(self.start_quat, self.env.arm.ee_quat())
        return self.layout.encode(delta, SCRIPT_STIFFNESS, SCRIPT_DAMPING_RATIO, gripper, turn)


Plan = list[Waypoint | Grip]


def run_plan(env: RapsEnv, plan_for: Callable[[RapsEnv], Plan]) -> tuple[bool, int]:
    """Run a waypoint plan on a reset env until it ends, succeeds or the episode ends; returns (success
    at any step, actions used). `plan_for(env)` is called once, after the reset."""
    follow = _Follower(env)
    used, success, gripper = 0, False, -1.0
    for item in plan_for(env):
        budget = item.steps if isinstance(item, Grip) else item.max_steps
        hold = env.arm.ee_pos().copy()
        for _ in range(budget):
            if isinstance(item, Grip):
                gripper = item.command
                action = follow.action(hold, gripper)
            else:
                if np.linalg.norm(env.arm.ee_pos() - item.target) < item.tolerance:
                    break
                gripper = item.gripper
                action = follow.action(item.target, gripper)
            _, _, terminated, truncated, info = env.step(action)
            used += 1
            success = success or bool(info["success"])
            if success or terminated or truncated:
                return success, used
    return success, used


def drawer_close(env: RapsEnv) -> Plan:
    """Back off and up from the open drawer, drop in front of its handle, push it home (as the primitive
    script's three moves)."""
    handle = env.task.state()[4:7].astype(np.float64)
    return [
        Waypoint(handle + [0.0, -0.06, 0.12]),
        Waypoint(handle + [0.0, -0.06, -0.01]),
        Waypoint(handle + [0.0, 0.2, -0.01], max_steps=200),
    ]


def microwave(env: RapsEnv) -> Plan:
    """Come up in front of the handle, grip it, then swing the door open along the handle's arc about
    the door's (vertical) hinge, in steps of 0.15 rad to past the goal angle (-0.75 rad)."""
    data = env.task.data
    handle = data.site("microhandle_site").xpos.copy()
    hinge = data.joint("microwave").xanchor.copy()
    radius = float(np.linalg.norm((handle - hinge)[:2]))
    start = float(np.arctan2(*(handle - hinge)[1::-1]))
    arc = [
        Waypoint(
            np.r_[hinge[:2] + radius * np.array([np.cos(start + q), np.sin(start + q)]), handle[2]],
            gripper=1.0,
            tolerance=0.02,
            max_steps=40,
        )
        for q in (-0.15, -0.3, -0.45, -0.6, -0.75)
    ]
    return [Waypoint(handle + [0.0, -0.15, 0.0], tolerance=0.02), Waypoint(handle), Grip(1.0, 5), *arc]


#: Task id -> waypoint plan, for control="vices" and control="dmp" alike.
PLANS: dict[str, Callable[[RapsEnv], Plan]] = {
    "metaworld-drawer-close": drawer_close,
    "kitchen-microwave": microwave,
}


def run_skill_solution(env, task_id: str) -> tuple[bool, int]:
    """The scripted VICES / DMP solution of `task_id` on a reset env: (success, actions used)."""
    if task_id not in PLANS:
        raise ValueError(f"no scripted skill solution for {task_id!r}; available: {sorted(PLANS)}")
    return run_plan(env.unwrapped, PLANS[task_id])
