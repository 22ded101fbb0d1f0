"""What one training run is: `TrainConfig` (the task, its envs, the run's length and logging, and each
algorithm's config) and `Derived`, the values that follow from it. Torch-free, so that configs load
and validate without the learners (`raps.train.validate` checks a config; `raps.train.train` runs it)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from raps.agents.dreamer.config import DreamerConfig
from raps.agents.sb3.config import PPOConfig, SACConfig

ALGOS = ("dreamer", "sac", "ppo")
CONTROLS = ("primitives", "raw", "joint_velocity", "vices", "dmp", "spirl", "parrot")
#: Controls driven by a learned behaviour prior (TrainConfig.prior).
PRIOR_CONTROLS = ("spirl", "parrot")
OBSERVATIONS = ("pixels", "state")
#: TrainConfig.dummy -> raps.make's `dummy`.
DUMMIES = {"3dof": "3dof", "6dof": "6dof", "none": None}


@dataclass
class TrainConfig:
    """Train an agent over primitives (or raw actions) on one task."""

    task: str = "metaworld-drawer-close"
    """Task id, see `raps tasks`."""
    robot: str | None = None
    """robosuite tasks: the arm (default Panda); other suites take None."""
    controller: str | None = None
    """robosuite tasks: who computes the arm's torques, "lean" (the default: robosuite's OSC law on
    MuJoCo's functions) or "robosuite" (its own controller); other suites take None."""
    algo: Literal["dreamer", "sac", "ppo"] = "sac"
    control: Literal["primitives", "raw", "joint_velocity", "vices", "dmp", "spirl", "parrot"] = "primitives"
    """joint_velocity: the Kitchen scene's native 9-D actuation (Kitchen tasks only); vices, dmp: the
    paper's skill baselines (variable impedance control, NDP-style DMPs), plain Box actions like raw;
    spirl, parrot: a learned behaviour prior's latent actions over the raw control (need --prior)."""
    prior: str | None = None
    """control spirl / parrot: the prior's directory (written by raps prior train --method spirl|parrot,
    trained on the task's suite); config.json records it and the hash of its prior.json. Other
    controls: None."""
    obs: Literal["pixels", "state"] = "state"
    reward: Literal["sparse", "dense", "progress"] = "sparse"
    """sparse: success only, as in the paper; dense: the suite's shaped reward (Meta-World, robosuite);
    progress: success plus potential-based shaping on hand-object and object-goal distance (Meta-World
    sweep-into, hand-insert)."""
    start_noise: float = 0.0
    """Exploring starts (SAC/PPO, beyond the paper): every training episode starts with the hand moved by
    a uniform random offset of up to this many m per axis (reset option start_offset); evaluation
    episodes start from the task's own reset. 0: off."""
    start_fraction: float = 1.0
    """With start_noise: the share of training episodes that start moved; the others start from the
    task's own reset, the state evaluation starts from (1: every episode moved)."""
    total_steps: int = 20_000
    """Environment steps (decisions: primitives or raw actions) summed over parallel envs."""
    seed: int = 0
    task_seed: int | None = None
    """Seed the environments are built with: for fixed-goal tasks (Meta-World) it picks the object and
    goal placement. None: the run's `seed`, so each seed is its own placement. Give one value to train
    several seeds on one placement, as the paper did (the original code builds every Meta-World task
    with seed 42)."""
    run_dir: Path | None = None
    """Default: runs/<task>-<algo>-<control>-<obs>-s<seed>[-t<task_seed>]."""
    resume: bool = False
    force: bool = False
    device: Literal["auto", "cpu", "cuda"] = "auto"
    horizon: int | None = None
    """Episode length; None = the suite's default for the control mode."""
    image_size: int | None = None
    """Pixel size; None = 64 (SAC, Dreamer) or 84 (PPO), as in the paper."""
    frame_stack: int = 4
    """Stacked frames for SAC/PPO from pixels (state observations are not stacked)."""
    log_every: int = 500
    """Steps between metrics.csv rows (rounded up to whole episodes)."""
    eval_every: int = 2_000
    """Env steps between evaluations (rounded up to whole episodes); unused with `eval_count`."""
    eval_count: int | None = None
    """Evaluations per run, evenly spaced over its budget, so that every arm of a comparison is evaluated
    as often and at the same fractions of its budget: every max_cpu_minutes/N CPU minutes with a CPU
    budget, else every max_minutes/N minutes with a wall-clock budget, else every total_steps/N env steps.
    Each falls at the first boundary (whole episodes) at or after its point; the last is the run's final
    evaluation. None: every `eval_every` env steps."""
    eval_at: tuple[int, ...] | None = None
    """Evaluate at these env steps instead (increasing; each at the first boundary at or past it; the
    run's end evaluates too): how a time-budgeted `eval_count` run is rerun exactly, its evaluations at
    the steps they fell at (`raps report`'s exact commands). Excludes eval_count."""
    eval_episodes: int = 5
    eval_starts: Literal["reset", "offsets"] = "reset"
    """Where evaluation episodes start. reset: the task's own reset (the paper's protocol; Meta-World
    and Kitchen reset deterministically, so a deterministic policy repeats one episode). offsets:
    episode i of every evaluation starts with the hand moved by a seeded offset of up to
    `eval_start_radius` m per axis (reset option start_offset), the same i-th offset for every run, seed,
    arm and evaluation (`raps.agents.common.eval_start_offsets`)."""
    eval_start_radius: float = 0.03
    """With eval_starts=offsets: the largest hand offset per axis (m)."""
    checkpoint_every: int = 5_000
    video: bool = True
    """Write an eval video (mp4) at the end of training."""
    max_minutes: float | None = None
    """Stop at the first episode boundary after this much wall-clock (benchmarks with equal budgets)."""
    max_cpu_minutes: float | None = None
    """Stop at the first episode boundary after this much CPU time per CPU held: the process's CPU
    seconds (every thread, finished child processes included) divided by its torch thread count (a
    sweep sets it to the trial's `cpus` resource), counted like max_minutes from the start of training,
    evaluations and checkpoints included. A busy machine slows such a run down but does not shrink its
    budget (metrics.csv logs `cpu_time` and `cpu_share`). With max_minutes as well, the first one spent
    ends the run."""
    dummy: Literal["3dof", "6dof", "none"] = "3dof"
    """The dummy primitive move_delta_ee_pose (appendix Figs 14, 15): 3dof (position deltas, the paper's
    default), 6dof (adds roll-pitch-yaw), none (removed from the primitive set). Primitives only."""
    primitive_set: tuple[str, ...] | None = None
    """Primitive names to use instead of the suite's set, comma-separated (--primitive-set
    grasp,lift,move_delta_ee_pose); kept in the library's canonical order. None: the suite's set.
    Primitives only; --dummy none removes move_delta_ee_pose from it."""
    progress: bool = True
    reproducible: bool = True
    """Reproducible kernels (`raps.machine`): pin torch's CPU kernel paths (MKL's CNR branch AVX2, ATen's
    AVX2 kernels, oneDNN's ISA at most AVX2), one thread and deterministic algorithms, so that a CPU run's
    metrics and weights are identical on every x86-64 machine with AVX2 of the same CPU vendor and torch
    build (machine.json records the machine and whether the mode took effect). --no-reproducible: the
    machine's own fastest kernels and threads. GPU kernels are not pinned."""
    sac: SACConfig = field(default_factory=SACConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    dreamer: DreamerConfig = field(default_factory=DreamerConfig)

    @staticmethod
    def legacy_defaults(saved: dict) -> dict:
        """Fields added later whose default changed what a run does, as runs saved before them ran
        (`raps.runs.from_json`): a run saved before the reproducible mode ran without it; a robosuite
        run saved before `controller` existed ran on robosuite's own controller (the lean one became
        the default one release before the field)."""
        legacy = {"reproducible": False}
        if str(saved.get("task", "")).startswith("robosuite-"):
            legacy["controller"] = "robosuite"
        return legacy


def primitive_names(cfg: TrainConfig) -> tuple[str, ...] | None:
    """`cfg.primitive_set` as a tuple of names: commas split (the CLI passes `a,b,c` as one string)."""
    value = cfg.primitive_set
    if value is None:
        return None
    if isinstance(value, str):
        value = (value,)
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise ValueError(f"primitive_set must be primitive names (a,b,c) or None, got {value!r}")
    return tuple(name.strip() for v in value for name in v.split(",") if name.strip())


@dataclass(frozen=True)
class Derived:
    """Values that follow from the config (kept apart from it, written beside it)."""

    horizon: int
    gamma: float
    image_size: int
    n_envs: int
    quantum: int
    device: str
