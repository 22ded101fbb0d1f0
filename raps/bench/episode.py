"""Episode cost with 64x64 pixels and a random policy: primitives (H=5) vs raw actions (the suite's raw
horizon: Meta-World 500, Kitchen 280), in simulation, plus the same with a per-decision latency model
for a real robot: one measured forward pass of the paper's conv encoder (DreamerV2's 4-layer 64x64
encoder) and a fixed command round trip."""

from __future__ import annotations

import time

import numpy as np

import raps
from raps.bench.common import append_report, median

#: Command round trip of a real arm driver per decision (seconds); the paper's xArm6 raw episodes
#: (16.49 s / 500 steps = 33 ms per step) bound it from above.
ROUND_TRIP_S = 0.02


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


def run(
    task_id: str = "metaworld-drawer-close", episodes: int = 5, write: bool = True, robot: str | None = None
) -> dict:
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
    enc = encoder_forward_seconds()
    latency = (enc or 0.0) + ROUND_TRIP_S
    p_real, r_real = p_s + p_dec * latency, r_s + r_dec * latency
    result = {
        "prim_s": p_s,
        "raw_s": r_s,
        "sim_ratio": r_s / p_s,
        "latency_s": latency,
        "real_ratio": r_real / p_real,
    }
    if write:
        enc_txt = f"{enc * 1e3:.2f} ms (measured, 1 thread)" if enc is not None else "not measured (no torch)"
        on = f", {robot}" if robot else ""
        command = (
            f"raps bench robosuite-episode --task {task_id} --robot {robot}"
            if robot
            else (f"raps bench episode --task {task_id}")
        )
        append_report(
            f"Episode cost, 64x64 pixels, random policy ({task_id}{on})",
            command,
            [
                f"- primitives: {p_dec} decisions, {p_low:.0f} low-level steps, {p_s:.3f} s/episode",
                f"- raw: {r_dec} decisions, {r_low:.0f} low-level steps, {r_s:.3f} s/episode",
                f"- simulation only: raw / primitives = **{r_s / p_s:.2f}x**",
                f"- latency model per decision: encoder forward {enc_txt} + {ROUND_TRIP_S * 1e3:.0f} ms "
                f"command round trip",
                f"- with latency: primitives {p_real:.2f} s, raw {r_real:.2f} s per episode: "
                f"**{r_real / p_real:.1f}x** (paper, real xArm6: 16.49 s vs 0.51 s = 32x)",
            ],
        )
    return result
