"""Record the hand-tuned VICES and DMP solutions of Meta-World drawer-close and Kitchen microwave
(`raps.scripted.skills`) as mp4s: they show that both skill-baseline action spaces can express a
solution.

    python scripts/skills_video.py --out skills_videos [--size 256] [--seed 0]

Writes <out>/<control>-<task>.mp4, played back in real time (30 frames per simulated second, taken
between low-level steps: inside a DMP decision, after each VICES action, repeated where an action
outlasts a frame), and prints each episode's success and number of actions.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import imageio.v2 as imageio

import raps
from raps.scripted.skills import PLANS, run_skill_solution

FPS = 30


def record(task_id: str, control: str, out: Path, size: int, seed: int) -> tuple[bool, int, Path]:
    env = raps.make(
        task_id, control=control, obs="state", seed=seed, render_mode="rgb_array", render_size=size
    )
    u = env.unwrapped
    step_seconds = float(u.task.model.opt.timestep)  # one low-level step is one mj_step here
    frames, clock = [env.render()], {"since_frame": 0.0}

    def on_step(steps: int) -> None:
        clock["since_frame"] += steps * step_seconds
        due = int(clock["since_frame"] * FPS)  # a VICES action can outlast a frame (Kitchen: 80 ms)
        if due:
            frames.extend([env.render()] * due)
            clock["since_frame"] -= due / FPS

    u.task.skill.on_step = on_step
    success, used = run_skill_solution(env, task_id)
    frames.append(env.render())
    path = out / f"{control}-{task_id}.mp4"
    imageio.mimwrite(path, frames, fps=FPS, macro_block_size=16)
    env.close()
    return success, used, path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("skills_videos"))
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for task_id in sorted(PLANS):
        for control in ("vices", "dmp"):
            success, used, path = record(task_id, control, args.out, args.size, args.seed)
            print(f"{control:5s} {task_id}: success {success} in {used} actions -> {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
