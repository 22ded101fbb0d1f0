"""Save and restore a `RapsEnv` between primitives, for the planner (privileged: the simulator is the
model).

What a state is made of, layer by layer:

* the physics: MuJoCo's integration state (`mj_getState` with `mjSTATE_INTEGRATION`: time, qpos, qvel,
  act, ctrl, applied forces, equality activations, mocap poses, user data, plugin state and the
  solver's warm start) and the warning counters (the env truncates on a new bad-qacc warning). Derived
  quantities (body poses, contacts) are not state: `RapsEnv.step` ends with `mj_forward` (every
  observation mode calls it), so a restore runs `mj_forward` too and the next primitive reads the same
  poses bit for bit. `mj_forward` also overwrites the warm start with its own accelerations, which
  differ from the original's in the last bits (the solver started elsewhere), so the saved warm start
  is set again after it;
* the Python-side bookkeeping of each layer: `RapsEnv` (step counter, completed subtasks, the
  progress potential), the suite's `Task` (cached observation, reward scale), its `Arm` (gripper
  command, the current phase's path, the calibrated mocap offset) and, on Meta-World, the Meta-World
  env object itself (its one-frame observation stack `_prev_obs`, the reward functions' latches such as
  `pickCompleted`/`reachCompleted`, the path length). These are plain values: numbers, strings, sets,
  tuples, arrays that own their memory. They are copied on save and put back on restore; everything
  else (MuJoCo objects, renderers, spaces, arrays that are views into MjData) is left alone.

`STATE_SUITES` lists the suites whose every layer is covered this way (verified by replaying a rollout
from a restored state against the original, `tests/test_plan.py`). Elsewhere (robosuite: its env and
controllers keep nested state of their own) the planner restores a decision's state by resetting and
replaying the actions that led to it (`ReplayRestore`), which is exact wherever resets are
deterministic, and only slower.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

#: Suites whose env state `Snapshot` captures completely (see the module docstring).
STATE_SUITES = ("metaworld", "kitchen")

_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
_SCALARS = (bool, int, float, str, bytes, type(None), np.generic)


def _plain(value: Any, depth: int = 0) -> bool:
    """Whether `value` is a plain value the snapshot copies (numbers, strings, owned arrays, and small
    containers of them)."""
    if isinstance(value, _SCALARS):
        return True
    if isinstance(value, np.ndarray):
        return value.base is None and value.dtype != object
    if depth < 3 and isinstance(value, (list, tuple, set, frozenset)):
        return all(_plain(v, depth + 1) for v in value)
    if depth < 3 and isinstance(value, dict):
        return all(isinstance(k, _SCALARS) and _plain(v, depth + 1) for k, v in value.items())
    return False


def _attributes(obj: Any) -> dict[str, Any]:
    return {k: copy.deepcopy(v) for k, v in vars(obj).items() if _plain(v)}


def _put_back(obj: Any, saved: dict[str, Any]) -> None:
    for k, v in saved.items():
        setattr(obj, k, copy.deepcopy(v))


def layers(env) -> list[Any]:
    """The Python objects whose attributes make up the env's state besides the physics."""
    task = env.task
    out = [env, task, task.arm]
    inner = getattr(task, "env", None)  # Meta-World's own env object
    if inner is not None:
        out.append(inner)
    return out


@dataclass
class Snapshot:
    physics: np.ndarray
    warnings: np.ndarray
    attributes: list[dict[str, Any]]


def save(env) -> Snapshot:
    """The state of `env` (a `RapsEnv`, between steps)."""
    model, data = env.task.model, env.task.data
    physics = np.empty(mujoco.mj_stateSize(model, _SPEC))
    mujoco.mj_getState(model, data, physics, _SPEC)
    warnings = np.array([(w.lastinfo, w.number) for w in data.warning], dtype=np.int64)
    return Snapshot(physics, warnings, [_attributes(obj) for obj in layers(env)])


def restore(env, snap: Snapshot) -> None:
    """Put `env` back into the state `snap` was saved in."""
    model, data = env.task.model, env.task.data
    mujoco.mj_setState(model, data, snap.physics, _SPEC)
    for w, (lastinfo, number) in zip(data.warning, snap.warnings):
        w.lastinfo, w.number = int(lastinfo), int(number)
    for obj, saved in zip(layers(env), snap.attributes):
        _put_back(obj, saved)
    mujoco.mj_forward(model, data)
    # mj_forward also writes its accelerations into the warm start (MuJoCo 3), and the solver's answer
    # depends on where it starts: put the saved warm start back, as the original's next step sees it.
    mujoco.mj_setState(model, data, snap.physics, _SPEC)


def physics_digest(env) -> str:
    """SHA-256 of the env's integration state: equal digests mean bit-identical physics."""
    import hashlib

    model, data = env.task.model, env.task.data
    physics = np.empty(mujoco.mj_stateSize(model, _SPEC))
    mujoco.mj_getState(model, data, physics, _SPEC)
    return hashlib.sha256(physics.tobytes()).hexdigest()
