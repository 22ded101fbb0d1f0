"""Explicit suite registry: suite prefix -> (task-name lister, task factory). Optional suites import
lazily and fail with an install hint."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from raps.suites.base import REWARDS, SuiteDefaults, Task


@dataclass(frozen=True)
class SuiteEntry:
    module: str
    task_class: str
    extra: str | None  # pip extra that installs it, None if in the base install
    #: Install command when the extra alone is not enough (None: `pip install 'raps-rl[<extra>]'`).
    hint: str | None = None

    def load(self):
        try:
            return importlib.import_module(self.module)
        except ImportError as e:
            default = f"pip install 'raps-rl[{self.extra}]'" if self.extra else "pip install raps-rl"
            hint = self.hint or default
            raise ImportError(f"{self.module} needs an optional dependency ({e.name}); {hint}") from e


SUITES: dict[str, SuiteEntry] = {
    "metaworld": SuiteEntry("raps.suites.metaworld", "MetaworldTask", None),
    "kitchen": SuiteEntry("raps.suites.kitchen", "KitchenTask", "kitchen"),
    "robosuite": SuiteEntry(
        "raps.suites.robosuite",
        "RobosuiteTask",
        "robosuite",
        hint="pip install 'raps-rl[robosuite]' && pip install --no-deps 'robosuite>=1.5,<1.6'",
    ),
}


def available_suites() -> list[str]:
    out = []
    for prefix, entry in SUITES.items():
        try:
            entry.load()
        except ImportError:
            continue
        out.append(prefix)
    return out


def suite_tasks(prefix: str) -> list[str]:
    return [f"{prefix}-{name}" for name in SUITES[prefix].load().task_names()]


def split_task_id(task_id: str) -> tuple[str, str]:
    if not isinstance(task_id, str) or "-" not in task_id:
        raise ValueError(f"task id must look like '<suite>-<task>', got {task_id!r}; suites: {list(SUITES)}")
    prefix, name = task_id.split("-", 1)
    if prefix not in SUITES:
        raise ValueError(f"unknown suite {prefix!r} in {task_id!r}; known suites: {list(SUITES)}")
    return prefix, name


def task_rewards(task_id: str) -> tuple[str, ...]:
    """Reward modes a task offers (its suite's `Task.rewards`), without building it."""
    prefix, name = split_task_id(task_id)
    return getattr(SUITES[prefix].load(), SUITES[prefix].task_class).rewards_for(name)


def check_reward(task_id: str, reward: str) -> None:
    """Raise a clear ValueError unless `reward` is a reward mode and `task_id` offers it."""
    if reward not in REWARDS:
        raise ValueError(f"reward={reward!r} is not allowed; choose one of {list(REWARDS)}")
    offered = task_rewards(task_id)
    if reward not in offered:
        raise ValueError(f"reward={reward!r}: {task_id} does not offer it; it offers {list(offered)}")


def make_task(task_id: str, seed: int = 0, **task_kwargs) -> Task:
    prefix, name = split_task_id(task_id)
    module = SUITES[prefix].load()
    known = module.task_names()
    if name not in known:
        raise ValueError(f"unknown task {task_id!r}; {prefix} tasks: {[f'{prefix}-{n}' for n in known]}")
    factory: Callable[..., Task] = getattr(module, SUITES[prefix].task_class)
    return factory(name, seed=seed, **task_kwargs)


__all__ = [
    "SUITES",
    "SuiteDefaults",
    "Task",
    "available_suites",
    "make_task",
    "split_task_id",
    "suite_tasks",
    "task_rewards",
]
