"""Primitive overhead: a state-obs primitive `env.step` vs a bare loop doing the same mocap updates
and `mj_step` calls inline. Both run interleaved in one process; the ratio of medians is reported."""

from __future__ import annotations

import mujoco
import numpy as np

import raps
from raps.arms.mocap import smoothstep
from raps.bench.common import append_report, best_of, median


def bare_loop(task, steps: int, delta: np.ndarray, reach_fraction: float) -> None:
    """The minimum any implementation must do: plan the same smooth mocap path, then per step copy one
    waypoint into the mocap body and call mj_step."""
    model, data = task.model, task.data
    reach = max(1, int(round(reach_fraction * steps)))
    start = data.mocap_pos[0].copy()
    path = start + smoothstep(reach)[:, None] * delta
    for i in range(steps):
        if i < reach:
            data.mocap_pos[0] = path[i]
        mujoco.mj_step(model, data)


def run(
    task_id: str = "metaworld-drawer-close",
    repeats: int = 30,
    success_check_every: int = 50,
    write: bool = True,
) -> dict:
    env = raps.make(task_id, obs="state", success_check_every=success_check_every)
    u = env.unwrapped
    reach_fraction = u.arm.config.reach_fraction
    moves = [("push", 0.05), ("pull", 0.05)]  # back and forth keeps the hand in free space
    steps = u.primitives[u.codec.index("push")].low_level_steps
    actions = [u.encode_action(n, d) for n, d in moves]
    deltas = [np.array([0, d, 0.0]) for d in (0.05, -0.05)]
    env_times, bare_times = [], []
    for _ in range(repeats):
        env.reset(seed=0)
        env_times += best_of(lambda: [env.step(a) for a in actions], 1)
        env.reset(seed=0)
        bare_times += best_of(lambda: [bare_loop(u.task, steps, d, reach_fraction) for d in deltas], 1)
    ratio = median(env_times) / median(bare_times)
    per_step_env = median(env_times) / (2 * steps) * 1e6
    per_step_bare = median(bare_times) / (2 * steps) * 1e6
    result = {
        "ratio": ratio,
        "env_us_per_low_level_step": per_step_env,
        "bare_us_per_low_level_step": per_step_bare,
    }
    if write:
        append_report(
            f"Primitive overhead ({task_id}, success probe every {success_check_every} steps)",
            f"raps bench overhead --task {task_id} --success-check-every {success_check_every}",
            [
                f"- primitive env.step (state obs): {per_step_env:.1f} us per low-level step",
                f"- bare mocap + mj_step loop: {per_step_bare:.1f} us per low-level step",
                f"- ratio (median of {repeats} paired runs): **{ratio:.3f}** (target <= 1.25)",
            ],
        )
    return result
