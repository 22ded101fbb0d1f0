"""robosuite benchmarks.

`overhead`: OSC iterations (control steps) per second of a primitive `env.step` (state obs) against
robosuite's own `env.step` loop with the same controller, robot and task, on the same simulation,
interleaved; the ratio of the per-iteration medians is reported (target <= 1.25).

`episode`: per-episode wall-clock with 64x64 pixels and a random policy, primitives (H=5) vs raw OSC
actions (H=500), via `raps.bench.episode`.
"""

from __future__ import annotations

import time

import numpy as np

import raps
from raps.bench import episode as episode_bench
from raps.bench.common import append_report, median


def _robosuite_loop(rs_env, iterations: int, dy: float) -> float:
    """Seconds for `iterations` of robosuite's own env.step with a constant OSC action along y."""
    action = np.array([0.0, dy, 0.0, -1.0])
    t0 = time.perf_counter()
    for _ in range(iterations):
        rs_env.step(action)
    return time.perf_counter() - t0


def overhead(task_id: str = "robosuite-lift", robot: str = "Panda", repeats: int = 10, write: bool = True):
    env = raps.make(task_id, obs="state", robot=robot)
    u = env.unwrapped
    rs_env = u.task.env
    steps = u.primitives[u.codec.index("push")].low_level_steps
    actions = [u.encode_action("push", 0.05), u.encode_action("pull", 0.05)]
    env_t, rs_t = [], []
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = time.perf_counter()
        n = sum(env.step(a)[4]["low_level_steps"] for a in actions)
        env_t.append((time.perf_counter() - t0) / n)
        env.reset(seed=0)
        rs_t.append(sum(_robosuite_loop(rs_env, steps, s) for s in (0.5, -0.5)) / (2 * steps))
    ratio = median(env_t) / median(rs_t)
    result = {"ratio": ratio, "env_steps_per_s": 1 / median(env_t), "robosuite_steps_per_s": 1 / median(rs_t)}
    if write:
        append_report(
            f"robosuite control-loop overhead ({task_id}, {robot}, OSC_POSITION at {rs_env.control_freq} Hz)",
            f"raps bench robosuite-overhead --task {task_id} --robot {robot}",
            [
                f"- primitive env.step (state obs): {result['env_steps_per_s']:.0f} OSC iterations/s",
                f"- robosuite's own env.step, same controller: {result['robosuite_steps_per_s']:.0f} "
                "control steps/s",
                f"- ratio of time per iteration, primitive env / robosuite (median of {repeats} paired "
                "runs): "
                f"**{ratio:.3f}** (target <= 1.25)",
                "- one iteration = one OSC goal + "
                f"{u.arm.substeps} simulator steps; robosuite's loop also updates its observables every "
                "step, ours reads state only when an observation is due",
            ],
        )
    return result


def episode(task_id: str = "robosuite-lift", robot: str = "Panda", episodes: int = 3, write: bool = True):
    return episode_bench.run(task_id, episodes=episodes, write=write, robot=robot)


def scripted(
    tasks: tuple[str, ...] = ("robosuite-lift", "robosuite-door"),
    robots: tuple[str, ...] | None = None,
    seeds: int = 20,
    write: bool = True,
) -> dict:
    """Success of the scripted solutions (one script per task, the same on every arm) over `seeds`
    randomized seeds, as an arm x task table: cross-robot transfer at the scripted level."""
    from raps.scripted import run_solution
    from raps.suites.robosuite import ROBOTS

    robots = robots or ROBOTS
    table: dict[tuple[str, str], int] = {}
    for robot in robots:
        for task in tasks:
            env = raps.make(task, obs="state", robot=robot)
            wins = 0
            for seed in range(seeds):
                env.reset(seed=seed)
                wins += run_solution(env, task)[0]
            env.close()
            table[(robot, task)] = wins
            print(f"{robot:8s} {task:26s} {wins}/{seeds}", flush=True)
    if write:
        header = "| arm | " + " | ".join(tasks) + " |"
        lines = [header, "|---" * (len(tasks) + 1) + "|"]
        for robot in robots:
            lines.append(f"| {robot} | " + " | ".join(f"{table[(robot, t)]}/{seeds}" for t in tasks) + " |")
        append_report(
            f"robosuite scripted solutions across arms (seeds 0-{seeds - 1})",
            f"raps bench robosuite-scripted --task {','.join(tasks)}",
            ["Same script per task on every arm, randomized initial states; successes / seeds.", "", *lines],
        )
    return {f"{r}/{t}": w for (r, t), w in table.items()}
