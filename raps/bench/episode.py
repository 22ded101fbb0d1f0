"""Episode wall-clock, primitives vs raw actions: measured in simulation, modelled on a real robot.

Simulation (measured): 64x64 pixels, a random policy, primitives (H=5) vs raw actions (the suite's raw
horizon: Meta-World 500, Kitchen 280), episodes interleaved on one task.

Real robot (modelled): `raps.bench.latency`, the paper's timing run as a latency model with named
parameters.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

import raps
from raps.bench.common import append_report, median
from raps.bench.latency import (
    PAPER_PRIMITIVE_EPISODE_S,
    PAPER_PROTOCOL,
    PAPER_RAW_EPISODE_S,
    EpisodeProtocol,
    RobotLatency,
    model_lines,
    round_trip_for_speedup,
    speedup,
)


def suite_protocol(env) -> tuple[EpisodeProtocol, float]:
    """A primitive env's own protocol (its primitives' mean low-level steps, uniform mix as a random
    policy draws them; its horizons; the low-level steps one raw action runs) and the simulated seconds
    one low-level step lasts (one `mj_step`, or one OSC iteration of `substeps` of them on robosuite)."""
    u = env.unwrapped
    task = u.task
    protocol = EpisodeProtocol(
        decisions=int(u.horizon),
        low_level_per_decision=float(np.mean([spec.low_level_steps for spec in u.primitives])),
        raw_steps=int(task.defaults.raw_horizon),
        low_level_per_raw_step=float(task.raw_low_level_steps),
    )
    low_level_step_s = float(task.model.opt.timestep) * getattr(task.arm, "substeps", 1)
    return protocol, low_level_step_s


def encoder_forward_seconds(repeats: int = 50) -> float | None:
    """Median wall-clock of one forward pass of the 64x64 conv encoder on one frame (None without torch)."""
    try:
        import torch
        from torch import nn
    except ImportError:
        return None
    torch.set_num_threads(1)
    layers, ch = [], 3
    for out in (32, 64, 128, 256):  # DreamerV2 depth 32, kernels 4, stride 2
        layers += [nn.Conv2d(ch, out, 4, 2), nn.ELU()]
        ch = out
    enc = nn.Sequential(*layers).eval()
    x = torch.zeros(1, 3, 64, 64)
    times = []
    with torch.no_grad():
        enc(x)
        for _ in range(repeats):
            t0 = time.perf_counter()
            enc(x)
            times.append(time.perf_counter() - t0)
    return median(times)


def _episode(env, rng) -> tuple[float, int, int]:
    env.reset(seed=0)
    t0 = time.perf_counter()
    decisions, low = 0, 0
    done = False
    while not done:
        _, _, te, tr, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        decisions += 1
        low += info["low_level_steps"]
        done = te or tr
    return time.perf_counter() - t0, decisions, low


def latency_flags(latency: RobotLatency) -> str:
    """The `raps bench episode` flags that give `latency` (those of its parameters not at the default)."""
    default = RobotLatency()
    return "".join(
        f" --{f.name.removesuffix('_s').replace('_', '-')}-ms {getattr(latency, f.name) * 1e3:g}"
        for f in dataclasses.fields(latency)
        if getattr(latency, f.name) != getattr(default, f.name)
    )


def run(
    task_id: str = "metaworld-drawer-close",
    episodes: int = 5,
    write: bool = True,
    robot: str | None = None,
    latency: RobotLatency | None = None,
) -> dict:
    """Measure the simulated episodes and model them on a robot with `latency` (default: the model's
    defaults, `raps.bench.latency.ASSUMPTIONS`)."""
    rng = np.random.default_rng(0)
    prim = raps.make(task_id, obs="pixels", control="primitives", robot=robot)
    raw = raps.make(task_id, obs="pixels", control="raw", robot=robot)
    p_runs, r_runs = [], []
    for _ in range(episodes):  # interleaved, so both see the same machine load
        p_runs.append(_episode(prim, rng))
        r_runs.append(_episode(raw, rng))
    p_s, r_s = median([r[0] for r in p_runs]), median([r[0] for r in r_runs])
    p_dec, r_dec = p_runs[0][1], r_runs[0][1]
    p_low, r_low = median([r[2] for r in p_runs]), median([r[2] for r in r_runs])
    ours, low_level_step_s = suite_protocol(prim)
    latency = latency or RobotLatency()
    paper_ratio = PAPER_RAW_EPISODE_S / PAPER_PRIMITIVE_EPISODE_S
    result = {
        "prim_s": p_s,
        "raw_s": r_s,
        "sim_ratio": r_s / p_s,
        "paper_protocol_ratio": speedup(latency, PAPER_PROTOCOL),
        "ours_ratio": speedup(latency.replace(control_period_s=low_level_step_s), ours),
        "round_trip_for_paper_s": round_trip_for_speedup(paper_ratio, latency),
    }
    if write:
        enc = encoder_forward_seconds()
        enc_txt = f"{enc * 1e3:.2f} ms (1 thread)" if enc is not None else "not measured (no torch)"
        on = f", {robot}" if robot else ""
        command = (
            f"raps bench robosuite-episode --task {task_id} --robot {robot}"
            if robot
            else (f"raps bench episode --task {task_id}")
        ) + latency_flags(latency)
        append_report(
            f"Episode cost: simulation measured, real robot modelled ({task_id}{on})",
            command,
            [
                f"- simulation, 64x64 pixels, random policy: primitives {p_dec} decisions, {p_low:.0f} "
                f"low-level steps, {p_s:.3f} s/episode; raw {r_dec} decisions, {r_low:.0f} low-level steps, "
                f"{r_s:.3f} s/episode; raw / primitives = **{r_s / p_s:.2f}x** (measured)",
                f"- encoder forward measured here: {enc_txt}",
                *model_lines(ours, low_level_step_s, latency),
            ],
        )
    return result
