"""Pieces both trainers share: evaluation summaries, their metrics.csv columns and eval videos."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np


def video_env_kwargs(control: str) -> dict:
    """Env options for an eval-video episode: 256x256 frames, every 10th low-level step of a primitive."""
    return {
        "render_mode": "rgb_array_list",
        "render_size": 256,
        "record_every": 10 if control == "primitives" else 1,
    }


def summarize(episodes: list[tuple[float, bool, list[str]]]) -> dict:
    """(return, success, primitives used) per episode -> mean/std return, success rate, usage analytics."""
    returns = [r for r, _, _ in episodes]
    usage = Counter(name for _, _, used in episodes for name in used)
    return {
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "success": float(np.mean([s for _, s, _ in episodes])),
        "usage": dict(usage),
        "unique_per_episode": float(np.mean([len(set(used)) for _, _, used in episodes])),
        "episodes": len(episodes),
    }


def eval_usage_row(stats: dict, names: list[str]) -> dict:
    """metrics.csv columns of one evaluation's primitive usage (`summarize` output): the mean number of
    unique primitives per episode and each primitive's calls summed over the evaluation's episodes."""
    row = {"eval_unique_primitives": stats["unique_per_episode"]}
    row.update({f"eval_usage_{name}": int(stats["usage"].get(name, 0)) for name in names})
    return row


def eval_usage_tag(column: str) -> str:
    """TensorBoard tag of an eval usage column: eval_usage/<name>, eval_usage/unique_primitives."""
    return "eval_usage/" + column.removeprefix("eval_usage_").removeprefix("eval_")


def save_video(frames: list, run: Path, step: int, success: float) -> Path:
    import imageio.v2 as imageio

    (run / "videos").mkdir(exist_ok=True)
    path = run / "videos" / f"eval_step_{step}.mp4"
    imageio.mimwrite(path, frames, fps=30, macro_block_size=16)
    print(f"eval video: {path} (success {success:.0f})")
    return path
