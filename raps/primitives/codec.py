"""The one place that owns the flat action layout: [K primitive scores | all primitives' args].

Everything is derived from the ordered spec list, so there are no hand-kept index tables.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from raps.primitives.library import PrimitiveSpec


class ActionCodec:
    """Maps between the flat Box(-1, 1, (K + A,)) action and (primitive name, physical args)."""

    def __init__(self, specs: list[PrimitiveSpec]):
        self.specs = list(specs)
        self.names = [s.name for s in self.specs]
        self._index = {n: i for i, n in enumerate(self.names)}
        self.num_primitives = len(self.specs)
        offsets = np.cumsum([0] + [s.num_args for s in self.specs]) + self.num_primitives
        self.arg_slices = [slice(int(a), int(b)) for a, b in zip(offsets[:-1], offsets[1:])]
        self.size = int(offsets[-1])
        self.space = spaces.Box(-1.0, 1.0, (self.size,), np.float32)

    def index(self, name: str) -> int:
        if name not in self._index:
            raise ValueError(f"unknown primitive {name!r}; this environment has {self.names}")
        return self._index[name]

    def encode(self, name: str, *args: float) -> np.ndarray:
        """Flat action choosing `name` with `args` in physical units; raises ValueError out of range."""
        i = self.index(name)
        spec = self.specs[i]
        if len(args) != spec.num_args:
            raise ValueError(f"{name} takes {spec.num_args} args {list(spec.arg_names)}, got {len(args)}")
        phys = np.asarray(args, dtype=np.float64)
        for k, (v, lo, hi) in enumerate(zip(phys, spec.low, spec.high)):
            if not np.isfinite(v) or v < lo - 1e-9 or v > hi + 1e-9:
                raise ValueError(f"{name}: arg {spec.arg_names[k]}={v} outside [{lo:g}, {hi:g}]")
        action = np.zeros(self.size, dtype=np.float32)
        action[: self.num_primitives] = -1.0
        action[i] = 1.0
        span = np.where(spec.high > spec.low, spec.high - spec.low, 1.0)
        action[self.arg_slices[i]] = np.clip(2.0 * (phys - spec.low) / span - 1.0, -1.0, 1.0)
        return action

    def validate(self, action) -> np.ndarray:
        """Checked float64 copy of `action`: right shape, finite, clipped to [-1, 1]."""
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"action cannot be converted to a float array: {e}") from None
        if a.shape != (self.size,):
            raise ValueError(f"action has shape {a.shape}, expected ({self.size},)")
        if not np.all(np.isfinite(a)):
            raise ValueError(
                f"action contains NaN or inf at indices {np.flatnonzero(~np.isfinite(a)).tolist()}"
            )
        return np.clip(a, -1.0, 1.0)

    def decode(self, action) -> tuple[str, np.ndarray]:
        """(name, physical args) for a flat action; the highest score picks the primitive."""
        a = self.validate(action)
        i = int(np.argmax(a[: self.num_primitives]))
        return self.names[i], self.args_of(i, a)

    def args_of(self, i: int, action: np.ndarray) -> np.ndarray:
        spec = self.specs[i]
        return spec.low + 0.5 * (action[self.arg_slices[i]] + 1.0) * (spec.high - spec.low)
