"""The z = 0 behaviour of a trained prior: its success share on Kitchen subtasks when the agent's latent
action is always 0 (PARROT: the flow's most likely action in each state; SPiRL: the prior's mean skill
is not what z = 0 means, so this is for PARROT priors mainly).

    python scripts/prior_rollouts.py PRIOR_DIR [--tasks kitchen-slide-cabinet kitchen-microwave ...]
        [--episodes 10] [--radius 0.03]

Episode i starts from the evaluation protocol's i-th seeded hand offset (`eval_starts=offsets`: the
same offsets every run and arm is evaluated from; Kitchen's own reset is deterministic, and a fixed z
from one start would repeat one episode) and ends at success or the horizon (280 raw periods).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import raps
from raps.agents.common import EVAL_START_SEED

TASKS = ("kitchen-slide-cabinet", "kitchen-microwave", "kitchen-kettle")


def rollouts(prior: str, task: str, episodes: int, radius: float) -> dict:
    control = json.load(open(f"{prior}/prior.json"))["method"]
    env = raps.make(task, control=control, prior=prior, obs="state", terminate_on_success=True)
    wins, steps = 0, []
    zero = np.zeros(env.action_space.shape, np.float32)
    for i in range(episodes):
        offset = np.random.default_rng([EVAL_START_SEED, i]).uniform(-radius, radius, 3)
        env.reset(seed=i, options={"start_offset": offset})
        decisions, done = 0, False
        while not done:
            *_, terminated, truncated, info = env.step(zero)
            decisions, done = decisions + 1, terminated or truncated
        wins += bool(info["success"])
        steps.append(decisions)
    env.close()
    return {"task": task, "successes": wins, "episodes": episodes, "decisions": steps}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("prior")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS))
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--radius", type=float, default=0.03)
    args = parser.parse_args()
    for task in args.tasks:
        cpu = time.process_time()
        row = rollouts(args.prior, task, args.episodes, args.radius)
        row["cpu_seconds"] = round(time.process_time() - cpu, 1)
        print(json.dumps(row))


if __name__ == "__main__":
    main()
