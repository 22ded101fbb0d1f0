"""A trained run's policy as a source of `raps data collect --source policy`: the latest checkpoint of a
SAC or PPO run over primitives from state, acting deterministically (as `raps eval` does)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np


def run_config(run: Path):
    from raps.train import config_from_json

    run = Path(run)
    if not (run / "config.json").exists():
        raise ValueError(f"--policy {str(run)!r} is not a run directory (no config.json)")
    cfg = config_from_json(json.loads((run / "config.json").read_text()))
    problems = []
    if cfg.algo not in ("sac", "ppo"):
        problems.append(f"algo={cfg.algo!r} (allowed: 'sac', 'ppo')")
    if cfg.control != "primitives":
        problems.append(f"control={cfg.control!r} (allowed: 'primitives')")
    if cfg.obs != "state":
        problems.append(f"obs={cfg.obs!r} (allowed: 'state')")
    if cfg.primitive_set is not None or cfg.dummy != "3dof":
        problems.append("a primitive ablation (allowed: the default primitive set and dummy='3dof')")
    if cfg.algo == "sac" and cfg.sac.her:
        problems.append("sac.her=True (allowed: False)")
    if cfg.task.split("-", 1)[0] not in ("kitchen", "metaworld"):
        problems.append(f"task={cfg.task!r} (allowed: kitchen and metaworld tasks)")
    if problems:
        raise ValueError(f"--policy {str(run)!r} cannot be collected from: " + "; ".join(problems))
    return cfg


def load_policy(run: Path) -> tuple[Callable[[np.ndarray], np.ndarray], object]:
    """(observation -> flat primitive action, the run's config) for the run's latest checkpoint."""
    from raps.agents.sb3.models import algo_class
    from raps.runs import latest_checkpoint

    cfg = run_config(run)
    ckpt = latest_checkpoint(Path(run))
    if ckpt is None:
        raise ValueError(f"--policy {str(run)!r} has no complete checkpoint yet")
    model = algo_class(cfg.algo).load(ckpt / "model.zip", device="cpu")

    def act(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(np.asarray(obs, dtype=np.float32)[None], deterministic=True)
        return np.asarray(action[0], dtype=np.float64)

    return act, cfg
