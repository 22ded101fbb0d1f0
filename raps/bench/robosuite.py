"""robosuite benchmarks.

`overhead`: OSC iterations (control steps) per second, side by side in one run on the same task, robot
and primitives: a primitive `env.step` (state obs) with the lean OSC (`controller="lean"`,
`raps.arms.lean_osc`), the same with robosuite's own controller (`controller="robosuite"`), and
robosuite's own `env.step` loop with that controller; interleaved, medians of the per-iteration times
over paired runs. Reported: each rate, the lean OSC's speed-up over robosuite's own loop (target >= 5)
and robosuite's controller through our env against robosuite's loop (target <= 1.25).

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


def _primitive_iteration_time(env, actions) -> float:
    """Seconds per OSC iteration of the primitive env.steps `actions` from a seed-0 reset."""
    env.reset(seed=0)
    t0 = time.perf_counter()
    n = sum(env.step(a)[4]["low_level_steps"] for a in actions)
    return (time.perf_counter() - t0) / n


def overhead(task_id: str = "robosuite-lift", robot: str = "Panda", repeats: int = 10, write: bool = True):
    lean = raps.make(task_id, obs="state", robot=robot, controller="lean")
    env = raps.make(task_id, obs="state", robot=robot, controller="robosuite")
    u = env.unwrapped
    rs_env = u.task.env
    steps = u.primitives[u.codec.index("push")].low_level_steps
    actions = [u.encode_action("push", 0.05), u.encode_action("pull", 0.05)]
    lean_t, env_t, rs_t = [], [], []
    for _ in range(repeats):
        lean_t.append(_primitive_iteration_time(lean, actions))
        env_t.append(_primitive_iteration_time(env, actions))
        env.reset(seed=0)
        rs_t.append(sum(_robosuite_loop(rs_env, steps, s) for s in (0.5, -0.5)) / (2 * steps))
    result = {
        "lean_steps_per_s": 1 / median(lean_t),
        "env_steps_per_s": 1 / median(env_t),
        "robosuite_steps_per_s": 1 / median(rs_t),
        "speedup": median(rs_t) / median(lean_t),
        "ratio": median(env_t) / median(rs_t),
    }
    lean.close()
    env.close()
    if write:
        append_report(
            f"robosuite control-loop speed ({task_id}, {robot}, OSC_POSITION at {rs_env.control_freq} Hz)",
            f"raps bench robosuite-overhead --task {task_id} --robot {robot}",
            [
                f"- primitive env.step (state obs), lean OSC: {result['lean_steps_per_s']:.0f} "
                "OSC iterations/s",
                f"- primitive env.step (state obs), robosuite's controller: {result['env_steps_per_s']:.0f} "
                "OSC iterations/s",
                f"- robosuite's own env.step, same controller: {result['robosuite_steps_per_s']:.0f} "
                "control steps/s",
                f"- lean OSC speed-up over robosuite's own loop (median of {repeats} interleaved runs): "
                f"**{result['speedup']:.2f}x** (target >= 5)",
                "- time per iteration, robosuite's controller through our env / robosuite's loop: "
                f"**{result['ratio']:.3f}** (target <= 1.25)",
                "- one iteration = one OSC goal + "
                f"{u.arm.substeps} simulator steps; robosuite's loop also updates its observables every "
                "step, ours read state only when an observation is due",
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
    controller: str | None = None,
) -> dict:
    """Success of the scripted solutions (one script per task, the same on every arm) over `seeds`
    randomized seeds, as an arm x task table: cross-robot transfer at the scripted level.
    `controller`: the arm controller (None: the suite's default)."""
    from raps.scripted import run_solution
    from raps.suites.robosuite import CONTROLLERS, ROBOTS

    robots = robots or ROBOTS
    table: dict[tuple[str, str], int] = {}
    for robot in robots:
        for task in tasks:
            env = raps.make(task, obs="state", robot=robot, controller=controller)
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
        used = controller or CONTROLLERS[0]
        append_report(
            f"robosuite scripted solutions across arms (seeds 0-{seeds - 1}, {used} controller)",
            f"raps bench robosuite-scripted --task {','.join(tasks)}",
            ["Same script per task on every arm, randomized initial states; successes / seeds.", "", *lines],
        )
    return {f"{r}/{t}": w for (r, t), w in table.items()}
