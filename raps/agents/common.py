"""Pieces both trainers share: the config's envs (with exploring starts), the run recorder they are
given, evaluation summaries and eval videos."""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

import gymnasium as gym
import numpy as np

from raps.agents.config import DUMMIES, Derived, TrainConfig, primitive_names
from raps.runs import RunRecorder, Schedule

#: The seed of evaluation starts (`eval_start_offsets`): one fixed stream, so that episode i of every
#: evaluation of every run starts from the same hand offset.
EVAL_START_SEED = 26


def video_env_kwargs(control: str) -> dict:
    """Env options for an eval-video episode: 256x256 frames, every 10th low-level step of a primitive."""
    return {
        "render_mode": "rgb_array_list",
        "render_size": 256,
        "record_every": 10 if control == "primitives" else 1,
    }


def summarize(
    episodes: list[tuple[float, bool, list[str]]], completed: list[list[str]] | None = None
) -> dict:
    """(return, success, primitives used) per episode -> mean/std return, success rate, usage analytics.

    `completed`: multi-task only, each episode's completed subtasks (its last `info["completed_tasks"]`);
    when given (non-empty), adds "completed_tasks": the share of episodes that completed each subtask
    seen, most often first."""
    returns = [r for r, _, _ in episodes]
    usage = Counter(name for _, _, used in episodes for name in used)
    stats = {
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "success": float(np.mean([s for _, s, _ in episodes])),
        "usage": dict(usage),
        "unique_per_episode": float(np.mean([len(set(used)) for _, _, used in episodes])),
        "episodes": len(episodes),
    }
    if completed:
        counts = Counter(name for names in completed for name in set(names))
        stats["completed_tasks"] = {
            name: n / len(episodes) for name, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
        }
    return stats


def save_video(frames: list, run: Path, step: int, success: float, name: str | None = None) -> Path:
    """<run>/videos/eval_step_<step>.mp4 (a training run's), or `name` (raps eval's), never over an
    existing video: a later one gets -2, -3, ... before its extension."""
    import imageio.v2 as imageio

    (run / "videos").mkdir(exist_ok=True)
    path = run / "videos" / (name or f"eval_step_{step}.mp4")
    n = 2
    while path.exists():
        path = path.with_name(f"{(name or f'eval_step_{step}.mp4').removesuffix('.mp4')}-{n}.mp4")
        n += 1
    imageio.mimwrite(path, frames, fps=30, macro_block_size=16)
    print(f"eval video: {path} (success {success:.0f})")
    return path


def eval_video_name(step: int, env_kwargs: dict, seed: int) -> str:
    """raps eval's video: the checkpoint's step, the arm it ran on (if another) and the seed."""
    robot = f"_{env_kwargs['robot']}" if env_kwargs.get("robot") else ""
    return f"raps_eval_step_{step}{robot}_seed{seed}.mp4"


def primitive_kwargs(cfg: TrainConfig) -> dict:
    """The `raps.make` options of the config's primitive ablations (none over raw control)."""
    if cfg.control != "primitives":
        return {}
    return {"primitive_set": primitive_names(cfg), "dummy": DUMMIES[cfg.dummy]}


def prior_kwargs(cfg: TrainConfig) -> dict:
    """The `raps.make` option of a prior control (its prior directory; none for other controls)."""
    prior = getattr(cfg, "prior", None)
    return {} if prior is None else {"prior": str(prior)}


def make_env(cfg: TrainConfig, derived: Derived, seed: int, **env_kwargs):
    """The training/eval environment a config describes (`env_kwargs` may override the robot)."""
    import raps

    controller = getattr(cfg, "controller", None)  # absent from configs saved before it existed
    env_kwargs = {"robot": cfg.robot, **primitive_kwargs(cfg), **prior_kwargs(cfg), **env_kwargs}
    if controller is not None:
        env_kwargs = {"controller": controller, **env_kwargs}
    return raps.make(
        cfg.task,
        control=cfg.control,
        obs=cfg.obs,
        reward=cfg.reward,
        image_size=derived.image_size,
        horizon=cfg.horizon,
        seed=seed if cfg.task_seed is None else cfg.task_seed,
        **env_kwargs,
    )


