"""Explicit suite registry: suite prefix -> (task-name lister, task factory). Optional suites import
lazily and fail with an install hint.

`info(task_id)` answers a task's static facts (controls and their horizons, rewards, robots, goal
condition, primitives) from its suite's class-level data, without building a simulation; `make_task`
builds one.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from raps.suites.base import CONTROLS, REWARDS, SuiteDefaults, Task, TaskInfo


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

    def task_type(self) -> type[Task]:
        """The suite's `Task` subclass (importing its module, building nothing)."""
        return getattr(self.load(), self.task_class)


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


def _registered(task_id: str) -> tuple[str, type[Task]]:
    """(task name within its suite, the suite's Task class) of a registered task id."""
    prefix, name = split_task_id(task_id)
    module = SUITES[prefix].load()
    known = module.task_names()
    if name not in known:
        raise ValueError(f"unknown task {task_id!r}; {prefix} tasks: {[f'{prefix}-{n}' for n in known]}")
    return name, SUITES[prefix].task_type()


def info(task_id: str) -> TaskInfo:
    """Static facts of a registered task, without building its simulation."""
    name, task_type = _registered(task_id)
    return task_type.info(task_id, name)


def _suites_where(offers) -> list[str]:
    """The installed suites whose Task class satisfies `offers(task_type)`."""
    return [prefix for prefix in available_suites() if offers(SUITES[prefix].task_type())]


def check_control(task_id: str, control: str) -> None:
    """Raise a clear ValueError unless `control` is a control mode and `task_id` offers it."""
    if control not in CONTROLS:
        raise ValueError(f"control={control!r} is not allowed; choose one of {list(CONTROLS)}")
    offered = info(task_id).controls
    if control not in offered:
        suites = _suites_where(lambda task_type: control in task_type.controls)
        where = f"{', '.join(suites)} tasks only"
        raise ValueError(f"control={control!r} is offered by {where}; {task_id} offers {list(offered)}")


def check_robot(task_id: str, robot: str | None) -> None:
    """Raise a clear ValueError unless `robot` is None or an arm `task_id` can run on."""
    if robot is None:
        return
    robots = info(task_id).robots
    if not robots:
        suites = _suites_where(lambda task_type: task_type.robots)
        raise ValueError(f"robot= applies to {', '.join(suites)} tasks only; {task_id} has one fixed arm")
    if robot not in robots:
        raise ValueError(f"unknown robot {robot!r} for {task_id}; allowed robots: {list(robots)}")


def check_controller(task_id: str, controller: str | None) -> None:
    """Raise a clear ValueError unless `controller` is None or an arm controller `task_id` offers."""
    if controller is None:
        return
    offered = _registered(task_id)[1].controllers
    if not offered:
        suites = _suites_where(lambda task_type: task_type.controllers)
        raise ValueError(
            f"controller= applies to {', '.join(suites)} tasks only; {task_id} has one controller"
        )
    if controller not in offered:
        raise ValueError(
            f"unknown controller {controller!r} for {task_id}; allowed controllers: {list(offered)}"
        )


def task_rewards(task_id: str) -> tuple[str, ...]:
    """Reward modes a task offers, without building it."""
    return info(task_id).rewards


def check_reward(task_id: str, reward: str) -> None:
    """Raise a clear ValueError unless `reward` is a reward mode and `task_id` offers it."""
    if reward not in REWARDS:
        raise ValueError(f"reward={reward!r} is not allowed; choose one of {list(REWARDS)}")
    offered = task_rewards(task_id)
    if reward not in offered:
        raise ValueError(f"reward={reward!r} is not offered by {task_id}; it offers {list(offered)}")


def make_task(task_id: str, seed: int = 0, **task_kwargs) -> Task:
    name, task_type = _registered(task_id)
    return task_type(name, seed=seed, **task_kwargs)


__all__ = [
    "CONTROLS",
    "SUITES",
    "SuiteDefaults",
    "Task",
    "TaskInfo",
    "available_suites",
    "check_control",
    "check_controller",
    "check_reward",
    "check_robot",
    "info",
    "make_task",
    "split_task_id",
    "suite_tasks",
    "task_rewards",
]
