"""What every behaviour prior is: the `BehaviourPrior` protocol the controls drive, and a saved prior's
directory (`prior.json` + `model.pt` + `checkpoints/`), read here without torch.

A learned prior turns a latent action z of the RL agent into raw actions of a suite:

* control="spirl": z is a skill (SPiRL-CL); `begin(z, state)` starts it and `action(state)` decodes
  the next raw action closed loop, for `steps_per_decision` (10) raw control periods; `prior(states)`
  is the learned skill prior p(z | s) that SAC's KL term pulls the policy towards.
* control="parrot": z is the latent of a state-conditioned normalizing flow (PARROT); one z drives one
  raw control period (`steps_per_decision` 1) and `prior` is None (the flow's base distribution is
  the prior: z = 0 is its most likely behaviour).

The RL agent acts in Box(-1, 1, (latent_dim,)); the control scales its action by `latent_bound`
before `begin`, so the agent reaches z in [-latent_bound, latent_bound]^latent_dim.

A saved prior is a directory:

    prior.json       format, method, the method's config, the dataset (id, metadata: task, suite,
                     control, source, seeds), state_dim, action_dim, latent_dim, latent_bound,
                     steps_per_decision, steps_done, seed, commit, machine, the held-out metrics
    model.pt         the trained model (torch state dict; state normalisation statistics included)
    checkpoints/     step_<n>.pt: model, optimizer, generator state, counters (exact resume)
    tb/              TensorBoard events

This module imports neither torch nor minari.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    import torch

#: prior.json's format tag.
FORMAT = "raps-prior/1"
#: The methods a prior directory may hold; control="<method>" runs a prior of that method.
METHOD_NAMES = ("spirl", "parrot")
#: Raw control periods one decision spans, per method (the static horizons of `raps.suites.info`;
#: a prior's own `steps_per_decision` decides at run time).
STEPS_PER_DECISION = {"spirl": 10, "parrot": 1}
PRIOR_FILE = "prior.json"
MODEL_FILE = "model.pt"
#: prior.json's mark of a training that has not finished (`raps.priors.training.fit` drops it last).
IN_PROGRESS = "in_progress"


@runtime_checkable
class BehaviourPrior(Protocol):
    """A trained behaviour prior as the controls use it (see the module docstring)."""

    method: str
    latent_dim: int
    latent_bound: float
    steps_per_decision: int
    state_dim: int
    action_dim: int

    def reset(self) -> None:
        """Episode start."""

    def begin(self, z: np.ndarray, state: np.ndarray) -> None:
        """Start of a decision: z (latent_dim,) in [-latent_bound, latent_bound], the env's state."""

    def action(self, state: np.ndarray) -> np.ndarray:
        """The raw action (action_dim,) for the current raw control period, clipped to [-1, 1]."""

    def prior(self, states: torch.Tensor) -> torch.distributions.Distribution | None:
        """SPiRL: p(z | s) for a batch of states (SAC's KL target); PARROT: None."""


@dataclass(frozen=True)
class PriorInfo:
    """What prior.json says, read without torch (the checks of a prior against a task use it)."""

    path: Path
    method: str
    suite: str
    task: str
    dataset: str
    state_dim: int
    action_dim: int
    latent_dim: int
    latent_bound: float
    steps_per_decision: int
    steps_done: int
    record: dict

    @property
    def sha256(self) -> str:
        """Hash of prior.json as stored (a run's config.json records it)."""
        return hashlib.sha256((self.path / PRIOR_FILE).read_bytes()).hexdigest()


def read_info(path, *, finished: bool = True) -> PriorInfo:
    """The PriorInfo of a saved prior directory; a clear ValueError if it is not one, or, with
    `finished` (what every control needs), if its training has not finished."""
    if path is None or str(path) == "":
        raise ValueError("no prior given: pass prior=PATH, a directory written by raps prior train")
    path = Path(path)
    file = path / PRIOR_FILE
    if not path.is_dir():
        raise ValueError(
            f"prior {str(path)!r} is not a directory (a prior is one written by raps prior train)"
        )
    if not file.is_file():
        raise ValueError(
            f"prior {str(path)!r} has no {PRIOR_FILE}; is it a directory written by raps prior train?"
        )
    try:
        record = json.loads(file.read_text())
    except ValueError as e:
        raise ValueError(f"{file} is not valid JSON: {e}") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        got = record.get("format") if isinstance(record, dict) else type(record).__name__
        raise ValueError(f"{file}: format {got!r}, expected {FORMAT!r}")
    method = record.get("method")
    if method not in METHOD_NAMES:
        raise ValueError(f"{file}: method {method!r} is not one of {list(METHOD_NAMES)}")
    if finished and record.get(IN_PROGRESS):
        raise ValueError(
            f"prior {str(path)!r} is still in training (step {record.get('steps_done', 0)} of "
            f"{record.get('config', {}).get('steps', '?')}; a run was stopped or is running): finish it "
            "with raps prior train ... --resume before using it"
        )
    if finished and not float(record.get("latent_bound", 0)) > 0:
        raise ValueError(f"{file}: latent_bound {record.get('latent_bound')!r} must be a positive number")
    data = record.get("dataset", {}).get("metadata", {})
    return PriorInfo(
        path=path,
        method=method,
        suite=str(data.get("suite", "")),
        task=str(data.get("task", "")),
        dataset=str(record.get("dataset", {}).get("id", "")),
        state_dim=int(record["state_dim"]),
        action_dim=int(record["action_dim"]),
        latent_dim=int(record["latent_dim"]),
        latent_bound=float(record["latent_bound"]),
        steps_per_decision=int(record["steps_per_decision"]),
        steps_done=int(record.get("steps_done", 0)),
        record=record,
    )


def check_compatible(prior, *, control: str, suite: str, state_dim: int, action_dim: int) -> None:
    """Raise a ValueError naming every difference between a prior (a `PriorInfo`, or a
    `BehaviourPrior` object: its `suite` is compared where it has one) and the task it is to drive."""
    label = getattr(prior, "path", None) or type(prior).__name__
    wrong = []
    if prior.method != control:
        wrong.append(f"it is a {prior.method!r} prior, control={control!r} needs a {control!r} one")
    prior_suite = getattr(prior, "suite", None)
    if prior_suite and prior_suite != suite:
        wrong.append(f"it was trained on the {prior_suite!r} suite, the task is a {suite!r} one")
    if int(prior.state_dim) != state_dim:
        wrong.append(f"its state size is {prior.state_dim}, the task's {state_dim}")
    if int(prior.action_dim) != action_dim:
        wrong.append(f"its raw action size is {prior.action_dim}, the task's {action_dim}")
    if wrong:
        raise ValueError(f"prior {str(label)!r} does not fit this task: " + "; ".join(wrong))


def decision_horizon(raw_horizon: int, steps_per_decision: int) -> int:
    """Decisions per episode under a prior control: the raw episode's periods, `steps_per_decision` each."""
    if steps_per_decision < 1 or raw_horizon % steps_per_decision:
        raise ValueError(
            f"the raw horizon {raw_horizon} is not a multiple of the prior's {steps_per_decision} raw "
            "steps per decision"
        )
    return raw_horizon // steps_per_decision


__all__ = [
    "FORMAT",
    "IN_PROGRESS",
    "METHOD_NAMES",
    "MODEL_FILE",
    "PRIOR_FILE",
    "STEPS_PER_DECISION",
    "BehaviourPrior",
    "PriorInfo",
    "check_compatible",
    "decision_horizon",
    "read_info",
]
