"""control="spirl" and control="parrot": a learned behaviour prior (`raps.priors`) as the action space.

Each env step takes z in Box(-1, 1, (latent_dim,)), scales it by the prior's `latent_bound`, starts a
decision with `prior.begin(z, state)`, then runs `steps_per_decision` raw control periods of the task,
each with `prior.action(state)` for the state at that period (closed loop), probing success after every
period as raw control does. An episode spans the raw episode: raw horizon / steps_per_decision
decisions (refused where that does not divide). The state is the task's own state vector, whatever the
env observes (pixels too).

This module imports no torch: the prior object is given, loaded by `raps.priors.load_prior`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from gymnasium import spaces

from raps.priors.base import METHOD_NAMES, BehaviourPrior, decision_horizon

#: Control modes driven by a learned prior (they need prior=PATH).
PRIOR_CONTROLS = METHOD_NAMES


class PriorControl:
    """A prior's latent action space over a task's raw control.

    raw_step: one raw action (clipped to `raw_space`) -> task success after it; raw_period: simulator
    steps of a raw action; raw_horizon: raw control periods per episode; state: the task's state vector;
    after_period: called after each raw period (a multi-task env records the subtasks complete then).
    """

    def __init__(
        self,
        prior: BehaviourPrior,
        *,
        raw_step: Callable[[np.ndarray], bool],
        raw_space: spaces.Box,
        raw_period: int,
        raw_horizon: int,
        state: Callable[[], np.ndarray],
        after_period: Callable[[], None] | None = None,
    ):
        self.prior, self.name = prior, prior.method
        self.steps_per_decision = int(prior.steps_per_decision)
        self.horizon = decision_horizon(raw_horizon, self.steps_per_decision)
        self.low_level_steps = self.steps_per_decision * int(raw_period)
        self.action_space = spaces.Box(-1.0, 1.0, (int(prior.latent_dim),), np.float32)
        self._raw_step, self._raw_space = raw_step, raw_space
        self._state, self._after_period = state, after_period
        #: The raw actions of the latest decision (steps_per_decision x action_dim), for tests and plots.
        self.last_actions: np.ndarray | None = None

    def reset(self) -> None:
        self.prior.reset()
        self.last_actions = None

    def step(self, action: np.ndarray) -> bool:
        z = float(self.prior.latent_bound) * np.asarray(action, dtype=np.float64)
        state = self._state()
        self.prior.begin(z.astype(np.float32), state)
        success, applied = False, []
        low, high = self._raw_space.low, self._raw_space.high
        for k in range(self.steps_per_decision):
            if k:
                state = self._state()
            raw = np.clip(np.asarray(self.prior.action(state), dtype=np.float64), low, high)
            applied.append(raw)
            success = bool(self._raw_step(raw)) or success
            if self._after_period is not None:
                self._after_period()
        self.last_actions = np.stack(applied)
        return success


__all__ = ["PRIOR_CONTROLS", "PriorControl"]
