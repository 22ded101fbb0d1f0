"""Dreamer world-model update throughput (sequences/s) for the primitive batch (2500/H sequences of
length H + 1) and the raw batch (50 x 50), from 64x64 pixels, on this machine; plus where an update's
time goes (world model vs behaviour learning)."""

from __future__ import annotations

import time

import numpy as np
import torch

import raps
from raps.agents.dreamer.agent import Dreamer, DreamerConfig
from raps.bench.common import append_report


def _agent(obs: str, hybrid: bool, horizon: int) -> Dreamer:
    env = raps.make("metaworld-drawer-close", obs=obs, control="primitives" if hybrid else "raw")
    u = env.unwrapped
    prims = (u.codec.num_primitives, u.codec.arg_slices) if hybrid else None
    obs_dim = None if obs == "pixels" else env.observation_space.shape[0]
    return Dreamer(
        DreamerConfig(),
        obs,
        obs_dim,
        env.action_space.shape[0],
        prims,
        0.8 if hybrid else 0.99,
        horizon,
        "cpu",
        0,
    )


def _batch(obs: str, b: int, t: int, a_dim: int, obs_dim: int = 39) -> dict:
    rng = np.random.default_rng(0)
    o = (
        rng.integers(0, 255, (b, t, 64, 64, 3), dtype=np.uint8)
        if obs == "pixels"
        else rng.normal(size=(b, t, obs_dim)).astype(np.float32)
    )
    return {
        "obs": torch.as_tensor(o),
        "action": torch.as_tensor(rng.uniform(-1, 1, (b, t, a_dim)).astype(np.float32)),
        "reward": torch.zeros(b, t),
        "discount": torch.ones(b, t),
    }


def run(obs: str = "pixels", repeats: int = 3, write: bool = True) -> dict:
    torch.manual_seed(0)
    results = {}
    for name, hybrid, b, t, a_dim in (
        ("primitives (417 x 6)", True, 417, 6, 25),
        ("raw (50 x 50)", False, 50, 50, 4),
    ):
        agent = _agent(obs, hybrid, 5 if hybrid else 500)
        batch = _batch(obs, b, t, a_dim)
        agent.train_step(batch)  # warm-up
        wm, beh = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            _, post = agent.train_world_model(batch)
            t1 = time.perf_counter()
            agent.train_behaviour(post)
            wm.append(t1 - t0)
            beh.append(time.perf_counter() - t1)
        results[name] = {
            "sequences_per_s": b / float(np.median(wm)),
            "frames_per_s": b * t / float(np.median(wm)),
            "world_model_s": float(np.median(wm)),
            "behaviour_s": float(np.median(beh)),
        }
    lines = [
        "| batch | world-model update (s) | sequences/s | frames/s | behaviour update (s) |",
        "|---|---|---|---|---|",
    ]
    for name, r in results.items():
        lines.append(
            f"| {name} | {r['world_model_s']:.2f} | {r['sequences_per_s']:.1f} | {r['frames_per_s']:.0f} | "
            f"{r['behaviour_s']:.2f} |"
        )
    lines.append(f"- torch {torch.__version__}, {torch.get_num_threads()} threads, obs={obs}")
    if write:
        append_report(
            f"Dreamer update throughput ({obs})", f"raps bench dreamer-throughput --obs {obs}", lines
        )
    return results
