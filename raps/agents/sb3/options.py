"""The SAC/PPO features beyond the paper's plain agents, as option groups over the flat config fields
(`--sac.her`, `--sac.demos`, `--start-noise`, ...): HER, demonstrations (and behaviour cloning),
self-imitation, primitive exploration and exploring starts. Each group checks its own values and, once
on, what the task offers it; `SUPPORT` is the one table of which algorithm, control, observation and
reward each feature supports, and its error messages are generated from it. Torch-free.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

from raps.agents.config import CONTROLS, TrainConfig
from raps.agents.sb3.config import GOAL_STRATEGIES, SACConfig

#: The config fields a feature can be limited by, in the order messages name them.
AXES = ("algo", "control", "obs", "reward")


@dataclass(frozen=True)
class Support:
    """What a feature supports (None: every value) and why, in the words of the error message:
    "<feature> <purpose>: it supports <the allowed values> only; got <the config's>"."""

    purpose: str
    algo: tuple[str, ...] | None = None
    control: tuple[str, ...] | None = None
    obs: tuple[str, ...] | None = None
    reward: tuple[str, ...] | None = None

    def check(self, feature: str, cfg: TrainConfig) -> None:
        allowed = {axis: getattr(self, axis) for axis in AXES if getattr(self, axis) is not None}
        wrong = [axis for axis, values in allowed.items() if getattr(cfg, axis) not in values]
        if not wrong:
            return
        parts = [f"{a}={v[0]!r}" if len(v) == 1 else f"{a} in {list(v)}" for a, v in allowed.items()]
        needs = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
        got = ", ".join(f"{axis}={getattr(cfg, axis)!r}" for axis in wrong)
        raise ValueError(f"{feature} {self.purpose}: it supports {needs} only; got {got}")


#: Which algorithm / control / observation / reward each feature supports (checked when it is on).
SUPPORT: dict[str, Support] = {
    "start_noise": Support(
        "(exploring starts) is implemented for SAC and PPO and moves the hand through the mocap weld",
        algo=("sac", "ppo"),
        control=tuple(c for c in CONTROLS if c != "joint_velocity"),
    ),
    "sac.her": Support(
        "is a SAC replay buffer that relabels sparse success rewards of state observations",
        algo=("sac",),
        obs=("state",),
        reward=("sparse",),
    ),
    "sac.demos": Support(
        "is a SAC option that puts the task's scripted solutions (primitive actions) into the replay "
        "buffer (pixel demonstrations are not implemented)",
        algo=("sac",),
        control=("primitives",),
        obs=("state",),
    ),
    "sac.self_imitation": Support(
        "is part of SAC's update and keeps the observations of successful episodes",
        algo=("sac",),
        obs=("state",),
    ),
    "sac.primitive_explore": Support(
        "applies to SAC over primitives (it replaces the policy's primitive choice)",
        algo=("sac",),
        control=("primitives",),
    ),
    "sac.critic_warmup": Support(
        "fits SAC's critic before its first update (SAC over a SPiRL prior has its own update)",
        algo=("sac",),
        control=tuple(c for c in CONTROLS if c != "spirl"),
    ),
}

#: Features that do not combine, and why.
EXCLUSIONS: dict[tuple[str, str], str] = {
    ("sac.her", "sac.demos"): "demonstrations go into a plain replay buffer",
    ("sac.self_imitation", "sac.her"): "HER's observations are dicts",
}


def _count(value, minimum: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= minimum


class OptionGroup:
    """One feature's options. `enabled`: whether the run uses it; `check_values`: the values alone (also
    when off); `check_task`: what the task must offer it (only when on)."""

    feature: ClassVar[str]

    @property
    def enabled(self) -> bool:
        raise NotImplementedError

    def check_values(self) -> None:
        raise NotImplementedError

    def check_task(self, cfg: TrainConfig, horizon: Callable[[], int]) -> None:
        """Nothing to check unless a group says so."""


@dataclass(frozen=True)
class ExploringStarts(OptionGroup):
    """Training episodes start with the hand moved by up to `noise` m per axis, a share `fraction` of them."""

    feature: ClassVar[str] = "start_noise"
    noise: float
    fraction: float

    @classmethod
    def of(cls, cfg: TrainConfig) -> ExploringStarts:
        return cls(cfg.start_noise, cfg.start_fraction)

    @property
    def enabled(self) -> bool:
        return bool(self.noise)

    def check_values(self) -> None:
        if not isinstance(self.noise, (int, float)) or not 0.0 <= self.noise <= 0.5:
            raise ValueError(f"start_noise must be between 0 and 0.5 (m), got {self.noise!r}")
        fraction = self.fraction
        if not isinstance(fraction, (int, float)) or not 0.0 < fraction <= 1.0:
            raise ValueError(f"start_fraction must be a share in (0, 1], got {fraction!r}")
        if fraction != 1.0 and not self.noise:
            raise ValueError("start_fraction is the share of moved starts: set start_noise > 0 with it")


@dataclass(frozen=True)
class Her(OptionGroup):
    """Hindsight experience replay: `goals` relabeled goals per real one, drawn by `strategy`."""

    feature: ClassVar[str] = "sac.her"
    on: bool
    goals: int
    strategy: str
    learning_starts: int

    @classmethod
    def of(cls, sac: SACConfig) -> Her:
        return cls(sac.her, sac.her_goals, sac.her_strategy, sac.learning_starts)

    @property
    def enabled(self) -> bool:
        return bool(self.on)

    def check_values(self) -> None:
        if not self.on:
            return
        if not isinstance(self.goals, int) or self.goals < 1:
            raise ValueError(f"sac.her_goals must be a positive integer, got {self.goals!r}")
        if self.strategy not in GOAL_STRATEGIES:
            raise ValueError(
                f"sac.her_strategy={self.strategy!r} is not allowed; choose one of {list(GOAL_STRATEGIES)}"
            )

    def check_task(self, cfg: TrainConfig, horizon: Callable[[], int]) -> None:
        import raps
        from raps.suites import info

        if info(cfg.task).goal_condition is None:
            known = [t for t in raps.list_tasks() if info(t).goal_condition is not None]
            raise ValueError(
                f"sac.her needs a task whose success is an object-goal distance; {cfg.task} has none "
                f"(tasks with one: {known})"
            )
        length = horizon()
        if self.learning_starts < length:
            raise ValueError(
                f"sac.her samples whole episodes: sac.learning_starts ({self.learning_starts}) must be at "
                f"least the episode length ({length})"
            )

    def replay_buffer_kwargs(self) -> dict:
        """SB3's HerReplayBuffer arguments."""
        return {"n_sampled_goal": self.goals, "goal_selection_strategy": self.strategy}


