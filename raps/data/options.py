"""`raps data`'s flags (dataclasses, importable without minari, torch or a simulator)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import tyro

SOURCES = ("scripted", "plans", "policy")
LAYOUTS = ("both", "raw", "primitives")


@dataclass
class Collect:
    """Write offline datasets in Minari's format (raw-rate and primitive-rate layouts of one set of
    episodes)."""

    task: str = "kitchen-mixed"
    """Task id. kitchen-mixed: the seven Kitchen subtasks chained in random orders of 2-4 per episode
    (source scripted); else a task with a scripted solution, a planner solution, or the policy's task."""
    source: Literal["scripted", "plans", "policy"] = "scripted"
    """scripted: raps.scripted's primitive solutions; plans: the planner's committed solutions
    (--plans); policy: a trained run's rollouts (--policy)."""
    episodes: int = 10
    seed: int = 0
    """Episode i resets with seed + i (its start offset and argument noise come from it)."""
    layout: Literal["both", "raw", "primitives"] = "both"
    """raw: one row per raw control period; primitives: one row per decision; both: two datasets."""
    name: str | None = None
    """Dataset id stem (default raps/<task>/<source>); '-raw-v0' / '-primitives-v0' are appended."""
    data_path: Path | None = None
    """Where the datasets go (sets MINARI_DATASETS_PATH; default: minari's, ~/.minari/datasets)."""
    arg_noise: float = 0.05
    """Gaussian noise on each primitive argument, as a share of its range (0: none)."""
    start_radius: float = 0.03
    """Seeded start offset of the hand, up to this many m per axis (0: the scene's own start)."""
    policy: Path | None = None
    """A run directory written by raps train (--source policy); its latest checkpoint acts."""
    plans: Path | None = None
    """Directory of plan files (--source plans; default: the committed Meta-World solutions)."""
    task_seed: int = 42
    """The task seed (placement) of scripted episodes (plans and policies carry their own)."""
    pixels: bool = False
    """Also record the 64x64 camera frame: observations become a Dict of pixels and state."""


@dataclass
class Check:
    """Replay a raw-layout dataset's actions under control='raw' from each episode's recorded start and
    report the share of episodes that reproduce the subtasks their primitive episode completed."""

    dataset: Annotated[tyro.conf.Positional[str], tyro.conf.arg(metavar="ID")]
    """Dataset id (the raw layout, or a primitive layout whose raw twin exists)."""
    data_path: Path | None = None
    """Where the datasets are (sets MINARI_DATASETS_PATH)."""
    episodes: int | None = None
    """Check only the first N episodes."""


@dataclass
class Info:
    """A dataset's card: episodes, steps, success share, subtasks, source."""

    dataset: Annotated[tyro.conf.Positional[str], tyro.conf.arg(metavar="ID")]
    data_path: Path | None = None
    """Where the datasets are (sets MINARI_DATASETS_PATH)."""
