"""The paper's skill baselines as low-level action spaces (control="vices" and control="dmp"), written
once against the `Arm` interface (and, for VICES, an arm's `ImpedanceDriver`), like the primitives; and
the learned behaviour priors' latent action spaces (control="spirl" and control="parrot", `PriorControl`
over a task's raw control, see `raps.controls.prior`).

Each control object has what `raps.suites.base.LowLevelControl` needs: `action_space`, `step(action)
-> success`, `low_level_steps` per action, `horizon` and `reset()` (after every task reset).
"""

from __future__ import annotations

from collections.abc import Callable

from raps.arms.base import Arm
from raps.controls.dmp import RAW_STEPS_PER_DECISION, Dmp, DmpControl, DmpLayout
from raps.controls.prior import PRIOR_CONTROLS, PriorControl
from raps.controls.vices import (
    DAMPING_RATIO,
    STIFFNESS,
    ImpedanceDriver,
    VicesControl,
    VicesLayout,
)

#: Control modes of this package, in the order `raps tasks` lists them.
SKILL_CONTROLS = ("vices", "dmp")


def vices_control(
    arm: Arm,
    driver: ImpedanceDriver,
    *,
    translation_step: float,
    rotation_step: float | None,
    raw_period: int,
    raw_horizon: int,
    success: Callable[[], bool],
) -> VicesControl:
    """VICES with the suite's raw action scale, control period and horizon (see `raps.controls.vices`)."""
    layout = VicesLayout(translation_step, rotation_step)
    return VicesControl(arm, driver, layout, period=raw_period, horizon=raw_horizon, success=success)


def dmp_control(
    arm: Arm,
    *,
    move_range: float,
    move_steps: int,
    raw_period: int,
    raw_horizon: int,
    success: Callable[[], bool],
) -> DmpControl:
    """DMP decisions of `RAW_STEPS_PER_DECISION` raw control periods each, over the low-level steps of a
    raw episode; the goal offset and weights reach as far as a move primitive travels in a decision's
    low-level steps (`move_range` over `move_steps`; see `raps.controls.dmp`)."""
    steps = RAW_STEPS_PER_DECISION * raw_period
    return DmpControl(
        arm,
        DmpLayout(reach=move_range * steps / move_steps),
        decision_steps=steps,
        probe_every=raw_period,
        horizon=dmp_horizon(raw_horizon),
        success=success,
    )


def dmp_horizon(raw_horizon: int) -> int:
    """DMP decisions per episode: the raw episode's control periods, `RAW_STEPS_PER_DECISION` each."""
    per = RAW_STEPS_PER_DECISION
    if raw_horizon % per:
        raise ValueError(f"the raw horizon {raw_horizon} is not a multiple of {per} raw steps per decision")
    return raw_horizon // per


__all__ = [
    "DAMPING_RATIO",
    "RAW_STEPS_PER_DECISION",
    "SKILL_CONTROLS",
    "STIFFNESS",
    "Dmp",
    "DmpControl",
    "DmpLayout",
    "PRIOR_CONTROLS",
    "PriorControl",
    "ImpedanceDriver",
    "VicesControl",
    "VicesLayout",
    "dmp_control",
    "dmp_horizon",
    "vices_control",
]
