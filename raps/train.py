"""`raps train`: one command trains SAC / PPO (Stable-Baselines3) or Dreamer on any registered task.

A run directory holds `config.json` (the config as given plus the values derived from it),
TensorBoard events (`tb/`), `metrics.csv`, checkpoints (`checkpoints/step_<n>/`: model with its
optimizers, replay buffer, RNG states, counters) and eval videos (`videos/`). An existing run directory
is never touched without `--resume` (continue from its last checkpoint) or `--force` (move the old one
aside to `<dir>.old-<time>`, then start over).

Resume is exact on CPU: checkpoints are taken between updates at episode (and rollout) boundaries,
and every generator the learner draws from (torch, SB3's use of NumPy's global generator, the action
space's warm-up sampler) is saved and restored, so an interrupted and resumed run writes the same
metrics and weights as an uninterrupted one.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import random
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import gymnasium as gym
import numpy as np

from raps.agents.dreamer.agent import DreamerConfig
from raps.agents.sb3 import PPOConfig, SACConfig

ALGOS = ("dreamer", "sac", "ppo")
#: TrainConfig.dummy -> raps.make's `dummy`.
DUMMIES = {"3dof": "3dof", "6dof": "6dof", "none": None}


@dataclass
class TrainConfig:
    """Train an agent over primitives (or raw actions) on one task."""

    task: str = "metaworld-drawer-close"
    """Task id, see `raps tasks`."""
    robot: str | None = None
    """robosuite tasks: the arm (default Panda); other suites take None."""
    algo: Literal["dreamer", "sac", "ppo"] = "sac"
    control: Literal["primitives", "raw", "joint_velocity", "vices", "dmp"] = "primitives"
    """joint_velocity: the Kitchen scene's native 9-D actuation (Kitchen tasks only); vices, dmp: the
    paper's skill baselines (variable impedance control, NDP-style DMPs), plain Box actions like raw."""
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
    eval_episodes: int = 5
    checkpoint_every: int = 5_000
    video: bool = True
    """Write an eval video (mp4) at the end of training."""
    max_minutes: float | None = None
    """Stop at the first episode boundary after this much wall-clock (benchmarks with equal budgets)."""
    dummy: Literal["3dof", "6dof", "none"] = "3dof"
    """The dummy primitive move_delta_ee_pose (appendix Figs 14, 15): 3dof (position deltas, the paper's
    default), 6dof (adds roll-pitch-yaw), none (removed from the primitive set). Primitives only."""
    primitive_set: tuple[str, ...] | None = None
    """Primitive names to use instead of the suite's set, comma-separated (--primitive-set
    grasp,lift,move_delta_ee_pose); kept in the library's canonical order. None: the suite's set.
    Primitives only; --dummy none removes move_delta_ee_pose from it."""
    progress: bool = True
    sac: SACConfig = field(default_factory=SACConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    dreamer: DreamerConfig = field(default_factory=DreamerConfig)


def validate(cfg: TrainConfig) -> None:
    import raps
    from raps.suites import check_reward

    if cfg.algo not in ALGOS:
        raise ValueError(f"algo={cfg.algo!r} is not allowed; choose one of {list(ALGOS)}")
    if cfg.control not in ("primitives", "raw", "joint_velocity", "vices", "dmp"):
        raise ValueError(
            f"control={cfg.control!r} is not allowed; choose 'primitives', 'raw', 'joint_velocity' "
            "(Kitchen), 'vices' or 'dmp'"
        )
    if cfg.obs not in ("pixels", "state"):
        raise ValueError(f"obs={cfg.obs!r} is not allowed; choose 'pixels' or 'state'")
    if cfg.device not in ("auto", "cpu", "cuda"):
        raise ValueError(f"device={cfg.device!r} is not allowed; choose 'auto', 'cpu' or 'cuda'")
    for name in (
        "total_steps",
        "log_every",
        "eval_every",
        "eval_episodes",
        "checkpoint_every",
        "frame_stack",
    ):
        value = getattr(cfg, name)
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
    if cfg.task_seed is not None and (not isinstance(cfg.task_seed, int) or isinstance(cfg.task_seed, bool)):
        raise ValueError(f"task_seed must be an int or None (the run's seed), got {cfg.task_seed!r}")
    if cfg.resume and cfg.force:
        raise ValueError("--resume and --force exclude each other")
    tasks = raps.list_tasks()
    if cfg.task not in tasks:
        raise ValueError(f"unknown task {cfg.task!r}; registered tasks: {tasks}")
    check_reward(cfg.task, cfg.reward)
    _validate_algo_sizes(cfg)
    _validate_primitives(cfg)
    _validate_exploration(cfg)
    _validate_demos(cfg, tasks)
    if cfg.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise ValueError("device='cuda' but no CUDA device is available; use --device cpu or auto")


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


def primitive_kwargs(cfg: TrainConfig) -> dict:
    """The `raps.make` options of the config's primitive ablations (none over raw control)."""
    if cfg.control != "primitives":
        return {}
    return {"primitive_set": primitive_names(cfg), "dummy": DUMMIES[cfg.dummy]}


def _validate_primitives(cfg: TrainConfig) -> None:
    """dummy / primitive_set: allowed values, names the task's suite offers, primitives control only."""
    from raps.primitives.library import PRIMITIVE_NAMES

    if cfg.dummy not in DUMMIES:
        raise ValueError(f"dummy={cfg.dummy!r} is not allowed; choose one of {list(DUMMIES)}")
    names = primitive_names(cfg)
    if names is None and cfg.dummy == "3dof":
        return
    if cfg.control != "primitives":
        raise ValueError(
            f"dummy and primitive_set choose primitives; control={cfg.control!r} has none (use "
            "control='primitives', or leave dummy='3dof' and primitive_set unset)"
        )
    if cfg.sac.demos:
        raise ValueError(
            "sac.demos runs the suite's scripted solutions, written for its own primitive set and the "
            "3-DOF dummy; drop sac.demos or dummy/primitive_set"
        )
    if names is not None:
        if not names:
            raise ValueError("primitive_set is empty; give comma-separated names, e.g. grasp,lift,push")
        unknown = [n for n in names if n not in PRIMITIVE_NAMES]
        if unknown:
            raise ValueError(
                f"primitive_set: unknown primitive(s) {unknown}; primitives: {list(PRIMITIVE_NAMES)}"
            )
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"primitive_set names {repeated} more than once")
        if cfg.dummy == "6dof" and "move_delta_ee_pose" not in names:
            raise ValueError(
                "dummy='6dof' configures move_delta_ee_pose, which primitive_set leaves out; add it or "
                "keep dummy='3dof'"
            )
    _validate_suite_primitives(cfg, names)


