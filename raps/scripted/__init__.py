"""Scripted primitive solutions (privileged state picks the arguments; the motion is the ordinary
primitive library through the ordinary action space), one module per suite."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np


def solutions() -> dict[str, Callable[..., Iterator[np.ndarray]]]:
    """Task id -> scripted solution generator, over every suite."""
    from raps.scripted import kitchen, metaworld, robosuite

    return {**metaworld.SOLUTIONS, **kitchen.SOLUTIONS, **robosuite.SOLUTIONS}
