"""Where a robosuite OSC iteration's time goes (docs/benchmarks.md, "robosuite: where an OSC iteration's
time goes"; issue 30, item 1).

robosuite's `env.step` runs, per simulator step, `sim.step1`, the robot's controllers (`_pre_action`),
`sim.step2` and the observables; then once per iteration the reward (`_post_action`) and the
observations. This script times (a) the whole `env.step`, (b) each of those parts with the same loop run
part by part, (c) MuJoCo alone (`mj_step1` + `mj_step2` at a fixed ctrl) and `mj_jacSite` + `mj_fullM`
(all an OSC step needs from MuJoCo), and with `--cprofile` prints cProfile's view of `env.step`.
The env is robosuite's own, built by the raps suite with the paper's settings (Lift at 40 Hz, Door's
largest delta 0.1 m), gripper open, a zero OSC delta: the controller does its full work at every step.

    python scripts/profile_robosuite_step.py --task lift --iterations 120
    python scripts/profile_robosuite_step.py --task door --iterations 80 --cprofile
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

import mujoco
import numpy as np

import raps

#: The per-simulator-step parts of robosuite's `env.step` loop, in its order.
PARTS = ("sim.step1", "_pre_action (controllers)", "sim.step2", "_update_observables")


def robosuite_env(task: str, robot: str):
    """robosuite's env as the raps suite builds it (its own controller: `controller="robosuite"`)."""
    env = raps.make(f"robosuite-{task}", obs="state", robot=robot, controller="robosuite")
    env.reset(seed=0)
    return env.unwrapped.task.env


def open_gripper_action(env) -> np.ndarray:
    action = np.zeros(env.action_dim)
    action[-1] = -1.0  # gripper open
    return action


def time_whole_step(env, iterations: int) -> float:
    action = open_gripper_action(env)
    start = time.perf_counter()
    for _ in range(iterations):
        env.step(action)
    return (time.perf_counter() - start) / iterations


def time_parts(env, iterations: int) -> tuple[dict[str, float], float, int]:
    """Seconds per iteration in each per-sim-step part, and in the once-per-iteration tail; sim steps per
    iteration. The loop is `MujocoEnv.step`'s body (robosuite 1.5, lite physics), part by part."""
    if not env.lite_physics:
        raise ValueError("this timing follows robosuite's lite-physics loop (sim.step1 / sim.step2)")
    action = open_gripper_action(env)
    substeps = int(env.control_timestep / env.model_timestep)
    totals = dict.fromkeys(PARTS, 0.0)
    tail = 0.0
    clock = time.perf_counter
    for _ in range(iterations):
        env.timestep += 1
        policy_step = True
        for _ in range(substeps):
            t0 = clock()
            env.sim.step1()
            t1 = clock()
            env._pre_action(action, policy_step)
            t2 = clock()
            env.sim.step2()
            t3 = clock()
            env._update_observables()
            t4 = clock()
            totals["sim.step1"] += t1 - t0
            totals["_pre_action (controllers)"] += t2 - t1
            totals["sim.step2"] += t3 - t2
            totals["_update_observables"] += t4 - t3
            policy_step = False
        env.cur_time += env.control_timestep
        t0 = clock()
        env._post_action(action)
        env._get_observations()
        tail += clock() - t0
    return {k: v / iterations for k, v in totals.items()}, tail / iterations, substeps


def time_mujoco_alone(env, steps: int) -> tuple[float, float]:
    """Seconds per `mj_step1` + `mj_step2` at the current ctrl, and per `mj_jacSite` + `mj_fullM`."""
    model, data = env.sim.model._model, env.sim.data._data
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step1(model, data)
        mujoco.mj_step2(model, data)
    physics = (time.perf_counter() - start) / steps
    site = env.robots[0].eef_site_id["right"]
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mass = np.zeros((model.nv, model.nv))
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        mujoco.mj_fullM(model, mass, data.qM)
    return physics, (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", choices=("lift", "door"), default="lift")
    parser.add_argument("--robot", default="Panda")
    parser.add_argument("--iterations", type=int, default=120, help="OSC iterations per timing")
    parser.add_argument("--cprofile", action="store_true", help="also print cProfile's top functions")
    args = parser.parse_args()
    if args.iterations < 1:
        parser.error(f"--iterations must be at least 1, got {args.iterations}")

    env = robosuite_env(args.task, args.robot)
    time_whole_step(env, 5)  # warm-up (numba's compiled functions, caches)
    whole = time_whole_step(env, args.iterations)
    parts, tail, substeps = time_parts(env, args.iterations)
    physics, jacobian = time_mujoco_alone(env, 1000)
    measured = sum(parts.values()) + tail

    head = f"robosuite {args.task} on the {args.robot}"
    print(f"{head}: {args.iterations} OSC iterations of {substeps} sim steps")
    print(f"whole env.step: {whole * 1e3:.2f} ms per iteration ({1 / whole:.0f} it/s)")
    print(f"{'part':<42} {'share':>7} {'us per sim step':>16}")
    for name, seconds in parts.items():
        print(f"{name:<42} {seconds / measured:>7.1%} {seconds / substeps * 1e6:>16.1f}")
    print(f"{'_post_action + _get_observations (once)':<42} {tail / measured:>7.1%}")
    print(f"MuJoCo alone, mj_step1 + mj_step2: {physics * 1e6:.1f} us per sim step")
    print(f"mj_jacSite + mj_fullM: {jacobian * 1e6:.1f} us")

    if args.cprofile:
        profiler = cProfile.Profile()
        action = open_gripper_action(env)
        profiler.enable()
        for _ in range(args.iterations):
            env.step(action)
        profiler.disable()
        out = io.StringIO()
        pstats.Stats(profiler, stream=out).sort_stats("cumulative").print_stats(25)
        print(out.getvalue())


if __name__ == "__main__":
    main()