def _validate_suite_primitives(cfg: TrainConfig, names: tuple[str, ...] | None) -> None:
    """What the task's suite can run: its primitives' step budgets, and whether its arm turns the hand."""
    from raps.arms.osc import OscArm
    from raps.primitives.library import PRIMITIVE_NAMES
    from raps.suites import make_task

    task = make_task(cfg.task, **({"robot": cfg.robot} if cfg.robot else {}))
    defaults, position_only = task.defaults, isinstance(task.arm, OscArm)
    task.close()
    offered = [n for n in PRIMITIVE_NAMES if n in defaults.low_level_steps]
    chosen = defaults.primitive_set if names is None else names
    missing = [n for n in chosen if n not in offered]
    if missing:
        raise ValueError(
            f"primitive_set: {missing} not available on {cfg.task}; its primitives: {offered} (its "
            f"default set: {list(defaults.primitive_set)})"
        )
    if cfg.dummy == "none" and all(n == "move_delta_ee_pose" for n in chosen):
        raise ValueError("the primitive set is empty once dummy='none' removes move_delta_ee_pose")
    if cfg.dummy == "6dof" and position_only:
        raise ValueError(
            f"dummy='6dof' turns the hand; {cfg.task}'s OSC position control does not (use '3dof' or 'none')"
        )


