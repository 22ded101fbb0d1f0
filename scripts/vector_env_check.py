"""Run raps envs under Gymnasium's vector envs on every suite and print one line per task.

    MUJOCO_GL=egl .venv/bin/python scripts/vector_env_check.py [--episodes 3] [--num-envs 2] [--obs state]

Each task runs `--episodes` random-action episodes per sub-env twice: through
`gymnasium.make_vec("raps/<task>-v0", vectorization_mode="async")` and through an `AsyncVectorEnv`
built from `raps.make` calls (one task seed per sub-env). Pixel observations start the workers with
"spawn" (offscreen GL does not survive fork), state ones with Gymnasium's default. A line reports the
episodes finished, how many had a success, the mean return, the primitives used most and the stacked
`info["args"]` shape; an error is printed on the task's line instead of stopping the check.
"""

from __future__ import annotations

import argparse
from collections import Counter
from dataclasses import dataclass
from functools import partial

import gymnasium as gym
import numpy as np

import raps

TASKS = ("metaworld-drawer-close", "kitchen-microwave", "kitchen-multitask-1", "robosuite-lift")


@dataclass
class CheckConfig:
    tasks: tuple[str, ...] = TASKS
    episodes: int = 3
    num_envs: int = 2
    obs: str = "state"
    seed: int = 0

    @property
    def context(self) -> str | None:
        """Workers' start method: a fork after the parent rendered would hang in offscreen GL."""
        return None if self.obs == "state" else "spawn"


@dataclass
class Tally:
    episodes: int = 0
    successes: int = 0
    total_return: float = 0.0
    args_shape: tuple[int, ...] = ()
    usage: Counter | None = None

    def summary(self) -> str:
        top = ", ".join(f"{name} {n}" for name, n in self.usage.most_common(3))
        mean_return = self.total_return / max(self.episodes, 1)
        return (
            f"{self.episodes} episodes, {self.successes} successful, mean return {mean_return:.2f}, "
            f"args {self.args_shape}, top: {top}"
        )


def run(envs: gym.vector.VectorEnv, episodes: int, seed: int) -> Tally:
    """Random actions until every sub-env has finished `episodes` episodes (autoreset: next step)."""
    n = envs.num_envs
    envs.action_space.seed(seed)
    envs.reset(seed=seed)
    finished = np.zeros(n, dtype=int)
    succeeded = np.zeros(n, dtype=bool)  # success at any step of each sub-env's current episode
    returns = np.zeros(n)  # each sub-env's current episode return
    tally = Tally(usage=Counter())
    while finished.min() < episodes:
        _, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        returns += reward  # 0 on a sub-env's reset step
        if "args" not in info:  # every sub-env was resetting this step: reset infos are empty
            continue
        stepped = info["_success"]
        succeeded |= stepped & info["success"]
        tally.usage.update(info["primitive"][stepped].tolist())
        tally.args_shape = info["args"].shape
        done = terminated | truncated
        for i in np.flatnonzero(done & (finished < episodes)):
            finished[i] += 1
            tally.successes += int(succeeded[i])
            tally.total_return += float(returns[i])
        succeeded[done], returns[done] = False, 0.0
    tally.episodes = int(finished.sum())
    return tally


def check_task(task: str, cfg: CheckConfig) -> str:
    kwargs = {"obs": cfg.obs}
    vector_kwargs = {"context": cfg.context}
    builders = {
        "make_vec(async)": lambda: gym.make_vec(
            f"raps/{task}-v0",
            num_envs=cfg.num_envs,
            vectorization_mode="async",
            vector_kwargs=vector_kwargs,
            **kwargs,
        ),
        "AsyncVectorEnv": lambda: gym.vector.AsyncVectorEnv(
            [partial(raps.make, task, seed=cfg.seed + i, **kwargs) for i in range(cfg.num_envs)],
            **vector_kwargs,
        ),
    }
    parts = []
    for label, build in builders.items():
        envs = None
        try:
            envs = build()
            parts.append(f"{label}: {run(envs, cfg.episodes, cfg.seed).summary()}")
            envs.close()
        except Exception as e:  # report and go on with the next check
            parts.append(f"{label}: FAILED {type(e).__name__}: {e}")
            if envs is not None:
                envs.close(terminate=True)  # a failed step would make a plain close wait forever
    return f"{task:24s} {cfg.num_envs} envs | " + " | ".join(parts)


def parse_args() -> CheckConfig:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tasks", nargs="+", default=list(TASKS), help="task ids (raps.list_tasks())")
    p.add_argument("--episodes", type=int, default=3, help="episodes per sub-env")
    p.add_argument("--num-envs", type=int, default=2)
    p.add_argument("--obs", default="state", choices=["state", "pixels", "both"])
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    if a.episodes < 1 or a.num_envs < 1:
        p.error("--episodes and --num-envs must be positive")
    return CheckConfig(tuple(a.tasks), a.episodes, a.num_envs, a.obs, a.seed)


def main() -> None:
    cfg = parse_args()
    for task in cfg.tasks:
        print(check_task(task, cfg), flush=True)


if __name__ == "__main__":
    main()
