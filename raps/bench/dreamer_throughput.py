"""Dreamer world-model update throughput (sequences/s) for the training batches (over primitives the
paper's 2500/H whole episodes of length H + 1, 500 x 6 for H = 5; over raw actions 50 x 50), from 64x64
pixels, on this machine; plus where an update's time goes (world model vs behaviour learning)."""

from __future__ import annotations

import time

import numpy as np
import torch

import raps
from raps.agents.dreamer.agent import Dreamer, DreamerConfig
from raps.bench.common import append_report

TASK = "metaworld-drawer-close"
PRIMITIVE_HORIZON = 5
RAW_HORIZON = 500


def batch_cases(cfg: DreamerConfig | None = None) -> list[tuple[str, bool, int, int]]:
    """(label, hybrid, sequences, length) of the timed batches: the trainer's, from
    DreamerConfig.batch_shape, on Meta-World's horizons."""
    cfg = cfg or DreamerConfig()
    cases = []
    for kind, hybrid, horizon in (("primitives", True, PRIMITIVE_HORIZON), ("raw", False, RAW_HORIZON)):
        sequences, length = cfg.batch_shape(hybrid, horizon)
        cases.append((f"{kind} ({sequences} x {length})", hybrid, sequences, length))
    return cases


def _agent(obs: str, hybrid: bool, cfg: DreamerConfig) -> Dreamer:
    env = raps.make(TASK, obs=obs, control="primitives" if hybrid else "raw")
    u = env.unwrapped
    prims = (u.codec.num_primitives, u.codec.arg_slices) if hybrid else None
    obs_dim = None if obs == "pixels" else env.observation_space.shape[0]
    return Dreamer(
        cfg,
        obs,
        obs_dim,
        env.action_space.shape[0],
        prims,
        0.8 if hybrid else 0.99,
        PRIMITIVE_HORIZON if hybrid else RAW_HORIZON,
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


def _table(results: dict) -> list[str]:
    lines = [
        "| batch | world-model update (s) | sequences/s | frames/s | behaviour update (s) |",
        "|---|---|---|---|---|",
    ]
    for name, r in results.items():
        beh_s = "-" if np.isnan(r["behaviour_s"]) else f"{r['behaviour_s']:.2f}"
        lines.append(
            f"| {name} | {r['world_model_s']:.2f} | {r['sequences_per_s']:.1f} | {r['frames_per_s']:.0f} | "
            f"{beh_s} |"
        )
    for name, r in results.items():
        if "speedup" in r:
            lines.append(f"- {name}: world-model update before / after = **{r['speedup']:.2f}x**")
    return lines


def run(
    obs: str = "pixels",
    repeats: int = 3,
    write: bool = True,
    compare: bool = False,
    cfg: DreamerConfig | None = None,
) -> dict:
    """compare: also time the code before the speed-up (the decoder's first transposed conv through
    ATen's conv path) on the same agent and batch, alternating the two variants update by update, so
    that a shared CPU's load falls on both alike. cfg: the agent's settings (default: the paper's)."""
    cfg = cfg or DreamerConfig()
    torch.manual_seed(0)
    results = {}
    variants = (("before", False), ("after", True)) if compare else (("after", True),)
    for name, hybrid, b, t in batch_cases(cfg):
        agent = _agent(obs, hybrid, cfg)
        batch = _batch(obs, b, t, agent._action_dim())
        agent.train_step(batch)  # warm-up
        wm: dict[str, list[float]] = {v: [] for v, _ in variants}
        beh = []
        for _ in range(repeats):
            for v, fast in variants:
                if obs == "pixels":
                    agent.decoder.first_as_matmul = fast
                t0 = time.perf_counter()
                _, post = agent.train_world_model(batch)
                t1 = time.perf_counter()
                wm[v].append(t1 - t0)
                if v == "after":
                    agent.train_behaviour(post)
                    beh.append(time.perf_counter() - t1)
        for v, _ in variants:
            key = name if v == "after" else f"{name}, before"
            results[key] = {
                "sequences_per_s": b / float(np.median(wm[v])),
                "frames_per_s": b * t / float(np.median(wm[v])),
                "world_model_s": float(np.median(wm[v])),
                "behaviour_s": float(np.median(beh)) if v == "after" else float("nan"),
            }
        if compare:
            before = results[f"{name}, before"]["world_model_s"]
            results[name]["speedup"] = before / results[name]["world_model_s"]
    lines = _table(results)
    threads = torch.get_num_threads()
    lines.append(f"- torch {torch.__version__}, {threads} threads, obs={obs}, median of {repeats}")
    if write:
        cmd = f"raps bench dreamer-throughput --obs {obs}" + (" --compare" if compare else "")
        title = f"Dreamer update throughput ({obs})" + (", before/after" if compare else "")
        append_report(title, cmd, lines)
    return results
