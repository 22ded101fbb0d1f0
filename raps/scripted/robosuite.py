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


#: Where the door script meets the lever: this far from the latch axis along the lever (m), and how far
#: it turns the lever down (rad). The latch frees the door once the lever is down ~1.25 rad.
LEVER_RADIUS, LEVER_TURN = 0.09, 1.5


def door(env: RapsEnv) -> Iterator[np.ndarray]:
    # The open gripper straddles the lever and its palm presses the lever down along the chord of its
    # arc until the latch is free; then the door-side finger hooks the lever and swings the door open
    # (+y: the hinge is the door's far edge, the handle comes towards the arm's side). No grasp: a
    # closed grip fights the lever's rotation, and how hard depends on the gripper's pads.
    axis, rot = env.task.latch_frame()
    r = LEVER_RADIUS
    on_lever = axis + rot @ [r, -0.10, 0.0]
    turned = axis + rot @ [r * np.cos(LEVER_TURN), -0.10, -r * np.sin(LEVER_TURN)]
    yield _goto(env, on_lever + [0.0, 0.0, 0.06])
    yield env.encode_action("drop", float(np.clip(env.arm.ee_pos()[2] - on_lever[2], 0.0, 0.3)))
    yield env.encode_action("move_delta_ee_pose", *(turned - on_lever))
    yield env.encode_action("push", 0.25)


def stack(env: RapsEnv) -> Iterator[np.ndarray]:
    # Lift's grasp on cube A, up, over cube B, let go just above it.
    cube = env.task.object_pos()
    yield _goto(env, np.r_[cube[:2], cube[2] + 0.1])
    depth = float(np.clip(env.arm.ee_pos()[2] - env.task.object_pos()[2], 0.0, env.task.defaults.move_range))
    yield env.encode_action("top_z_grasp", depth, 1.0)
    yield env.encode_action("lift", 0.1)
    # Cube A's centre ends 2 cm (its half size) + 2.5 cm (cube B's) + 1 cm above cube B's centre.
    held = env.arm.ee_pos() - env.task.object_pos()
    yield _goto(env, env.task.target_pos() + [0.0, 0.0, 0.055] + held)
    yield env.encode_action("release", 1.0)


def pick_place_can(env: RapsEnv) -> Iterator[np.ndarray]:
    # Lift's grasp on the can, then over the bin wall to above its quarter of bin 2 in two moves (the
    # bins are ~0.5 m apart, one move reaches 0.3 m), and let go.
    can = env.task.object_pos()
    yield _goto(env, np.r_[can[:2], can[2] + 0.1])
    depth = float(np.clip(env.arm.ee_pos()[2] - env.task.object_pos()[2], 0.0, env.task.defaults.move_range))
    yield env.encode_action("top_z_grasp", depth, 1.0)
    above = env.task.target_pos() + [0.0, 0.0, 0.2]
    yield _goto(env, np.r_[(env.arm.ee_pos()[:2] + above[:2]) / 2, above[2]])
    yield _goto(env, above)
    yield env.encode_action("release", 1.0)


SOLUTIONS: dict[str, Callable[[RapsEnv], Iterator[np.ndarray]]] = {
    "robosuite-lift": lift,
    "robosuite-door": door,
    "robosuite-stack": stack,
    "robosuite-pick-place-can": pick_place_can,
}
