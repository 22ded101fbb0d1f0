"""Scripted primitive solutions (privileged state picks the arguments; the motion is the ordinary
primitive library through the ordinary action space), one module per suite."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np


def solutions() -> dict[str, Callable[..., Iterator[np.ndarray]]]:
    """Task id -> scripted solution generator, over every suite."""
    from raps.scripted import kitchen, metaworld, robosuite

    return {**metaworld.SOLUTIONS, **kitchen.SOLUTIONS, **robosuite.SOLUTIONS}


def start_options(seed: int, radius: float = 0.03) -> dict:
    """Reset options that start an episode from a seeded random hand offset of up to `radius` m per axis
    (the reset option start_offset). Kitchen and Meta-World reset deterministically, so seeds alone would
    replay one episode; the scripted tests start each seed from its own hand position instead:
    `env.reset(seed=seed, options=start_options(seed))`."""
    return {"start_offset": np.random.default_rng(seed).uniform(-radius, radius, 3)}
