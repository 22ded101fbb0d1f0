"""`stop_tolerance`: low-level steps and final pose error of the early stop vs the fixed horizon, on
the same random primitive sequence (moves only, so the error is a position error)."""

from __future__ import annotations

import numpy as np

import raps
from raps.bench.common import append_report

MOVES = ("lift", "drop", "push", "pull", "shift_right", "shift_left", "move_delta_ee_pose")


def _measure(task_id: str, tol: float | None, plan) -> tuple[float, float, float]:
    env = raps.make(task_id, obs="state", stop_tolerance=tol)
    steps, errors = [], []
    for episode in plan:
        env.reset(seed=0)
        for name, args in episode:
            _, _, _, _, info = env.step(env.unwrapped.encode_action(name, *args))
            steps.append(info["low_level_steps"])
            errors.append(info["pos_error"])
    return float(np.mean(steps)), float(np.mean(errors)) * 1e3, float(np.percentile(errors, 95)) * 1e3


def run(
    task_id: str = "metaworld-reach", episodes: int = 10, tolerances=(0.01, 0.005, 0.002), write: bool = True
) -> dict:
    env = raps.make(task_id, obs="state")
    specs = {s.name: s for s in env.unwrapped.primitives}
    rng = np.random.default_rng(0)
    plan = []
    for _ in range(episodes):
        episode = []
        for _ in range(5):
            spec = specs[MOVES[rng.integers(len(MOVES))]]
            episode.append((spec.name, rng.uniform(spec.low, spec.high) * 0.5))  # stay inside the workspace
        plan.append(episode)
    rows = {None: _measure(task_id, None, plan)}
    for tol in tolerances:
        rows[tol] = _measure(task_id, tol, plan)
    base_steps = rows[None][0]
    lines = [
        "| stop_tolerance | mean low-level steps | steps vs fixed | mean final error (mm) | p95 error (mm) |",
        "|---|---|---|---|---|",
    ]
    for tol, (steps, err, p95) in rows.items():
        label = "None (fixed 300)" if tol is None else f"{tol * 1e3:g} mm"
        lines.append(f"| {label} | {steps:.0f} | {steps / base_steps:.2f} | {err:.2f} | {p95:.2f} |")
    if write:
        append_report(
            f"stop_tolerance vs fixed horizon ({task_id}, {episodes}x5 random moves)",
            f"raps bench stop-tolerance --task {task_id}",
            lines,
        )
    return {str(k): v for k, v in rows.items()}
