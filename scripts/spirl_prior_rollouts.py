"""The SPiRL prior's own behaviour: episodes of control="spirl" where every decision's skill is drawn
from the learned skill prior p(z | s) (no RL), and the share that succeed per task.

    python scripts/spirl_prior_rollouts.py PRIOR_DIR --tasks kitchen-slide-cabinet kitchen-microwave \
        kitchen-kettle --episodes 10 [--mean]

Episode i resets with seed i and `raps.scripted.start_options(i)` (the seeded hand offsets the scripted
tests and the datasets start from) and draws its skills from a generator seeded with [seed, i]. --mean
runs the prior's mean skill instead of a sample. Prints one JSON line per task.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

import raps
from raps.priors import load_prior
from raps.scripted import start_options


def rollouts(prior_dir: str, task: str, episodes: int, seed: int, mean: bool) -> dict:
    prior = load_prior(prior_dir)
    env = raps.make(task, control="spirl", prior=prior_dir, obs="state", seed=42)
    successes, cpu0, wall0 = [], time.process_time(), time.perf_counter()
    for i in range(episodes):
        rng = np.random.default_rng([seed, i])
        obs, _ = env.reset(seed=i, options=start_options(i))
        done, success = False, False
        while not done:
            with torch.no_grad():
                dist = prior.prior(torch.as_tensor(obs)[None])
            z = dist.mean[0].numpy()
            if not mean:
                z = z + dist.stddev[0].numpy() * rng.standard_normal(prior.latent_dim)
            # The control scales the agent's action by the latent bound: hand it z / bound.
            action = np.clip(z / prior.latent_bound, -1.0, 1.0).astype(np.float32)
            obs, _, terminated, truncated, info = env.step(action)
            success = success or bool(info["success"])
            done = terminated or truncated
        successes.append(success)
    env.close()
    return {
        "task": task,
        "episodes": episodes,
        "skills": "prior mean" if mean else "sampled from p(z|s)",
        "success_share": float(np.mean(successes)),
        "successes": [bool(s) for s in successes],
        "cpu_seconds": round(time.process_time() - cpu0, 1),
        "wall_seconds": round(time.perf_counter() - wall0, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("prior")
    parser.add_argument(
        "--tasks", nargs="+", default=["kitchen-slide-cabinet", "kitchen-microwave", "kitchen-kettle"]
    )
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--mean", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for task in args.tasks:
        print(json.dumps(rollouts(args.prior, task, args.episodes, args.seed, args.mean)), flush=True)


if __name__ == "__main__":
    main()
