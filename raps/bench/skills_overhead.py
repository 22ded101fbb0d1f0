"""Skill-baseline overhead: time per low-level step of control="vices" and control="dmp" vs the raw
control loop of the same suite (state observations, uniformly random actions from one seeded generator).

A low-level step is the suite's: one `mj_step` on Meta-World and Kitchen, one OSC iteration on
robosuite. Raw control pays its own suite's native step (Meta-World's `env.step`, Kitchen's mocap
update, robosuite's OSC); VICES adds an operational-space controller update at every simulator step
(Jacobian, mass matrix, two small solves) on the mocap arms, and robosuite's own variable-impedance OSC
on robosuite; DMP adds one rollout per decision and one servo update per low-level step. The three
modes run interleaved, episode chunks of about the same number of low-level steps each; the ratio of
medians is reported.
"""

from __future__ import annotations

import numpy as np

import raps
from raps.bench.common import append_report, best_of, median

DEFAULT_TASKS = ("metaworld-drawer-close", "kitchen-microwave", "robosuite-lift")
MODES = ("raw", "vices", "dmp")
#: Low-level steps per timed chunk and mode.
LOW_LEVEL_STEPS = 1000


def _chunk(env, rng: np.random.Generator, low_level_steps: int):
    """Actions for about `low_level_steps` low-level steps of `env` (drawn before timing)."""
    per_action = env.unwrapped._low_level.low_level_steps
    n = max(1, low_level_steps // per_action)
    return [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(n)], n * per_action


def measure(task_id: str, repeats: int = 5, low_level_steps: int = LOW_LEVEL_STEPS) -> dict[str, float]:
    """Microseconds per low-level step of each mode (median over `repeats` interleaved chunks)."""
    envs = {mode: raps.make(task_id, control=mode, obs="state") for mode in MODES}
    rng = np.random.default_rng(0)
    times: dict[str, list[float]] = {mode: [] for mode in MODES}
    for _ in range(repeats):
        for mode, env in envs.items():
            actions, steps = _chunk(env, rng, low_level_steps)
            env.reset(seed=0)
            (seconds,) = best_of(lambda env=env, actions=actions: [env.step(a) for a in actions], 1)
            times[mode].append(seconds / steps * 1e6)
    for env in envs.values():
        env.close()
    return {mode: median(t) for mode, t in times.items()}


def run(tasks: tuple[str, ...] = DEFAULT_TASKS, repeats: int = 5, write: bool = True) -> dict:
    results = {task: measure(task, repeats) for task in tasks}
    lines = [
        "| task | raw us / low-level step | vices | dmp | vices / raw | dmp / raw |",
        "|---|---|---|---|---|---|",
    ]
    for task, r in results.items():
        lines.append(
            f"| {task} | {r['raw']:.1f} | {r['vices']:.1f} | {r['dmp']:.1f} | "
            f"**{r['vices'] / r['raw']:.2f}** | **{r['dmp'] / r['raw']:.2f}** |"
        )
    lines.append(
        f"\n(state observations, random actions, median of {repeats} interleaved chunks of "
        f"~{LOW_LEVEL_STEPS} low-level steps per mode; a low-level step is one mj_step on Meta-World "
        "and Kitchen, one OSC iteration on robosuite)"
    )
    if write:
        append_report(
            "Skill-baseline overhead (VICES, DMP vs raw control)", "raps bench skills-overhead", lines
        )
    return results
