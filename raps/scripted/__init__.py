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


def run_solution(env, task_id: str) -> tuple[bool, int, list[str]]:
    """Run the scripted solution on a reset env; returns (success at any step, primitives used, names)."""
    scripted = solutions()
    if task_id not in scripted:
        raise ValueError(f"no scripted solution for {task_id!r}; available: {sorted(scripted)}")
    u = env.unwrapped
    success, used, names = False, 0, []
    for action in scripted[task_id](u):
        _, _, terminated, truncated, info = env.step(action)
        used += 1
        names.append(info["primitive"])
        success = success or info["success"]
        if terminated or truncated:
            break
    return success, used, names
