"""Scripted primitive solutions of robosuite Lift and Door: one script for every robot.

Privileged simulator state (the cube, the door handle) only picks the primitives' arguments; the motion
is the ordinary primitive library through the ordinary action space, on whatever arm `robot=` chose.
Each script is a generator like the Meta-World ones (`raps.scripted.metaworld`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from raps.env import RapsEnv


def _goto(env: RapsEnv, target) -> np.ndarray:
    """move_delta_ee_pose toward an absolute end-effector target (clamped to the arg range)."""
    limit = env.task.defaults.move_range
    delta = np.clip(np.asarray(target, dtype=np.float64) - env.arm.ee_pos(), -limit, limit)
    return env.encode_action("move_delta_ee_pose", *delta)


def lift(env: RapsEnv) -> Iterator[np.ndarray]:
    # Above the cube, straight down onto it and close, then up.
    cube = env.task.object_pos()
    yield _goto(env, np.r_[cube[:2], cube[2] + 0.1])
    cube = env.task.object_pos()
    depth = float(np.clip(env.arm.ee_pos()[2] - cube[2], 0.0, env.task.defaults.move_range))
    yield env.encode_action("top_z_grasp", depth, 1.0)
    yield env.encode_action("lift", 0.15)


def door(env: RapsEnv) -> Iterator[np.ndarray]:
    handle = env.task.object_pos()
    yield _goto(env, handle + [0.0, 0.0, 0.05])
    yield _goto(env, handle + [0.0, 0.0, -0.05])
    yield env.encode_action("shift_left", 0.2)


SOLUTIONS: dict[str, Callable[[RapsEnv], Iterator[np.ndarray]]] = {
    "robosuite-lift": lift,
    "robosuite-door": door,
}
