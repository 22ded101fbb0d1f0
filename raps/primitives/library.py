"""The primitive library (Table 5 of the paper), written once against the `Arm` interface.

Every primitive is a short list of phases. A phase moves the end effector by a displacement (world
frame), optionally turns the hand, and sets a gripper command; it gets a share of the primitive's
low-level steps. Argument conventions (physical units):

* directional moves (`lift`, `drop`, `push`, `pull`, `shift_right`, `shift_left`): the name gives the
  direction (world +z, -z, +y, -y, +x, -x), the argument is the distance in metres, >= 0;
* offsets (`move_delta_ee_pose`, the x/y of the grasps): signed metres;
* angles: radians in [-pi, pi]; twists turn about the hand's own x / y axis;
* gripper amounts `d` in [0, 1]: `grasp(d)` commands +d (closing), `release(d)` commands -d (opening).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from raps.arms.rotations import axis_angle_quat, quat_mul, rpy_quat


class ArgKind(Enum):
    DISTANCE = "distance"  # [0, move_range] metres
    OFFSET = "offset"  # [-move_range, move_range] metres
    ANGLE = "angle"  # [-pi, pi] radians
    GRIP = "grip"  # [0, 1] gripper amount


@dataclass(frozen=True)
class Twist:
    """Turn the hand by `angle` (rad) about its own `axis` (hand frame)."""

    axis: tuple[float, float, float]
    angle: float

    def target(self, current: np.ndarray) -> np.ndarray:
        """The orientation this asks for, from the hand's `current` one (w, x, y, z)."""
        return quat_mul(current, axis_angle_quat(self.axis, self.angle))


@dataclass(frozen=True)
class WorldTurn:
    """Turn the hand by world-frame roll, pitch and yaw (rad; R = Rz(yaw) Ry(pitch) Rx(roll))."""

    roll: float
    pitch: float
    yaw: float

    def target(self, current: np.ndarray) -> np.ndarray:
        """The orientation this asks for, from the hand's `current` one (w, x, y, z)."""
        return quat_mul(rpy_quat(self.roll, self.pitch, self.yaw), current)


@dataclass(frozen=True)
class Phase:
    """One controller segment of a primitive."""

    delta_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: How the phase turns the hand (None: it keeps the current orientation command).
    rotation: Twist | WorldTurn | None = None
    #: Gripper command in [-1, 1]; None keeps the current one.
    gripper: float | None = None
    #: Share of the primitive's low-level steps.
    weight: float = 1.0
    #: Whether the phase only actuates the gripper (its early stop watches the fingers, not the pose).
    gripper_only: bool = False


@dataclass(frozen=True)
class PrimitiveSpec:
    """A primitive as the action space sees it: name, named args with physical bounds, step budget."""

    name: str
    arg_names: tuple[str, ...]
    arg_kinds: tuple[ArgKind, ...]
    low: np.ndarray = field(repr=False)
    high: np.ndarray = field(repr=False)
    low_level_steps: int
    description: str = ""

    @property
    def num_args(self) -> int:
        return len(self.arg_names)

    def phases(self, args: np.ndarray) -> list[Phase]:
        return _PLANNERS[self.name](np.asarray(args, dtype=np.float64))


def _grip(d):
    return [Phase(gripper=float(d), gripper_only=True)]


def _move(direction):
    direction = np.asarray(direction, dtype=np.float64)
    return lambda a: [Phase(delta_pos=tuple(direction * a[0]))]


def _move_delta(a):
    if len(a) == 3:
        return [Phase(delta_pos=tuple(a[:3]))]
    return [Phase(delta_pos=tuple(a[:3]), rotation=WorldTurn(*map(float, a[3:6])))]


def _twist(axis):
    return lambda a: [Phase(rotation=Twist(axis, float(a[0])))]


def _angled_forward_grasp(a):
    theta, x, y, d = a
    return [
        Phase(rotation=Twist((1.0, 0.0, 0.0), float(theta)), weight=0.25),
        Phase(delta_pos=(float(x), 0.0, 0.0), weight=0.25),
        Phase(delta_pos=(0.0, float(y), 0.0), weight=0.25),
        Phase(gripper=float(d), weight=0.25, gripper_only=True),
    ]


def _top_z_grasp(a):
    z, d = a
    return [
        Phase(delta_pos=(0.0, 0.0, -float(z)), weight=0.6),
        Phase(gripper=float(d), weight=0.4, gripper_only=True),
    ]


def _top_grasp(a):
    x, y, z, d = a
    return [
        Phase(delta_pos=(float(x), float(y), 0.0), weight=0.35),
        Phase(delta_pos=(0.0, 0.0, -float(z)), weight=0.35),
        Phase(gripper=float(d), weight=0.3, gripper_only=True),
    ]


DIST, OFFS, ANG, GRIP = ArgKind.DISTANCE, ArgKind.OFFSET, ArgKind.ANGLE, ArgKind.GRIP

