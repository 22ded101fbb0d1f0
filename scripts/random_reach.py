"""How far uniformly random actions move the hand under each control of a task.

    python scripts/random_reach.py metaworld-drawer-close [--episodes 3] [--controls raw vices dmp primitives]

For each control: the hand's largest distance from where the episode started and the length of its
path, averaged over episodes (seeded resets, seeded action sampling). It is the reach an RL agent's
first, random episodes explore, which is what a sparse reward needs to find a first success.
"""

from __future__ import annotations

import argparse

import numpy as np

import raps


def random_reach(task: str, control: str, episodes: int, seed: int = 0) -> tuple[float, float]:
    env = raps.make(task, control=control)
    env.action_space.seed(seed)
    farthest, path = [], []
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        arm = env.unwrapped.arm
        start = previous = arm.ee_pos().copy()
        far = length = 0.0
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            position = arm.ee_pos().copy()
            length += float(np.linalg.norm(position - previous))
            far = max(far, float(np.linalg.norm(position - start)))
            previous = position
            done = terminated or truncated
        farthest.append(far)
        path.append(length)
    env.close()
    return float(np.mean(farthest)), float(np.mean(path))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("task")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--controls", nargs="+", default=["raw", "vices", "dmp", "primitives"])
    args = parser.parse_args()
    print("| control | largest distance from the start (m) | path length (m) |")
    print("|---|---|---|")
    for control in args.controls:
        far, length = random_reach(args.task, control, args.episodes)
        print(f"| {control} | {far:.3f} | {length:.2f} |")


if __name__ == "__main__":
    main()
