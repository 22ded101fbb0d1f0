"""Primitive specs, the flat action codec and the executor, all robot-agnostic."""

from raps.primitives.codec import ActionCodec
from raps.primitives.executor import Outcome, execute
from raps.primitives.library import (
    PRIMITIVE_NAMES,
    SHARED_PRIMITIVES,
    ArgKind,
    Phase,
    PrimitiveSpec,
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
    "build_specs",
    "execute",
]