#: name -> (arg names, arg kinds, description). Order here is the canonical primitive order.
PRIMITIVE_ARGS: dict[str, tuple[tuple[str, ...], tuple[ArgKind, ...], str]] = {
    "grasp": (("d",), (GRIP,), "close the gripper with command +d"),
    "release": (("d",), (GRIP,), "open the gripper with command -d"),
    "lift": (("z",), (DIST,), "move the end effector up (+z) by z"),
    "drop": (("z",), (DIST,), "move the end effector down (-z) by z"),
    "push": (("y",), (DIST,), "move the end effector along +y by y"),
    "pull": (("y",), (DIST,), "move the end effector along -y by y"),
    "shift_right": (("x",), (DIST,), "move the end effector along +x by x"),
    "shift_left": (("x",), (DIST,), "move the end effector along -x by x"),
    "move_delta_ee_pose": (("x", "y", "z"), (OFFS, OFFS, OFFS), "move the end effector by (x, y, z)"),
    "x_twist": (("theta",), (ANG,), "turn the hand about its own x axis by theta"),
    "y_twist": (("theta",), (ANG,), "turn the hand about its own y axis by theta"),
    "angled_forward_grasp": (
        ("theta", "x", "y", "d"),
        (ANG, OFFS, OFFS, GRIP),
        "x-twist by theta, move x, then y, then close with d",
    ),
    "top_z_grasp": (("z", "d"), (DIST, GRIP), "descend by z, then close with d"),
    "top_grasp": (("x", "y", "z", "d"), (OFFS, OFFS, DIST, GRIP), "move (x, y), descend z, close with d"),
}
SIX_DOF_DUMMY = (
    ("x", "y", "z", "roll", "pitch", "yaw"),
    (OFFS, OFFS, OFFS, ANG, ANG, ANG),
    "move the end effector by (x, y, z) and turn it by world roll-pitch-yaw",
)

_PLANNERS = {
    "grasp": lambda a: _grip(+a[0]),
    "release": lambda a: _grip(-a[0]),
    "lift": _move((0, 0, 1)),
    "drop": _move((0, 0, -1)),
    "push": _move((0, 1, 0)),
    "pull": _move((0, -1, 0)),
    "shift_right": _move((1, 0, 0)),
    "shift_left": _move((-1, 0, 0)),
    "move_delta_ee_pose": _move_delta,
    "x_twist": _twist((1.0, 0.0, 0.0)),
    "y_twist": _twist((0.0, 1.0, 0.0)),
    "angled_forward_grasp": _angled_forward_grasp,
    "top_z_grasp": _top_z_grasp,
    "top_grasp": _top_grasp,
}
PRIMITIVE_NAMES = tuple(PRIMITIVE_ARGS)
SHARED_PRIMITIVES = PRIMITIVE_NAMES[:9]


def arg_bounds(kind: ArgKind, move_range: float) -> tuple[float, float]:
    return {
        ArgKind.DISTANCE: (0.0, move_range),
        ArgKind.OFFSET: (-move_range, move_range),
        ArgKind.ANGLE: (-np.pi, np.pi),
        ArgKind.GRIP: (0.0, 1.0),
    }[kind]


def build_specs(
    names: list[str] | tuple[str, ...], steps: dict[str, int], move_range: float, dummy: str | None = "3dof"
) -> list[PrimitiveSpec]:
    """Specs for `names` (kept in canonical order) with one suite's step budgets and move range.

    `dummy`: "3dof" (position deltas, the paper's default), "6dof" (adds world roll-pitch-yaw), or
    None (drops `move_delta_ee_pose`).
    """
    unknown = [n for n in names if n not in PRIMITIVE_ARGS]
    if unknown:
        raise ValueError(f"unknown primitive(s) {unknown}; known: {list(PRIMITIVE_NAMES)}")
    if dummy not in ("3dof", "6dof", None):
        raise ValueError(f"dummy must be '3dof', '6dof' or None, got {dummy!r}")
    chosen = [n for n in PRIMITIVE_NAMES if n in set(names)]
    if dummy is None:
        chosen = [n for n in chosen if n != "move_delta_ee_pose"]
    if not chosen:
        raise ValueError("the primitive set is empty")
    unsupported = [n for n in chosen if n not in steps]
    if unsupported:
        raise ValueError(
            f"primitive(s) {unsupported} are not available in this suite; available: {sorted(steps)}"
        )
    specs = []
    for name in chosen:
        arg_names, kinds, desc = PRIMITIVE_ARGS[name]
        if name == "move_delta_ee_pose" and dummy == "6dof":
            arg_names, kinds, desc = SIX_DOF_DUMMY
        bounds = np.array([arg_bounds(k, move_range) for k in kinds], dtype=np.float64)
        specs.append(
            PrimitiveSpec(
                name, arg_names, kinds, bounds[:, 0].copy(), bounds[:, 1].copy(), int(steps[name]), desc
            )
        )
    return specs
