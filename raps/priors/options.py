"""`raps prior`'s flags (dataclasses, importable without torch or minari)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import tyro


@dataclass
class Train:
    """Train a behaviour prior (SPiRL-CL or PARROT) on a raw-layout dataset of raps data collect; it
    is saved in --out (prior.json, model.pt, checkpoints, TensorBoard events)."""

    method: Literal["parrot", "spirl"]
    """parrot: a state-conditioned normalizing flow over raw actions (control=parrot); spirl: a skill
    VAE over 10-step chunks with a learned skill prior (control=spirl)."""
    out: Path
    """The prior's directory: new (or empty), or with --resume one to continue."""
    dataset: str | None = None
    """Dataset id (raw layout), e.g. raps/kitchen-mixed/scripted-raw-v0; with --resume: the saved one."""
    data_path: Path | None = None
    """Where the datasets are (sets MINARI_DATASETS_PATH; default minari's, ~/.minari/datasets)."""
    steps: int | None = None
    """Gradient steps (default: the method's; with --resume the saved target, or more)."""
    seed: int | None = None
    """Seeds the model, the batches and the held-out split (default 0; with --resume the saved one)."""
    resume: bool = False
    """Continue the prior in --out from its latest checkpoint (exactly as an uninterrupted run)."""


@dataclass
class Info:
    """A saved prior's facts: method, dataset, sizes, steps, held-out metrics, training cost."""

    prior: Annotated[tyro.conf.Positional[Path], tyro.conf.arg(metavar="DIR")]