@dataclass(frozen=True)
class Demonstrations(OptionGroup):
    """`episodes` runs of the task's scripted solution (or of the planner's solutions in `plans`) into the
    replay buffer (from starts moved by up to `start_noise` m), then `bc_steps` of behaviour cloning at
    `bc_learning_rate`."""

    feature: ClassVar[str] = "sac.demos"
    episodes: int
    start_noise: float
    bc_steps: int
    bc_learning_rate: float
    plans: str | None = None

    @classmethod
    def of(cls, sac: SACConfig) -> Demonstrations:
        plans = getattr(sac, "demo_plans", None)  # absent from configs saved before it existed
        return cls(sac.demos, sac.demo_start_noise, sac.bc_steps, sac.bc_learning_rate, plans)

    @property
    def enabled(self) -> bool:
        return bool(self.episodes)

    def check_values(self) -> None:
        for name, value in (("demos", self.episodes), ("bc_steps", self.bc_steps)):
            if not _count(value, 0):
                raise ValueError(f"sac.{name} must be a non-negative integer, got {value!r}")
        if not isinstance(self.start_noise, (int, float)) or not 0.0 <= self.start_noise <= 0.5:
            raise ValueError(f"sac.demo_start_noise must be between 0 and 0.5 (m), got {self.start_noise!r}")
        lr = self.bc_learning_rate
        if not isinstance(lr, (int, float)) or not 0.0 < lr < float("inf"):
            raise ValueError(f"sac.bc_learning_rate must be a positive number, got {lr!r}")
        if self.plans and self.start_noise:
            raise ValueError(
                "sac.demo_plans replays each plan open loop from the task's own reset, so moved starts "
                "(sac.demo_start_noise) would make it miss: drop one of them"
            )
        if not self.episodes and (self.bc_steps or self.start_noise or self.plans):
            raise ValueError(
                "sac.bc_steps, sac.demo_start_noise and sac.demo_plans act on demonstrations: set "
                "sac.demos > 0"
            )

    def check_task(self, cfg: TrainConfig, horizon: Callable[[], int]) -> None:
        import raps
        from raps.scripted import solutions

        source = "the planner's solutions" if self.plans else "the suite's scripted solutions"
        if cfg.dummy != "3dof" or cfg.primitive_set is not None:
            raise ValueError(
                f"sac.demos runs {source}, written for its own primitive set and the 3-DOF dummy; drop "
                "sac.demos or dummy/primitive_set"
            )
        if self.plans:
            if cfg.controller is not None:
                raise ValueError(
                    "sac.demo_plans replays plans made with the suite's own controller; drop --controller "
                    f"{cfg.controller} or sac.demo_plans"
                )
            demonstration_plans(cfg, horizon())
            return
        tasks = raps.list_tasks()
        scripted = sorted(t for t in solutions() if t in tasks)
        if cfg.task not in scripted:
            raise ValueError(f"sac.demos: no scripted solution for {cfg.task!r}; scripted tasks: {scripted}")


