"""Rollouts of candidate primitive sequences from a decision's state, in this process or in worker
processes that each own an env.

A rollout starts from the state reached by a *prefix* (the actions already chosen, from the task's
reset) and runs a candidate *suffix* until the task succeeds or the episode ends. Its value is the
planner's privileged ranking signal after each primitive (`value_of`): the suite's dense reward where
it ships one (Meta-World's shaped reward, robosuite's staged reward), else the goal distances (Kitchen:
subtasks completed minus the joint distance still to go). Success is the ordinary sparse success of
`info["success"]`.

How the prefix's state is reached: on the suites of `raps.plan.snapshot.STATE_SUITES` from a snapshot
(saved the first time the prefix is reached, then restored); elsewhere by resetting and replaying the
prefix. Both give the same state bit for bit (deterministic resets; the snapshot's exactness is
tested), so a rollout's outcome depends only on (prefix, suffix), never on which worker ran it or what
it ran before, and a seeded planner makes the same plan with any number of workers.
"""

from __future__ import annotations

import multiprocessing as mp
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from raps.plan import snapshot

#: Prefix states a rollout process keeps (the receding planner needs one per decision).
CACHE_SIZE = 16


@dataclass(frozen=True)
class EnvSpec:
    """Everything that builds the planning env and its reset: the same as the replay's, but the reward
    mode (the dense reward where the task offers one, for the ranking signal)."""

    task: str
    task_seed: int
    horizon: int | None = None
    robot: str | None = None
    start_offset: tuple[float, float, float] | None = None

    def reset_options(self) -> dict:
        return {} if self.start_offset is None else {"start_offset": list(self.start_offset)}

    def make(self, reward: str = "sparse", **kwargs):
        import raps

        return raps.make(
            self.task,
            control="primitives",
            obs="state",
            horizon=self.horizon,
            robot=self.robot,
            seed=self.task_seed,
            reward=reward,
            **kwargs,
        )


def ranking(task_id: str) -> str:
    """What ranks candidates on `task_id`: "dense" (the suite's shaped reward) or "distance" (goal
    distances); a ValueError names what is missing where the task has neither."""
    from raps.suites import info, split_task_id

    facts = info(task_id)
    if "dense" in facts.rewards:
        return "dense"
    if split_task_id(task_id)[0] == "kitchen":
        return "distance"
    raise ValueError(
        f"the planner ranks candidates by a dense reward or goal distances; {task_id} offers rewards "
        f"{list(facts.rewards)} and no goal distances"
    )


def value_of(env, reward: float, rank: str) -> float:
    """The ranking value of the state a step ended in (higher is better)."""
    if rank == "dense":
        return float(reward) if np.isfinite(reward) else -np.inf
    task = env.unwrapped.task
    done = task.completed()
    left = [t for t in (task.subtasks or (task.name,)) if t not in done]
    return float(len(done) - sum(task.distance(t) for t in left))


@dataclass
class Outcome:
    """One rollout: ranking values after each primitive run, and the index of the first primitive whose
    step succeeded (None: none did)."""

    values: list[float]
    success_at: int | None
    #: Primitive steps simulated for it, the prefix's replay included.
    primitive_steps: int

    def score(self) -> float:
        return max(self.values) if self.values else -np.inf


@dataclass
class Simulator:
    """One planning env and its cache of prefix states."""

    spec: EnvSpec
    rank: str = field(init=False)

    def __post_init__(self):
        self.rank = ranking(self.spec.task)
        self.env = self.spec.make(reward="dense" if self.rank == "dense" else "sparse")
        self.unwrapped = self.env.unwrapped
        self.suite = self.spec.task.split("-", 1)[0]
        self.use_snapshots = self.suite in snapshot.STATE_SUITES
        self._cache: OrderedDict[bytes, snapshot.Snapshot] = OrderedDict()
        self.action_size = int(self.unwrapped.action_space.shape[0])
        self.horizon = int(self.unwrapped.horizon)

    def _reset(self) -> None:
        self.env.reset(seed=self.spec.task_seed, options=self.spec.reset_options())

    def _goto(self, prefix: np.ndarray) -> int:
        """Bring the env to the state after `prefix`; returns the primitive steps simulated for it."""
        if not self.use_snapshots:
            self._reset()
            for a in prefix:
                self.env.step(a)
            return len(prefix)
        key = np.ascontiguousarray(prefix, dtype=np.float64).tobytes()
        if key in self._cache:
            self._cache.move_to_end(key)
            snapshot.restore(self.unwrapped, self._cache[key])
            return 0
        if len(prefix) == 0:
            self._reset()
            steps = 0
        else:
            steps = self._goto(prefix[:-1]) + 1
            self.env.step(prefix[-1])
        self._cache[key] = snapshot.save(self.unwrapped)
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return steps

    def rollout(self, prefix: np.ndarray, suffix: np.ndarray) -> Outcome:
        steps = self._goto(prefix)
        values, success_at = [], None
        for i, action in enumerate(suffix):
            _, reward, terminated, truncated, info = self.env.step(action)
            steps += 1
            values.append(value_of(self.env, reward, self.rank))
            if info["success"]:
                success_at = i
                break
            if terminated or truncated:
                break
        return Outcome(values, success_at, steps)

    def close(self) -> None:
        self.env.close()


_WORKER: Simulator | None = None


def _init_worker(spec: EnvSpec) -> None:
    global _WORKER
    _WORKER = Simulator(spec)


def _run_chunk(prefix: np.ndarray, suffixes: np.ndarray) -> list[Outcome]:
    return [_WORKER.rollout(prefix, s) for s in suffixes]


class Rollouts:
    """Runs batches of rollouts, in this process (workers=1) or spread over `workers` processes (each
    builds its own env; the batch's order is kept)."""

    def __init__(self, spec: EnvSpec, workers: int = 1):
        self.local = Simulator(spec)  # also the one that checks the task and its ranking signal
        self.workers = int(workers)
        self._pool = None
        if self.workers > 1:
            self._pool = mp.get_context("spawn").Pool(self.workers, _init_worker, (spec,))

    def run(self, prefix: np.ndarray, suffixes: np.ndarray) -> list[Outcome]:
        if self._pool is None:
            return [self.local.rollout(prefix, s) for s in suffixes]
        chunks = [c for c in np.array_split(suffixes, self.workers) if len(c)]
        out: list[Outcome] = []
        for part in self._pool.starmap(_run_chunk, [(prefix, c) for c in chunks]):
            out += part
        return out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
        self.local.close()