def _validate_algo_sizes(cfg: TrainConfig) -> None:
    cfg.dreamer.envs_for(cfg.task)  # a bad dreamer.n_envs fails here, before a run directory exists
    rate = cfg.sac.ent_coef_learning_rate
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not 0 < rate < math.inf:
        raise ValueError(f"sac.ent_coef_learning_rate must be a positive finite number, got {rate!r}")
    size = cfg.sac.buffer_size
    if size is not None and (isinstance(size, bool) or not isinstance(size, int) or size < 1):
        raise ValueError(f"sac.buffer_size must be a positive integer or None (default), got {size!r}")


def _validate_her(cfg: TrainConfig) -> None:
    from raps.agents.her import GOAL_STRATEGIES

    sac = cfg.sac
    if not sac.her:
        return
    if cfg.algo != "sac":
        raise ValueError(f"sac.her is a SAC replay buffer; algo={cfg.algo!r} has none")
    if cfg.obs != "state" or cfg.reward != "sparse":
        raise ValueError(
            f"sac.her relabels sparse success rewards of state observations; got obs={cfg.obs!r}, "
            f"reward={cfg.reward!r} (use obs='state', reward='sparse')"
        )
    if sac.demos:
        raise ValueError(
            "sac.her and sac.demos do not combine (demonstrations go into a plain replay buffer)"
        )
    if not isinstance(sac.her_goals, int) or sac.her_goals < 1:
        raise ValueError(f"sac.her_goals must be a positive integer, got {sac.her_goals!r}")
    if sac.her_strategy not in GOAL_STRATEGIES:
        raise ValueError(
            f"sac.her_strategy={sac.her_strategy!r} is not allowed; choose one of {list(GOAL_STRATEGIES)}"
        )
    from raps.suites import make_task
    from raps.suites.metaworld import MetaworldTask

    if make_task(cfg.task).goal_condition() is None:
        known = [f"metaworld-{n}" for n in MetaworldTask.goal_tasks()]
        raise ValueError(
            f"sac.her needs a task whose success is an object-goal distance; {cfg.task} has none "
            f"(tasks with one: {known})"
        )
    horizon = derive(cfg).horizon
    if sac.learning_starts < horizon:
        raise ValueError(
            f"sac.her samples whole episodes: sac.learning_starts ({sac.learning_starts}) must be at least "
            f"the episode length ({horizon})"
        )


def _validate_exploration(cfg: TrainConfig) -> None:
    noise = cfg.start_noise
    if not isinstance(noise, (int, float)) or not 0.0 <= noise <= 0.5:
        raise ValueError(f"start_noise must be between 0 and 0.5 (m), got {noise!r}")
    if noise and cfg.algo == "dreamer":
        raise ValueError("start_noise is implemented for SAC and PPO, not algo='dreamer'")
    if noise and cfg.control == "joint_velocity":
        raise ValueError(
            "start_noise moves the hand through the mocap weld; control='joint_velocity' has none"
        )
    fraction = cfg.start_fraction
    if not isinstance(fraction, (int, float)) or not 0.0 < fraction <= 1.0:
        raise ValueError(f"start_fraction must be a share in (0, 1], got {fraction!r}")
    if fraction != 1.0 and not noise:
        raise ValueError("start_fraction is the share of moved starts: set start_noise > 0 with it")
    _validate_her(cfg)
    explore = cfg.sac.primitive_explore
    if not isinstance(explore, (int, float)) or not 0.0 <= explore <= 1.0:
        raise ValueError(f"sac.primitive_explore must be a probability between 0 and 1, got {explore!r}")
    if explore and (cfg.algo != "sac" or cfg.control != "primitives"):
        raise ValueError(
            f"sac.primitive_explore applies to SAC over primitives, not algo={cfg.algo!r} "
            f"control={cfg.control!r}"
        )
    _validate_self_imitation(cfg)


