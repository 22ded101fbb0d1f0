"""Checkpoints: `<run>/checkpoints/step_<n>/`, the algorithm's files plus `counters.json`, which is
written last, so that a checkpoint with counters is complete; and the generator states that make a
resumed run draw what the uninterrupted one would have drawn."""

from __future__ import annotations

import json
import random
from collections.abc import Callable
from pathlib import Path

import numpy as np

COUNTERS = "counters.json"


def checkpoint_dir(run: Path, step: int) -> Path:
    return Path(run) / "checkpoints" / f"step_{step}"


def checkpoint_step(checkpoint: Path) -> int:
    """The env step a checkpoint directory (`step_<n>`) was taken at."""
    return int(Path(checkpoint).name.split("_")[1])


def complete_checkpoints(run: Path) -> list[Path]:
    """The run's complete checkpoints (those whose counters were written), by step."""
    ckpts = sorted((Path(run) / "checkpoints").glob("step_*"), key=checkpoint_step)
    return [c for c in ckpts if (c / COUNTERS).exists()]


def latest_checkpoint(run: Path) -> Path | None:
    """The run's last complete checkpoint, or None."""
    complete = complete_checkpoints(run)
    return complete[-1] if complete else None


def write_checkpoint(run: Path, step: int, write_files: Callable[[Path], dict], counters: dict) -> Path:
    """Create the step's checkpoint directory, let `write_files` fill it with the algorithm's files (it
    returns counters of its own to add), then write the counters: from then on the checkpoint counts."""
    path = checkpoint_dir(run, step)
    path.mkdir(parents=True, exist_ok=True)
    extra = write_files(path)
    # Written aside and renamed: a full disk or a kill mid-write leaves no partial counters.json that
    # would make the checkpoint look complete.
    tmp = path / (COUNTERS + ".tmp")
    tmp.write_text(json.dumps({**counters, **(extra or {})}))
    tmp.replace(path / COUNTERS)
    return path


def drop_superseded(run: Path, latest: Path, names: tuple[str, ...]) -> list[Path]:
    """Delete the files `names` (a learner's replay buffer: only a resume from that very checkpoint
    reads it, and resume starts from the latest) from every complete checkpoint before `latest`, once
    `latest` is complete. Policies and counters stay. A replay buffer is saved at its full preallocated
    size (~0.45 GB for SAC's 1M transitions of Kitchen state), so keeping one per checkpoint fills a disk
    within a sweep. Returns the deleted paths."""
    if not names or not (Path(latest) / COUNTERS).exists():
        return []
    step = checkpoint_step(latest)
    deleted = []
    for ckpt in complete_checkpoints(run):  # an interrupted write is not a checkpoint: left as found
        for name in names if checkpoint_step(ckpt) < step else ():
            if (ckpt / name).exists():
                (ckpt / name).unlink()
                deleted.append(ckpt / name)
    return deleted


def resume_file(checkpoint: Path, name: str) -> Path:
    """`checkpoint / name`, a file only the latest checkpoint keeps (`drop_superseded`); a clear error
    where it is gone."""
    path = Path(checkpoint) / name
    if not path.exists():
        raise FileNotFoundError(
            f"{checkpoint} has no {name}: only a run's latest checkpoint keeps it, so an exact resume "
            "continues from the latest one (was a later checkpoint deleted?)"
        )
    return path


def read_counters(checkpoint: Path) -> dict:
    return json.loads((Path(checkpoint) / COUNTERS).read_text())


def rng_state(action_space) -> dict:
    """The global generators a learner may draw from (torch, NumPy's, Python's) and an action space's."""
    import torch

    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
        "action_space": action_space.np_random.bit_generator.state,
    }


def set_rng_state(state: dict, action_space) -> None:
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    action_space.np_random.bit_generator.state = state["action_space"]
