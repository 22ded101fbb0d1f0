"""The training loop every prior shares: a seeded torch generator for the batches, Adam, TensorBoard
events (`tb/`, as `raps train` writes them), held-out evaluation, checkpoints every N steps
(`checkpoints/step_<n>.pt`) and exact resume from the latest one, and the prior directory's files.

A method supplies its model (built deterministically from its seed), `loss(model, generator) -> dict`
(a training batch drawn with `generator` only; "loss" is minimised, the other entries are logged) and
`evaluate(model) -> dict` (held-out metrics, no random draws), and calls `fit`. Because every draw
comes from the saved generator and the model, optimizer and counters are restored, a run interrupted
at a checkpoint and resumed ends with the same weights and metrics as an uninterrupted one.

An existing prior directory is never overwritten: without resume `prepare_directory` refuses it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch

from raps.priors.base import FORMAT, IN_PROGRESS, MODEL_FILE, PRIOR_FILE

CHECKPOINTS = "checkpoints"
#: Checkpoints kept (the latest ones; older ones are removed once a newer one is complete).
KEEP_CHECKPOINTS = 2


@dataclass
class TrainingConfig:
    """The hyper-parameters of the loop itself; each method's `Config` extends it."""

    steps: int = 20_000
    """Gradient steps."""
    seed: int = 0
    """Seeds the model's initialisation, the batches and the held-out split."""
    batch_size: int = 256
    learning_rate: float = 1e-3
    held_out: float = 0.1
    """Share of the (used) episodes held out for evaluation."""
    log_every: int = 100
    eval_every: int = 1_000
    checkpoint_every: int = 1_000
    threads: int = 1
    """torch threads (one by default: the same kernels and sums on every run, so resume is exact)."""

    def check(self) -> None:
        for name in ("steps", "batch_size", "log_every", "eval_every", "checkpoint_every", "threads"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        if not (isinstance(self.learning_rate, (int, float)) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be a positive number, got {self.learning_rate!r}")
        if not (isinstance(self.held_out, (int, float)) and 0 < self.held_out < 1):
            raise ValueError(f"held_out must be a share in (0, 1), got {self.held_out!r}")


@dataclass(frozen=True)
class FitResult:
    out_dir: Path
    steps_done: int
    cpu_seconds: float
    wall_seconds: float
    held_out: dict


def prepare_directory(out_dir: Path, resume: bool) -> dict | None:
    """Check the output directory before any work: a new prior needs a missing or empty directory
    (returns None); resume needs a prior directory (returns its prior.json)."""
    out_dir = Path(out_dir)
    if resume:
        file = out_dir / PRIOR_FILE
        if not file.is_file():
            raise ValueError(f"--resume: {str(out_dir)!r} holds no {PRIOR_FILE} (no prior to continue)")
        return json.loads(file.read_text())
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise ValueError(
            f"{str(out_dir)!r} exists and is not empty; a prior is never written over: give --resume to "
            "continue the prior trained there, or another --out"
        )
    return None


def base_record(method: str, config, dataset, **dims) -> dict:
    """prior.json's common part; `dims`: state_dim, action_dim, latent_dim, latent_bound,
    steps_per_decision (and anything else the method records)."""
    from raps import machine

    return {
        "format": FORMAT,
        "method": method,
        "config": dataclasses.asdict(config),
        "dataset": dataset.record(),
        **dims,
        "seed": int(config.seed),
        "steps_done": 0,
        "commit": machine.source_commit(),
        "machine": machine.describe(),
        "kernels": machine.torch_record(),
    }


def write_json(path: Path, data: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=_plain))
    os.replace(tmp, path)


def _plain(x):
    if isinstance(x, Path):
        return str(x)
    if hasattr(x, "tolist"):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} has no JSON form")


def latest_checkpoint(out_dir: Path) -> Path | None:
    found = sorted((Path(out_dir) / CHECKPOINTS).glob("step_*.pt"), key=lambda p: int(p.stem[5:]))
    return found[-1] if found else None