def demonstration_plans(cfg: TrainConfig, horizon: int) -> list[dict]:
    """The plans `sac.demo_plans` demonstrates for this run: the task's, at its placement (task_seed,
    else seed), within `horizon` decisions; a clear error where there are none."""
    from pathlib import Path

    from raps.plan.record import plans_for

    directory = Path(cfg.sac.demo_plans)
    if not directory.is_dir():
        raise ValueError(f"sac.demo_plans: {str(directory)!r} is not a directory of plan files")
    placement = cfg.seed if cfg.task_seed is None else cfg.task_seed
    found = plans_for(directory, cfg.task, placement, max_steps=horizon, robot=cfg.robot)
    if not found:
        longer = plans_for(directory, cfg.task, placement, robot=cfg.robot)
        why = (
            f"its plans there take {sorted({len(p['actions']) for p in longer})} decisions, more than the "
            f"horizon {horizon}"
            if longer
            else "none is for this task at this placement"
        )
        raise ValueError(
            f"sac.demo_plans: no successful plan in {str(directory)!r} for {cfg.task} at task seed "
            f"{placement}{'' if cfg.robot is None else f' on {cfg.robot}'} within {horizon} decisions "
            f"({why}); `raps plan {cfg.task} --task-seed {placement} --save FILE` makes one"
        )
    return found


@dataclass(frozen=True)
class SelfImitation(OptionGroup):
    """SAC's actor imitates its own successful episodes with weight `weight` (0: off)."""

    feature: ClassVar[str] = "sac.self_imitation"
    weight: float
    q_filter: bool
    capacity: int

    @classmethod
    def of(cls, sac: SACConfig) -> SelfImitation:
        return cls(sac.self_imitation, sac.self_imitation_filter, sac.self_imitation_capacity)

    @property
    def enabled(self) -> bool:
        return bool(self.weight)

    def check_values(self) -> None:
        weight = self.weight
        if isinstance(weight, bool) or not isinstance(weight, (int, float)) or not 0.0 <= weight < math.inf:
            raise ValueError(f"sac.self_imitation must be a finite weight >= 0, got {self.weight!r}")
        if not isinstance(self.q_filter, bool):
            raise ValueError(f"sac.self_imitation_filter must be True or False, got {self.q_filter!r}")
        if not _count(self.capacity, 1):
            raise ValueError(f"sac.self_imitation_capacity must be a positive integer, got {self.capacity!r}")

    def sac_kwargs(self) -> dict:
        """PrimitiveSAC's options of the imitation term (the store's capacity is fixed when it is built)."""
        return {"self_imitation": self.weight, "self_imitation_filter": self.q_filter}


@dataclass(frozen=True)
class PrimitiveExploration(OptionGroup):
    """After the warm-up, a step runs a uniformly random primitive with probability `probability`."""

    feature: ClassVar[str] = "sac.primitive_explore"
    probability: float

    @classmethod
    def of(cls, sac: SACConfig) -> PrimitiveExploration:
        return cls(sac.primitive_explore)

    @property
    def enabled(self) -> bool:
        return bool(self.probability)

    def check_values(self) -> None:
        p = self.probability
        if not isinstance(p, (int, float)) or not 0.0 <= p <= 1.0:
            raise ValueError(f"sac.primitive_explore must be a probability between 0 and 1, got {p!r}")

    def sac_kwargs(self) -> dict:
        return {"primitive_explore": self.probability}


@dataclass(frozen=True)
class CriticWarmup(OptionGroup):
    """`steps` gradient steps of the critic alone before SAC's first update."""

    feature: ClassVar[str] = "sac.critic_warmup"
    steps: int

    @classmethod
    def of(cls, sac: SACConfig) -> CriticWarmup:
        return cls(getattr(sac, "critic_warmup", 0))  # absent from configs saved before it existed

    @property
    def enabled(self) -> bool:
        return bool(self.steps)

    def check_values(self) -> None:
        if not _count(self.steps, 0):
            raise ValueError(f"sac.critic_warmup must be a non-negative integer, got {self.steps!r}")


def option_groups(cfg: TrainConfig) -> list[OptionGroup]:
    sac = cfg.sac
    return [
        ExploringStarts.of(cfg),
        Her.of(sac),
        Demonstrations.of(sac),
        SelfImitation.of(sac),
        PrimitiveExploration.of(sac),
        CriticWarmup.of(sac),
    ]


def check_options(cfg: TrainConfig, horizon: Callable[[], int]) -> None:
    """Every group's values; then, for the features that are on, `SUPPORT`, `EXCLUSIONS` and what the
    task offers them (`horizon()`: the episode length, asked only when a check needs it)."""
    groups = option_groups(cfg)
    for group in groups:
        group.check_values()
    enabled = [g for g in groups if g.enabled]
    for group in enabled:
        SUPPORT[group.feature].check(group.feature, cfg)
    on = {g.feature for g in enabled}
    for (a, b), why in EXCLUSIONS.items():
        if a in on and b in on:
            raise ValueError(f"{a} and {b} do not combine ({why})")
    for group in enabled:
        group.check_task(cfg, horizon)
