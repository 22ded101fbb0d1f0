"""Scripted primitive solutions of Kitchen subtasks (privileged site positions pick the args).

Done so far: slide-cabinet, light-switch and microwave. Kettle, hinge-cabinet and the two burners,
and the multi-task envs, are open (pushing a burner knob turns it < 0.1 rad; pulling the hinge door by
its handle opens it ~0.5 of the 1.15 rad needed).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from raps.env import RapsEnv


def _site(env: RapsEnv, name: str) -> np.ndarray:
    return env.task.data.site_xpos[env.task.model.site(name).id].copy()


def _goto(env: RapsEnv, target) -> np.ndarray:
    limit = env.task.defaults.move_range
    delta = np.clip(np.asarray(target, dtype=np.float64) - env.arm.ee_pos(), -limit, limit)
    return env.encode_action("move_delta_ee_pose", *delta)


def slide_cabinet(env: RapsEnv) -> Iterator[np.ndarray]:
    # Come up in front of the handle, step to its left side, then slide the door to the right.
    grip_at = _site(env, "slide_site") + [-0.06, -0.05, 0.0]
    yield _goto(env, grip_at + [0.0, -0.15, 0.0])
    yield _goto(env, grip_at)
    yield env.encode_action("shift_right", 0.4)


def light_switch(env: RapsEnv) -> Iterator[np.ndarray]:
    # Stand to the right of the switch and flick it to the left.
    push_at = _site(env, "light_site") + [0.06, -0.05, 0.0]
    yield _goto(env, push_at + [0.0, -0.15, 0.0])
    yield _goto(env, push_at)
    yield env.encode_action("shift_left", 0.25)


def microwave(env: RapsEnv) -> Iterator[np.ndarray]:
    # Grip the handle, then swing the door open along its arc (back and to the left).
    handle = _site(env, "microhandle_site")
    yield _goto(env, handle + [0.0, -0.15, 0.0])
    yield _goto(env, handle)
    yield env.encode_action("grasp", 1.0)
    yield env.encode_action("move_delta_ee_pose", -0.25, -0.25, 0.0)


SOLUTIONS: dict[str, Callable[[RapsEnv], Iterator[np.ndarray]]] = {
    "kitchen-slide-cabinet": slide_cabinet,
    "kitchen-light-switch": light_switch,
    "kitchen-microwave": microwave,
}
