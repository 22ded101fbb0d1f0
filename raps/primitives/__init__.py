"""Primitive specs, the flat action codec and the executor, all robot-agnostic."""

from raps.primitives.codec import ActionCodec
from raps.primitives.executor import Outcome, execute, phase_targets, run_phase
from raps.primitives.library import (
    PRIMITIVE_NAMES,
    SHARED_PRIMITIVES,
    ArgKind,
    Phase,
    PrimitiveSpec,
    Twist,
    WorldTurn,
    build_specs,
)

__all__ = [
    "ActionCodec",
    "ArgKind",
    "Outcome",
    "PRIMITIVE_NAMES",
    "Phase",
    "PrimitiveSpec",
    "SHARED_PRIMITIVES",
    "Twist",
    "WorldTurn",
    "build_specs",
    "execute",
    "phase_targets",
    "run_phase",
]