def _validate_self_imitation(cfg: TrainConfig) -> None:
    sac = cfg.sac
    weight = sac.self_imitation
    if not isinstance(weight, (int, float)) or isinstance(weight, bool) or not 0.0 <= weight < math.inf:
        raise ValueError(f"sac.self_imitation must be a finite weight >= 0, got {weight!r}")
    if not isinstance(sac.self_imitation_filter, bool):
        raise ValueError(
            f"sac.self_imitation_filter must be True or False, got {sac.self_imitation_filter!r}"
        )
    capacity = sac.self_imitation_capacity
    if not isinstance(capacity, int) or isinstance(capacity, bool) or capacity < 1:
        raise ValueError(f"sac.self_imitation_capacity must be a positive integer, got {capacity!r}")
    if not weight:
        return
    if cfg.algo != "sac":
        raise ValueError(f"sac.self_imitation is part of SAC's update, not algo={cfg.algo!r}")
    if cfg.obs != "state":
        raise ValueError(
            f"sac.self_imitation keeps the observations of successful episodes: state only, got "
            f"obs={cfg.obs!r}"
        )
    if sac.her:
        raise ValueError("sac.self_imitation and sac.her do not combine (HER's observations are dicts)")


def _validate_demos(cfg: TrainConfig, tasks: list[str]) -> None:
    sac = cfg.sac
    for name in ("demos", "bc_steps"):
        value = getattr(sac, name)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise ValueError(f"sac.{name} must be a non-negative integer, got {value!r}")
    noise, lr = sac.demo_start_noise, sac.bc_learning_rate
    if not isinstance(noise, (int, float)) or not 0.0 <= noise <= 0.5:
        raise ValueError(f"sac.demo_start_noise must be between 0 and 0.5 (m), got {noise!r}")
    if not isinstance(lr, (int, float)) or not 0.0 < lr < float("inf"):
        raise ValueError(f"sac.bc_learning_rate must be a positive number, got {lr!r}")
    if not sac.demos:
        if sac.bc_steps or noise:
            raise ValueError("sac.bc_steps and sac.demo_start_noise act on demonstrations: set sac.demos > 0")
        return
    if cfg.algo != "sac":
        raise ValueError(f"sac.demos is a SAC option; algo={cfg.algo!r} does not use demonstrations")
    if cfg.control != "primitives":
        raise ValueError(
            "sac.demos needs control='primitives' (the scripted solutions are primitive actions)"
        )
    if cfg.obs != "state":
        raise ValueError("sac.demos supports obs='state' only (pixel demonstrations are not implemented)")
    from raps.scripted import solutions

    scripted = sorted(t for t in solutions() if t in tasks)
    if cfg.task not in scripted:
        raise ValueError(f"sac.demos: no scripted solution for {cfg.task!r}; scripted tasks: {scripted}")


@dataclass(frozen=True)
class Derived:
    """Values that follow from the config (kept apart from it, written beside it)."""

    horizon: int
    gamma: float
    image_size: int
    n_envs: int
    quantum: int
    device: str


def derive(cfg: TrainConfig) -> Derived:
    import torch

    import raps

    probe = raps.make(cfg.task, control=cfg.control, obs="state", horizon=cfg.horizon, robot=cfg.robot)
    horizon = probe.unwrapped.horizon
    probe.close()
    algo_gamma = {"sac": cfg.sac.gamma, "ppo": cfg.ppo.gamma}.get(cfg.algo)
    gamma = (
        algo_gamma
        if algo_gamma is not None
        else (1.0 - 1.0 / horizon if cfg.control == "primitives" else 0.99)
    )
    image = cfg.image_size or (84 if cfg.algo == "ppo" else 64)
    n_envs = {"ppo": cfg.ppo.n_envs, "dreamer": cfg.dreamer.envs_for(cfg.task)}.get(cfg.algo, 1)
    quantum = horizon * n_envs
    if cfg.algo == "ppo":
        quantum = math.lcm(quantum, cfg.ppo.n_steps * n_envs)
    device = cfg.device if cfg.device != "auto" else ("cuda" if torch.cuda.is_available() else "cpu")
    return Derived(horizon, float(gamma), int(image), n_envs, quantum, device)


