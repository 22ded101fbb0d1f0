"""Scripted primitive solutions of the Kitchen tasks (privileged site positions pick the args).

Each subtask takes 2-4 primitives; the multi-task scripts chain them with a short retreat in between,
so the hand leaves one fixture before it travels to the next. As the paper notes, success is a joint
distance, so pushing is allowed where a person would grasp: the kettle is pushed across the stove top
and the burner dials are turned by sweeping a finger across their bar. The scene resets deterministically
(as in D4RL), so the tests start each seed from its own hand offset (`raps.scripted.start_options`).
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


def _travel(env: RapsEnv, target) -> Iterator[np.ndarray]:
    """Straight moves to `target`: one, or two where it is further than one move can reach."""
    if np.max(np.abs(np.asarray(target) - env.arm.ee_pos())) > env.task.defaults.move_range:
        yield _goto(env, (np.asarray(target) + env.arm.ee_pos()) / 2)
    yield _goto(env, target)


#: How far in front of a fixture (along -y) the hand lines up before it moves in.
APPROACH = 0.15


def slide_cabinet(env: RapsEnv) -> Iterator[np.ndarray]:
    # Come up in front of the handle, step to its left side, then slide the door to the right.
    grip_at = _site(env, "slide_site") + [-0.06, -0.05, 0.0]
    yield from _travel(env, grip_at + [0.0, -APPROACH, 0.0])
    yield _goto(env, grip_at)
    yield env.encode_action("shift_right", 0.4)


def light_switch(env: RapsEnv) -> Iterator[np.ndarray]:
    # Stand to the right of the switch and flick it to the left.
    push_at = _site(env, "light_site") + [0.06, -0.05, 0.0]
    yield from _travel(env, push_at + [0.0, -APPROACH, 0.0])
    yield _goto(env, push_at)
    yield env.encode_action("shift_left", 0.25)


def microwave(env: RapsEnv) -> Iterator[np.ndarray]:
    # Grip the handle, then swing the door open along its arc (back and to the left).
    handle = _site(env, "microhandle_site")
    yield from _travel(env, handle + [0.0, -APPROACH, 0.0])
    yield _goto(env, handle)
    yield env.encode_action("grasp", 1.0)
    yield env.encode_action("move_delta_ee_pose", -0.25, -0.25, 0.0)


def hinge_cabinet(env: RapsEnv) -> Iterator[np.ndarray]:
    # The right door opens towards the robot about its right edge. Gripping its round handle slips, so
    # push the handle towards the hinge (it stands off the door, so this turns the door a little), then
    # keep sweeping right and back along the opening door until it is almost square to the cabinet.
    beside_handle = _site(env, "hinge_site2") + [-0.05, 0.0, 0.0]
    yield from _travel(env, beside_handle + [0.0, -APPROACH, 0.0])
    yield _goto(env, beside_handle)
    yield env.encode_action("move_delta_ee_pose", 0.15, -0.05, 0.0)
    yield env.encode_action("move_delta_ee_pose", 0.35, -0.2, 0.0)


def _burner(knob_site: str) -> Callable[[RapsEnv], Iterator[np.ndarray]]:
    def solve(env: RapsEnv) -> Iterator[np.ndarray]:
        # The dial's bar stands upright between the open fingers; sweeping right with the fingers 4 cm
        # above its centre pushes its top over, turning the dial about 1 rad (goal 0.92).
        above_centre = _site(env, knob_site) + [0.0, -0.005, 0.04]
        yield from _travel(env, above_centre + [0.0, -APPROACH, 0.0])
        yield _goto(env, above_centre)
        yield env.encode_action("shift_right", 0.18)

    return solve


top_left_burner = _burner("knob4_site")
bottom_left_burner = _burner("knob2_site")


def kettle(env: RapsEnv) -> Iterator[np.ndarray]:
    # Push the kettle from its front, low on its body, across the stove top onto the back-left burner.
    body = _site(env, "kettle_site")
    yield from _travel(env, [body[0] + 0.03, 0.15, 1.68])
    yield env.encode_action("push", 0.38)


def back_off(env: RapsEnv) -> Iterator[np.ndarray]:
    yield env.encode_action("pull", APPROACH)


def let_go(env: RapsEnv) -> Iterator[np.ndarray]:
    yield env.encode_action("release", 1.0)


def _chain(*parts: Callable[[RapsEnv], Iterator[np.ndarray]]) -> Callable[[RapsEnv], Iterator[np.ndarray]]:
    def solve(env: RapsEnv) -> Iterator[np.ndarray]:
        for part in parts:
            yield from part(env)

    return solve


SOLUTIONS: dict[str, Callable[[RapsEnv], Iterator[np.ndarray]]] = {
    "kitchen-slide-cabinet": slide_cabinet,
    "kitchen-light-switch": light_switch,
    "kitchen-microwave": microwave,
    "kitchen-hinge-cabinet": hinge_cabinet,
    "kitchen-top-left-burner": top_left_burner,
    "kitchen-bottom-left-burner": bottom_left_burner,
    "kitchen-kettle": kettle,
    # Multi-task: a subtask stays counted once reached, so the hand only backs off where the next
    # approach would otherwise sweep through a fixture. Doors open last, so no move crosses one.
    "kitchen-multitask-1": _chain(light_switch, top_left_burner, back_off, microwave, let_go, kettle),
    "kitchen-multitask-2": _chain(light_switch, bottom_left_burner, slide_cabinet, back_off, hinge_cabinet),
}
