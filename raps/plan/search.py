"""The cross-entropy method (CEM) over the flat primitive action, with the simulator as its model.

A candidate is a sequence of flat actions (the env's hybrid action: one score per primitive, the
highest picks it, then every primitive's arguments, all in [-1, 1]). CEM samples candidates from an
independent Gaussian per entry (clipped to [-1, 1]), ranks them by their rollout's best ranking value
(`raps.plan.rollouts`), and refits mean and spread to the best few (the elites, which also stay in the
next round's ranking: rollouts are deterministic, so their scores are known). It stops as soon as one
rollout succeeds under the sparse success, or when the budget is spent.

Two variants (`method`):

* "horizon": CEM over the whole horizon at once (H x action-size entries), every rollout from the
  reset state;
* "receding": one CEM per decision over the remaining decisions, from the state the chosen prefix
  reached (a snapshot), warm-started from the previous decision's mean shifted by one; the best
  candidate's first action is kept and the next decision plans from there. The budget is shared out
  evenly over the decisions still to plan.

A success found by either is a prefix plus a candidate cut after its successful primitive; `plan`
checks it from a fresh reset in a fresh env under the sparse reward before calling it solved.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from raps.plan.rollouts import EnvSpec, Rollouts

METHODS = ("horizon", "receding")

#: Sampling spread at the start (the action box is [-1, 1]) and its floor.
INITIAL_STD, MIN_STD = 0.7, 0.05
#: Weight of the elites' statistics in each refit (the rest: the previous mean / spread).
SMOOTHING = 0.8


@dataclass(frozen=True)
class PlannerConfig:
    method: str = "receding"
    seed: int = 0
    #: Rollouts in all (None: no limit, then `budget_seconds` must be given).
    budget_rollouts: int | None = 400
    #: Wall-clock seconds in all (None: no limit); results then depend on the machine's speed.
    budget_seconds: float | None = None
    population: int = 32
    elites: int = 6
    workers: int = 1

    def check(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method={self.method!r} is not allowed; choose one of {list(METHODS)}")
        if self.budget_rollouts is None and self.budget_seconds is None:
            raise ValueError("give a budget: budget_rollouts or budget_seconds (or both)")
        if self.budget_rollouts is not None and (
            not isinstance(self.budget_rollouts, (int, np.integer)) or self.budget_rollouts < 1
        ):
            raise ValueError(f"budget_rollouts must be a positive integer, got {self.budget_rollouts!r}")
        if self.budget_seconds is not None and not (
            np.isfinite(self.budget_seconds) and self.budget_seconds > 0
        ):
            raise ValueError(f"budget_seconds must be a positive number, got {self.budget_seconds!r}")
        for name in ("population", "elites", "workers"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if self.elites > self.population:
            raise ValueError(f"elites ({self.elites}) must not exceed population ({self.population})")


@dataclass
class Search:
    """What a search found: the best action sequence (solved or not) and its cost."""

    actions: np.ndarray
    solved_in_search: bool
    score: float
    rollouts: int = 0
    primitive_steps: int = 0
    seconds: float = 0.0
    #: Rollouts up to and including the first successful one (a round's batch runs whole, so
    #: `rollouts` counts the rest of its batch too); None: no success.
    first_success: int | None = None
    #: Best score after each CEM round (for reading how the search went).
    trace: list[float] = field(default_factory=list)


class _Budget:
    def __init__(self, cfg: PlannerConfig):
        self.cfg, self.start, self.used = cfg, time.perf_counter(), 0

    def left(self) -> float:
        """Rollouts still allowed (inf without a rollout budget); 0 once the time is up."""
        if self.cfg.budget_seconds is not None and self.elapsed() >= self.cfg.budget_seconds:
            return 0
        return np.inf if self.cfg.budget_rollouts is None else self.cfg.budget_rollouts - self.used

    def elapsed(self) -> float:
        return time.perf_counter() - self.start


def _cem(
    rollouts: Rollouts,
    prefix: np.ndarray,
    mean: np.ndarray,
    rng: np.random.Generator,
    budget: _Budget,
    cfg: PlannerConfig,
    stop_after: float,
    stop_at: float,
    search: Search,
) -> tuple[np.ndarray, float, np.ndarray, int | None]:
    """CEM over suffixes of mean's shape from `prefix`'s state until a success, the budget, `stop_after`
    rollouts of this call or the clock's `stop_at` (perf_counter seconds). Returns (best suffix, its
    score, the final mean, the index of the successful primitive in the best suffix or None)."""
    std = np.full_like(mean, INITIAL_STD)
    kept: list[tuple[float, np.ndarray]] = []  # the elites so far, (score, suffix)
    spent = 0
    while True:
        n = int(min(cfg.population, budget.left(), stop_after - spent))
        if n < 1 or (spent and time.perf_counter() >= stop_at):
            break
        samples = np.clip(mean + std * rng.standard_normal((n, *mean.shape)), -1.0, 1.0)
        outcomes = rollouts.run(prefix, samples)
        spent += n
        budget.used += n
        search.rollouts += n
        search.primitive_steps += sum(o.primitive_steps for o in outcomes)
        for j, (suffix, o) in enumerate(zip(samples, outcomes)):
            if o.success_at is not None:  # the first success in sampling order: deterministic
                search.first_success = search.rollouts - n + j + 1
                search.trace.append(np.inf)
                return suffix, np.inf, mean, o.success_at
        ranked = sorted(kept + [(o.score(), s) for s, o in zip(samples, outcomes)], key=lambda p: -p[0])
        kept = ranked[: cfg.elites]
        search.trace.append(kept[0][0])
        elite = np.stack([s for _, s in kept])
        mean = SMOOTHING * elite.mean(axis=0) + (1 - SMOOTHING) * mean
        std = np.maximum(SMOOTHING * elite.std(axis=0) + (1 - SMOOTHING) * std, MIN_STD)
    if not kept:
        return mean, -np.inf, mean, None
    return kept[0][1], kept[0][0], mean, None


def search(spec: EnvSpec, cfg: PlannerConfig) -> Search:
    """Run the planner on the task of `spec` (see the module docstring)."""
    cfg.check()
    rng = np.random.default_rng(cfg.seed)
    budget = _Budget(cfg)
    rollouts = Rollouts(spec, cfg.workers)
    try:
        horizon, size = rollouts.local.horizon, rollouts.local.action_size
        result = Search(np.zeros((0, size)), False, -np.inf)
        if cfg.method == "horizon":
            start, mean = np.zeros((0, size)), np.zeros((horizon, size))
            best, score, _, at = _cem(rollouts, start, mean, rng, budget, cfg, np.inf, np.inf, result)
            result.actions = best if at is None else best[: at + 1]
            result.solved_in_search, result.score = at is not None, score
        else:
            prefix, mean = np.zeros((0, size)), np.zeros((horizon, size))
            for t in range(horizon):
                # An even share of what is left, in rollouts and in time, for each decision still to plan.
                share = max(1.0, budget.left() / (horizon - t))
                stop_at = np.inf
                if cfg.budget_seconds is not None:
                    left = cfg.budget_seconds - budget.elapsed()
                    stop_at = time.perf_counter() + left / (horizon - t)
                best, score, mean, at = _cem(rollouts, prefix, mean, rng, budget, cfg, share, stop_at, result)
                if at is not None:
                    prefix = np.concatenate([prefix, best[: at + 1]])
                    result.solved_in_search, result.score = True, score
                    break
                prefix = np.concatenate([prefix, best[:1]])
                result.score = score
                mean = mean[1:]
                if budget.left() < 1:
                    prefix = np.concatenate([prefix, best[1:]])  # the rest of the best candidate
                    break
            result.actions = prefix
        result.seconds = budget.elapsed()
        return result
    finally:
        rollouts.close()
