"""`raps eval`: load a run's latest checkpoint and report success, return and primitive usage."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from raps.train import config_from_json, derive, latest_checkpoint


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


def evaluate_run(ec: EvalConfig) -> dict:
    run = Path(ec.run)
    if not (run / "config.json").exists():
        raise ValueError(f"{run} is not a run directory (no config.json)")
    if ec.episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {ec.episodes}")
    ckpt = latest_checkpoint(run)
    if ckpt is None:
        raise ValueError(f"{run} has no complete checkpoint yet")
    cfg = config_from_json(json.loads((run / "config.json").read_text()))
    if ec.seed is not None:  # the evaluation's task seed replaces the training's, placement included
        cfg = dataclasses.replace(cfg, seed=ec.seed, task_seed=None)
    cfg = dataclasses.replace(cfg, task=ec.task or cfg.task)
    derived = derive(cfg)
    env_kwargs = {} if ec.robot is None else {"robot": ec.robot}
    if cfg.algo == "dreamer":
        from raps.agents.dreamer.trainer import evaluate_checkpoint

        stats = evaluate_checkpoint(cfg, derived, ckpt, ec.episodes, ec.video, run, env_kwargs)
    else:
        from raps.agents.sb3_trainer import algo_class, evaluate, make_vec_env

        venv = make_vec_env(cfg, derived, 1, cfg.seed, **env_kwargs)
        model = algo_class(cfg.algo).load(ckpt / "model.zip", env=venv, device=derived.device)
        stats = evaluate(model, venv, ec.episodes)
        venv.close()
        if ec.video:
            from raps.agents.sb3_trainer import write_video

            write_video(model, cfg, derived, run, int(ckpt.name.split("_")[1]))
    stats.update(
        {"run": str(run), "checkpoint": ckpt.name, "task": cfg.task, "robot": ec.robot, "seed": cfg.seed}
    )
    # One file per (task, robot, seed): evaluations with different settings never overwrite each other.
    suffix = (f"_{ec.robot}" if ec.robot else "") + (f"_seed{ec.seed}" if ec.seed is not None else "")
    out = run / f"eval_{cfg.task}{suffix}.json"
    out.write_text(json.dumps(stats, indent=2))
    print(
        f"{cfg.task} ({ckpt.name}, {ec.episodes} episodes): success {stats['success']:.2f}, "
        f"return {stats['return_mean']:.2f} +- {stats['return_std']:.2f}, "
        f"unique primitives/episode {stats['unique_per_episode']:.2f}"
    )
    print(
        "primitive calls: "
        + ", ".join(f"{k} {v}" for k, v in sorted(stats["usage"].items(), key=lambda kv: -kv[1]))
    )
    return stats
