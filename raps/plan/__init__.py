"""A sampling-based planner over the primitive action space that uses the simulator as its model
(`raps plan`, `raps replay`): CEM over the flat primitive action (`raps.plan.search`), rollouts from
saved and restored simulator states (`raps.plan.snapshot`, `raps.plan.rollouts`), and plan files that
replay from a fresh reset (`raps.plan.record`).

>>> from raps.plan import EnvSpec, PlannerConfig, plan
>>> result = plan(EnvSpec("metaworld-drawer-close", task_seed=0), PlannerConfig(budget_rollouts=100))
>>> result["success"], result["cost"]["rollouts"]
"""

from raps.plan.record import describe, load, plan, replay, save
from raps.plan.rollouts import EnvSpec
from raps.plan.search import METHODS, PlannerConfig

__all__ = ["METHODS", "EnvSpec", "PlannerConfig", "describe", "load", "plan", "replay", "save"]
