"""`raps eval`: load a run's latest checkpoint or best policy; report success, return, primitive usage.

The envs are rebuilt from the run's saved config, its primitive ablations (dummy, primitive_set)
included; a config saved before a field existed loads with that field's default."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from raps.runs import checkpoint_step, latest_checkpoint
from raps.train import config_from_json, derive


@dataclass
class EvalConfig:
    """Evaluate a trained run."""

    run: Path
    """Run directory written by `raps train`."""
    episodes: int = 20
    video: bool = False
    """Write an mp4 of the first episode to <run>/videos/."""
    task: str | None = None
    """Evaluate on another task id than the one trained on."""
    robot: str | None = None
    """robosuite: evaluate on another arm (zero-shot transfer)."""
    seed: int | None = None
    """Task seed for evaluation (default: the training seed)."""
    checkpoint: Literal["latest", "best"] = "latest"
    """latest: the last checkpoint; best: the policy of the run's best evaluation (SAC/PPO runs keep it
    in <run>/best)."""


def evaluate_run(ec: EvalConfig) -> dict:
    run = Path(ec.run)
    if not (run / "config.json").exists():
        raise ValueError(f"{run} is not a run directory (no config.json)")
    if ec.episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {ec.episodes}")
    if ec.checkpoint not in ("latest", "best"):
        raise ValueError(f"checkpoint={ec.checkpoint!r} is not allowed; choose 'latest' or 'best'")
    cfg = config_from_json(json.loads((run / "config.json").read_text()))
    ckpt, ckpt_name, ckpt_step = _policy_checkpoint(ec, run, cfg)
    if ec.seed is not None:  # the evaluation's task seed replaces the training's, placement included
        cfg = dataclasses.replace(cfg, seed=ec.seed, task_seed=None)
    cfg = dataclasses.replace(cfg, task=ec.task or cfg.task)
    derived = derive(cfg)
    env_kwargs = {} if ec.robot is None else {"robot": ec.robot}
    if cfg.algo == "dreamer":
        from raps.agents.dreamer.trainer import evaluate_checkpoint

        stats = evaluate_checkpoint(cfg, derived, ckpt, ec.episodes, ec.video, run, env_kwargs)
    else:
        from raps.agents.sb3.trainer import evaluate_checkpoint

        stats = evaluate_checkpoint(cfg, derived, ckpt, ec.episodes, ec.video, run, env_kwargs, ckpt_step)
    stats.update(
        {
            "run": str(run),
            "checkpoint": ckpt_name,
            "task": cfg.task,
            "robot": ec.robot,
            "seed": cfg.seed,
            "task_seed": cfg.task_seed,
            # The primitive ablations the run was trained (and is evaluated) with; absent in old configs.
            "dummy": cfg.dummy,
            "primitive_set": list(cfg.primitive_set) if cfg.primitive_set is not None else None,
        }
    )
    # One file per (task, robot, seed): evaluations with different settings never overwrite each other.
    suffix = (f"_{ec.robot}" if ec.robot else "") + (f"_seed{ec.seed}" if ec.seed is not None else "")
    suffix += "_best" if ec.checkpoint == "best" else ""
    out = run / f"eval_{cfg.task}{suffix}.json"
    out.write_text(json.dumps(stats, indent=2))
    print(
        f"{cfg.task} ({ckpt_name}, {ec.episodes} episodes): success {stats['success']:.2f}, "
        f"return {stats['return_mean']:.2f} +- {stats['return_std']:.2f}, "
        f"unique primitives/episode {stats['unique_per_episode']:.2f}"
    )
    print(
        "primitive calls: "
        + ", ".join(f"{k} {v}" for k, v in sorted(stats["usage"].items(), key=lambda kv: -kv[1]))
    )
    if "completed_tasks" in stats:  # multi-task: which subtasks the policy collects
        shares = ", ".join(f"{k} {v:.2f}" for k, v in stats["completed_tasks"].items()) or "none"
        print(f"subtasks completed (share of episodes): {shares}")
    return stats


def _policy_checkpoint(ec: EvalConfig, run: Path, cfg) -> tuple[Path, str, int]:
    """The directory of the policy to evaluate, its name in the report and its env step."""
    if ec.checkpoint == "best":
        if cfg.algo == "dreamer":
            raise ValueError("checkpoint='best' is kept for SAC and PPO runs; Dreamer runs have 'latest'")
        if not ((run / "best" / "model.zip").exists() and (run / "best" / "eval.json").exists()):
            raise ValueError(f"{run} has no best policy yet (it is saved at the first evaluation)")
        best = json.loads((run / "best" / "eval.json").read_text())
        return run / "best", f"best (step {best['step']})", int(best["step"])
    ckpt = latest_checkpoint(run)
    if ckpt is None:
        raise ValueError(f"{run} has no complete checkpoint yet")
    return ckpt, ckpt.name, checkpoint_step(ckpt)