def make_env(cfg: TrainConfig, derived: Derived, seed: int, **env_kwargs):
    """The training/eval environment a config describes (`env_kwargs` may override the robot)."""
    import raps

    env_kwargs = {"robot": cfg.robot, **primitive_kwargs(cfg), **env_kwargs}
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


def default_run_dir(cfg: TrainConfig) -> Path:
    on = f"-{cfg.robot}" if cfg.robot else ""
    placement = "" if cfg.task_seed is None else f"-t{cfg.task_seed}"
    # Ablations get their own directory, so that they never collide with the run they are compared to.
    names = primitive_names(cfg)
    ablation = ("" if cfg.dummy == "3dof" else f"-dummy-{cfg.dummy}") + (
        "" if names is None else "-set-" + "+".join(names)
    )
    return Path("runs") / (
        f"{cfg.task}{on}-{cfg.algo}-{cfg.control}-{cfg.obs}-s{cfg.seed}{placement}{ablation}"
    )


def prepare_run_dir(cfg: TrainConfig) -> Path:
    run = Path(cfg.run_dir) if cfg.run_dir is not None else default_run_dir(cfg)
    if run.exists() and any(run.iterdir()):
        if cfg.resume:
            return run
        if not cfg.force:
            raise ValueError(
                f"run directory {run} already exists; pass --resume to continue it or --force to "
                f"move it aside and start over"
            )
        aside = run.with_name(f"{run.name}.old-{time.strftime('%Y%m%d-%H%M%S')}")
        shutil.move(str(run), str(aside))
        print(f"moved the existing run to {aside}")
    elif cfg.resume:
        raise ValueError(f"--resume: {run} has no run to continue")
    run.mkdir(parents=True, exist_ok=True)
    return run


def config_to_json(cfg: TrainConfig, derived: Derived) -> dict:
    def plain(x):
        if isinstance(x, Path):
            return str(x)
        if isinstance(x, tuple):
            return list(x)
        return x

    data = {k: plain(v) for k, v in dataclasses.asdict(cfg).items()}
    data = json.loads(json.dumps(data, default=plain))
    return {"config": data, "derived": dataclasses.asdict(derived)}


def config_from_json(data: dict) -> TrainConfig:
    c = dict(data["config"])
    # Fields added later whose default changed what a run does load as the run had them, so a
    # resumed old run keeps its experiment: SAC's temperature learned at the actor's rate, Dreamer's
    # raw actor was tanh-normal, Dreamer collected with 10 envs.
    sac = {"ent_coef_learning_rate": c["sac"].get("learning_rate", 2e-4), **c["sac"]}
    dreamer = {"raw_actor_dist": "tanh_normal", "n_envs": 10, **c["dreamer"]}
    c["sac"] = SACConfig(**{**sac, "net_arch": tuple(sac["net_arch"])})
    c["ppo"] = PPOConfig(**{**c["ppo"], "net_arch": tuple(c["ppo"]["net_arch"])})
    c["dreamer"] = DreamerConfig(**dreamer)
    c["run_dir"] = Path(c["run_dir"]) if c.get("run_dir") else None
    # Runs saved before a field existed load with its default (dummy, primitive_set, ...).
    if c.get("primitive_set") is not None:
        c["primitive_set"] = tuple(c["primitive_set"])
    return TrainConfig(**c)


