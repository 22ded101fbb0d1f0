"""Scripted primitive solutions of the paper's six Meta-World tasks.

Privileged simulator state (object and goal positions) only picks the primitives' arguments; the
motion is the ordinary primitive library through the ordinary action space. Each script is a
generator: it looks at the state, yields one flat action, and is resumed after the env stepped it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from raps.env import RapsEnv


class _Scene:
    """Privileged reads of a Meta-World task plus helpers that clamp args to the primitives' ranges."""

    def __init__(self, env: RapsEnv):
        self.env = env
        self.limit = env.task.defaults.move_range

    @property
    def ee(self) -> np.ndarray:
        return self.env.arm.ee_pos()

    @property
    def obj(self) -> np.ndarray:
        return self.env.task.state()[4:7].astype(np.float64)

    @property
    def goal(self) -> np.ndarray:
        return self.env.task.goal_pos().astype(np.float64)

    def goto(self, target) -> np.ndarray:
        """move_delta_ee_pose toward an absolute end-effector target (clamped to the arg range)."""
        delta = np.clip(np.asarray(target, dtype=np.float64) - self.ee, -self.limit, self.limit)
        return self.env.encode_action("move_delta_ee_pose", *delta)

    def top_grasp(self, target, grip: float = 1.0) -> np.ndarray:
        """Move above `target` in xy, descend to its height, close the gripper."""
        dx, dy = np.clip(np.asarray(target[:2]) - self.ee[:2], -self.limit, self.limit)
        dz = float(np.clip(self.ee[2] - target[2], 0.0, self.limit))
        return self.env.encode_action("top_grasp", dx, dy, dz, grip)

    def act(self, name: str, *args: float) -> np.ndarray:
        return self.env.encode_action(name, *args)


def drawer_close(env: RapsEnv) -> Iterator[np.ndarray]:
    s = _Scene(env)
    handle = s.obj
    # The hand starts above the open drawer: back off and up, drop in front of the handle, push it home.
    yield s.goto(handle + [0.0, -0.06, 0.12])
    yield s.goto(handle + [0.0, -0.06, -0.01])
    yield s.act("push", 0.25)


def hand_insert(env: RapsEnv) -> Iterator[np.ndarray]:
    s = _Scene(env)
    yield s.top_grasp(s.obj + [0.0, 0.0, -0.01])
    yield s.goto(np.r_[s.goal[:2], s.ee[2] + 0.05])
    yield s.goto(np.r_[s.goal[:2], s.goal[2] + 0.02])


def soccer(env: RapsEnv) -> Iterator[np.ndarray]:
    s = _Scene(env)
    ball, goal = s.obj, s.goal
    # The Sawyer's pads sit either side of the ball along y and are only 3 cm wide, so pushing the ball
    # lets it slide off sideways. Instead grip it low and drag it along the table into the goal; aim
    # past the goal centre, since the crossbar stops the wrist with the ball ~3 cm short of it.
    yield s.goto(np.r_[ball[:2], 0.1])
    yield s.goto(np.r_[ball[:2], 0.01])
    yield s.act("grasp", 1.0)
    yield s.goto(np.r_[goal[0], goal[1] + 0.05, 0.01])


def sweep_into(env: RapsEnv) -> Iterator[np.ndarray]:
    s = _Scene(env)
    yield s.top_grasp(s.obj + [0.0, 0.0, -0.01])
    yield s.goto(np.r_[s.goal[:2], s.ee[2] + 0.02])
    yield s.act("release", 1.0)


def assembly(env: RapsEnv) -> Iterator[np.ndarray]:
    s = _Scene(env)
    yield s.top_grasp(s.obj + [-0.02, 0.0, 0.0])
    yield s.act("lift", 0.15)
    peg = s.goal
    yield s.goto(np.r_[peg[:2] + [0.12, 0.0], peg[2] + 0.14])
    yield s.act("drop", 0.2)
    yield s.act("release", 1.0)


def disassemble(env: RapsEnv) -> Iterator[np.ndarray]:
    s = _Scene(env)
    # The wrench sits at a random yaw on its peg: grasp its handle 2.5 cm in from the end site, along
    # the handle (ring centre -> end site). The hand starts 0.35 m away, beyond one move's range.
    ring = env.task.data.body("RoundNut").xpos.copy()
    along = (s.obj - ring) * [1.0, 1.0, 0.0]
    grasp_at = s.obj - 0.025 * along / np.linalg.norm(along) + [0.0, 0.0, -0.01]
    yield s.goto(grasp_at + [0.0, 0.0, 0.1])
    yield s.top_grasp(grasp_at)
    yield s.act("lift", 0.25)


SOLUTIONS: dict[str, Callable[[RapsEnv], Iterator[np.ndarray]]] = {
    "metaworld-drawer-close": drawer_close,
    "metaworld-hand-insert": hand_insert,
    "metaworld-soccer": soccer,
    "metaworld-sweep-into": sweep_into,
    "metaworld-assembly": assembly,
    "metaworld-disassemble": disassemble,
}