class RandomStart(gym.Wrapper):
    """Exploring starts for a training env: a reset first moves the hand by a uniform random offset of up
    to `radius` m per axis (reset option start_offset), with probability `fraction` (else it is the
    task's own reset), drawn from this wrapper's own generator (saved with the run's checkpoints). A reset
    that names its own start_offset keeps it."""

    def __init__(self, env, radius: float, seed, fraction: float = 1.0):
        super().__init__(env)
        self.radius, self.fraction = float(radius), float(fraction)
        self.rng = np.random.default_rng(seed)
        #: The generator's state before the latest reset's draw: what a checkpoint saves, because
        #: checkpoints fall on episode boundaries, after the VecEnv's automatic reset, and the resumed
        #: run resets once more and must draw that episode's offset again.
        self.state_before_reset = self.rng.bit_generator.state

    def reset(self, *, seed=None, options=None):
        self.state_before_reset = self.rng.bit_generator.state
        options = dict(options or {})
        # The offset is drawn whether or not this reset moves (and the coin only when fraction < 1, so
        # runs with every start moved keep their stream).
        moved = self.fraction >= 1.0 or self.rng.random() < self.fraction
        offset = self.rng.uniform(-self.radius, self.radius, 3)
        if "start_offset" not in options and moved:
            options["start_offset"] = offset
        return self.env.reset(seed=seed, options=options)


def eval_start_offsets(cfg: TrainConfig, episodes: int) -> list[np.ndarray] | None:
    """The hand offsets (m, world frame) evaluation episodes 0..episodes-1 start from (reset option
    start_offset), or None where they start from the task's own reset (`cfg.eval_starts`). Offset i is
    uniform in [-eval_start_radius, eval_start_radius] per axis, drawn from a generator seeded with
    (EVAL_START_SEED, i) alone: the same for every run, seed, arm and evaluation, and one episode's
    offset does not depend on how many episodes there are."""
    if cfg.eval_starts == "reset":
        return None
    radius = cfg.eval_start_radius
    return [np.random.default_rng([EVAL_START_SEED, i]).uniform(-radius, radius, 3) for i in range(episodes)]


def eval_schedule(cfg: TrainConfig, unit: int) -> Schedule:
    """The config's schedule: periods in whole `unit`s of env steps; with `eval_count`, its grid on the
    budget that binds the run's length: CPU time, else wall-clock, else env steps."""
    if cfg.eval_count is None:
        clock, budget = "env_steps", 0.0
    elif cfg.max_cpu_minutes is not None:
        clock, budget = "cpu_time", 60.0 * cfg.max_cpu_minutes
    elif cfg.max_minutes is not None:
        clock, budget = "wall_time", 60.0 * cfg.max_minutes
    else:
        clock, budget = "env_steps", float(cfg.total_steps)
    points = tuple(getattr(cfg, "eval_at", None) or ())  # absent from configs saved before it existed
    return Schedule(
        cfg.log_every, cfg.eval_every, cfg.checkpoint_every, unit, cfg.eval_count, clock, budget, points
    )


def cpus_held() -> int:
    """The CPUs a run holds, what its CPU time is divided by (`max_cpu_minutes`, metrics.csv's
    cpu_time): torch's intra-op thread count, the most CPUs its updates can keep busy at once, capped at
    the CPUs the process may run on. A sweep trial gets as many threads as its `cpus` resource
    (OMP_NUM_THREADS, at least 1); the reproducible mode runs one; a run started by hand otherwise has
    torch's default (the machine's cores) unless OMP_NUM_THREADS says otherwise. Counted per CPU held
    rather than per CPU busy: the env steps run on one thread, so a run holding 4 CPUs that keeps one
    busy between updates shows a CPU share near 0.25 there, and its budget is 4x its CPU time."""
    import torch

    allowed = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(int(torch.get_num_threads()), allowed))


def make_recorder(
    cfg: TrainConfig,
    run: Path,
    usage_names: list[str],
    learner,
    scalars,
    counters: dict | None,
    *,
    unit: int,
    keep_best: bool,
) -> RunRecorder:
    """The run recorder a trainer is given, once torch's threads are set: the config's schedule
    (`eval_schedule`), progress output, wall-clock and CPU-time budgets (CPU time per `cpus_held`);
    `usage_names` are the primitives counted (raw control: the control mode)."""
    schedule = eval_schedule(cfg, unit)
    return RunRecorder(
        run,
        usage_names,
        schedule,
        learner,
        scalars,
        counters=counters,
        keep_best=keep_best,
        max_minutes=cfg.max_minutes,
        max_cpu_minutes=cfg.max_cpu_minutes,
        cpus=cpus_held(),
        progress=(cfg.total_steps, f"{cfg.algo} {cfg.task}") if cfg.progress else None,
    )