class MetricsLog:
    """metrics.csv: one row per log interval. Columns: env steps, low-level steps, gradient updates,
    wall-clock, train/eval return and success, cumulative primitive usage counts of training
    (`usage_<name>`), and on rows with an evaluation the evaluation policy's usage: the mean number of
    unique primitives per eval episode and the call counts over that evaluation's episodes
    (`eval_unique_primitives`, `eval_usage_<name>`; appendix Figs 12, 13)."""

    def __init__(self, path: Path, primitive_names: list[str]):
        self.path = path
        self.usage_columns = [f"usage_{n}" for n in primitive_names]
        self.eval_usage_columns = ["eval_unique_primitives"] + [f"eval_usage_{n}" for n in primitive_names]
        self.columns = (
            [
                "env_steps",
                "low_level_steps",
                "updates",
                "wall_time",
                "episodes",
                "train_return",
                "train_success",
                "eval_return",
                "eval_success",
            ]
            + self.usage_columns
            + self.eval_usage_columns
        )

    def start(self, keep_rows_upto: int | None) -> None:
        """New file, or (resume) keep the rows up to the checkpoint and save the rest aside."""
        if keep_rows_upto is None or not self.path.exists():
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(self.columns)
            return
        with open(self.path, newline="") as f:
            rows = list(csv.DictReader(f))
        keep = [r for r in rows if int(r["env_steps"]) <= keep_rows_upto]
        if len(keep) < len(rows):
            shutil.copy(self.path, self.path.with_name(f"metrics.before-resume-{int(time.time())}.csv"))
        with open(self.path, "w", newline="") as f:
            # Rows of an older run lack the newer columns (left empty) and may carry a renamed one
            # (joint_velocity runs once logged an always-zero usage_raw), which is dropped.
            writer = csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(keep)

    def append(self, row: dict) -> None:
        with open(self.path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns).writerow({k: row.get(k, "") for k in self.columns})


def rng_state(action_space) -> dict:
    import torch

    return {
        "torch": torch.get_rng_state(),
        "numpy": np.random.get_state(),
        "python": random.getstate(),
        "action_space": action_space.np_random.bit_generator.state,
    }


def set_rng_state(state: dict, action_space) -> None:
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
    action_space.np_random.bit_generator.state = state["action_space"]


def latest_checkpoint(run: Path) -> Path | None:
    ckpts = sorted((run / "checkpoints").glob("step_*"), key=lambda p: int(p.name.split("_")[1]))
    complete = [c for c in ckpts if (c / "counters.json").exists()]  # written last: a complete checkpoint
    return complete[-1] if complete else None


def train(cfg: TrainConfig, *, keep_total_steps: bool = False) -> Path:
    """Run (or resume) training; returns the run directory. On resume the saved run's step target
    grows to `cfg.total_steps` if that is larger; `keep_total_steps` keeps the saved target (the CLI sets
    it when `--total-steps` was not given)."""
    validate(cfg)
    if cfg.resume:
        run = prepare_run_dir(cfg)
        saved = json.loads((run / "config.json").read_text())
        resumed = config_from_json(saved)
        # The saved run defines the experiment; only the length (steps, wall-clock budget) may grow.
        minutes = resumed.max_minutes
        if cfg.max_minutes is not None and minutes is not None:
            minutes = max(minutes, cfg.max_minutes)
        cfg = dataclasses.replace(
            resumed,
            resume=True,
            total_steps=resumed.total_steps
            if keep_total_steps
            else max(cfg.total_steps, resumed.total_steps),
            max_minutes=minutes,
            progress=cfg.progress,
            run_dir=run,
        )
    else:
        run = prepare_run_dir(cfg)
        cfg = dataclasses.replace(cfg, run_dir=run, primitive_set=primitive_names(cfg))
    derived = derive(cfg)
    (run / "config.json").write_text(json.dumps(config_to_json(cfg, derived), indent=2))
    if cfg.algo == "dreamer":
        from raps.agents.dreamer.trainer import train_dreamer

        train_dreamer(cfg, derived, run)
    else:
        from raps.agents.sb3_trainer import train_sb3

        train_sb3(cfg, derived, run)
    return run