def seeded_generator(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(int(seed))


def fit(
    out_dir: Path,
    config: TrainingConfig,
    model: torch.nn.Module,
    loss: Callable[[torch.nn.Module, torch.Generator], dict],
    evaluate: Callable[[torch.nn.Module], dict],
    record: dict,
    *,
    resume: bool = False,
    parameters=None,
    finish: Callable[[torch.nn.Module], dict] | None = None,
) -> FitResult:
    """Train `model` for `config.steps` gradient steps (see the module docstring); writes prior.json
    (from `record`) at the start, at each checkpoint and at the end, model.pt at the end. `finish(model)`
    returns the fields measured on the trained model (SPiRL's latent bound), written with the last record.

    Until that last write prior.json says `"in_progress": true`, and `read_info` refuses to hand such a
    prior to a control: a kill mid-training (or mid-resume, beside an earlier model.pt) never leaves a
    directory that loads as a finished prior."""
    out_dir = Path(out_dir)
    torch.set_num_threads(config.threads)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / CHECKPOINTS).mkdir(exist_ok=True)
    generator = seeded_generator(config.seed)
    optimizer = torch.optim.Adam(
        model.parameters() if parameters is None else parameters, config.learning_rate
    )
    step, cpu_before, wall_before = 0, 0.0, 0.0
    latest = latest_checkpoint(out_dir) if resume else None
    if latest is not None:
        saved = torch.load(latest, weights_only=False)
        model.load_state_dict(saved["model"])
        optimizer.load_state_dict(saved["optimizer"])
        generator.set_state(saved["generator"])
        step, cpu_before, wall_before = int(saved["step"]), float(saved["cpu_seconds"]), float(saved["wall"])
    record = {**record, "steps_done": step, IN_PROGRESS: True}
    write_json(out_dir / PRIOR_FILE, record)
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(out_dir / "tb"), purge_step=step if step else None)
    cpu0, wall0 = time.process_time(), time.perf_counter()

    def costs() -> tuple[float, float]:
        return cpu_before + time.process_time() - cpu0, wall_before + time.perf_counter() - wall0

    held: dict = {}
    try:
        while step < config.steps:
            model.train()
            out = loss(model, generator)
            optimizer.zero_grad(set_to_none=True)
            out["loss"].backward()
            optimizer.step()
            step += 1
            if step % config.log_every == 0:
                for key, value in out.items():
                    writer.add_scalar(f"train/{key}", float(torch.as_tensor(value).detach()), step)
            if step % config.eval_every == 0:
                held = _evaluate(model, evaluate)
                for key, value in held.items():
                    writer.add_scalar(f"held_out/{key}", float(value), step)
            if step % config.checkpoint_every == 0 or step == config.steps:
                cpu, wall = costs()
                _checkpoint(out_dir, model, optimizer, generator, step, cpu, wall)
                record = {**record, "steps_done": step, "cost": {"cpu_seconds": cpu, "wall_seconds": wall}}
                write_json(out_dir / PRIOR_FILE, record)
        held = _evaluate(model, evaluate)
        cpu, wall = costs()
    finally:
        writer.close()
    extra = _finish(model, finish)
    torch.save(model.state_dict(), out_dir / MODEL_FILE)
    record = {k: v for k, v in record.items() if k != IN_PROGRESS}
    record = {
        **record,
        **extra,
        "steps_done": step,
        "held_out": held,
        "cost": {"cpu_seconds": cpu, "wall_seconds": wall},
        "weights_sha256": weights_sha256(model.state_dict()),
    }
    write_json(out_dir / PRIOR_FILE, record)
    return FitResult(out_dir, step, cpu, wall, held)


def weights_sha256(state: dict) -> str:
    """sha256 over a state dict's tensors (name, dtype, shape and bytes, in name order): equal exactly
    when two trainings made the same prior, whatever the files' pickling or the run's timings."""
    from raps.machine import hash_tensors

    digest = hashlib.sha256()
    hash_tensors(digest, state)
    return digest.hexdigest()


def _finish(model: torch.nn.Module, finish) -> dict:
    if finish is None:
        return {}
    model.eval()
    with torch.no_grad():
        return dict(finish(model))


def _evaluate(model: torch.nn.Module, evaluate) -> dict:
    model.eval()
    with torch.no_grad():
        return {k: float(v) for k, v in evaluate(model).items()}


def _checkpoint(out_dir: Path, model, optimizer, generator, step: int, cpu: float, wall: float) -> None:
    folder = out_dir / CHECKPOINTS
    path = folder / f"step_{step}.pt"
    tmp = folder / f".step_{step}.pt.tmp"
    torch.save(
        {
            "model": model.state_dict(),
            "optimizer": optimizer.state_dict(),
            "generator": generator.get_state(),
            "step": step,
            "cpu_seconds": cpu,
            "wall": wall,
        },
        tmp,
    )
    os.replace(tmp, path)  # complete or absent: a kill mid-write leaves the previous one latest
    found = sorted(folder.glob("step_*.pt"), key=lambda p: int(p.stem[5:]))
    for old in found[:-KEEP_CHECKPOINTS]:
        old.unlink()


def init_seeded(seed: int, build: Callable[[], torch.nn.Module]) -> torch.nn.Module:
    """`build()` with torch's initialisers drawing from a generator seeded with `seed` (the global one
    is forked and restored: nothing outside sees the draws)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(seed))
        return build()


__all__ = [
    "FitResult",
    "TrainingConfig",
    "base_record",
    "fit",
    "init_seeded",
    "latest_checkpoint",
    "prepare_directory",
    "seeded_generator",
    "weights_sha256",
    "write_json",
]
