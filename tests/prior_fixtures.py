"""Session fixtures of the prior tests (tests/test_priors.py, tests/test_parrot.py): one small real
dataset (8 scripted kitchen-slide-cabinet episodes, raw and primitive layouts, written by
`raps data collect`'s Python API) and one PARROT prior trained on it, made once per test process
(~20 CPU s together)."""

from __future__ import annotations

import os
from contextlib import contextmanager

import pytest

DATASET = "tests/slide-raw-v0"
TASK = "kitchen-slide-cabinet"


@contextmanager
def data_path_kept():
    """Keep MINARI_DATASETS_PATH as it was (the data commands set it for the process)."""
    before = os.environ.get("MINARI_DATASETS_PATH")
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def small_parrot(**changes):
    """A PARROT config that trains in seconds on the test dataset (narrower nets than the default)."""
    from raps.priors.parrot import Config

    base = dict(
        steps=1000,
        hidden=64,
        encoder_hidden=64,
        batch_size=128,
        learning_rate=1e-3,
        held_out=0.25,
        eval_every=500,
        checkpoint_every=500,
    )
    return Config(**{**base, **changes})


@pytest.fixture(scope="session")
def slide_data(tmp_path_factory):
    """(data path, dataset id) of the 8-episode slide-cabinet dataset."""
    from raps.data import Collect, collect

    root = tmp_path_factory.mktemp("prior-data")
    with data_path_kept():
        collect(Collect(task=TASK, episodes=8, layout="both", data_path=root, name="tests/slide"))
    return root, DATASET


@pytest.fixture(scope="session")
def parrot_dir(slide_data, tmp_path_factory):
    """A PARROT prior trained on `slide_data` (1,000 steps)."""
    from raps.priors import train_prior

    root, dataset = slide_data
    out = tmp_path_factory.mktemp("parrot") / "prior"
    with data_path_kept():
        train_prior("parrot", dataset, out, data_path=root, config=small_parrot())
    return out
