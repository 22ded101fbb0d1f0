"""The domain of every `raps train` config field, by dotted name (`total_steps`, `sac.batch_size`), checked
generically by `check_domains` before anything runs (`raps.train.validate`; `raps sweep --dry-run`
validates every trial through it). A bad value is a ValueError that names the field, the value and what
is allowed. Torch-free.

`DOMAINS` holds one entry per dataclass field of `TrainConfig` and its nested SAC, PPO and Dreamer
configs; `tests/test_train_domains.py` fails for a field without one, so a new field is declared here
with the config. A domain says what a value may be on its own; what depends on other fields (a feature
the algorithm lacks, a primitive the task does not offer) is checked by `raps.train.validate` after it.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from raps.agents.config import ALGOS, CONTROLS, DUMMIES, OBSERVATIONS
from raps.agents.dreamer.config import RAW_ACTOR_DISTS
from raps.agents.sb3.config import GOAL_STRATEGIES

#: Seeds go to NumPy's legacy global seeding (SB3), which takes 0 to 2**32 - 1; runs add small offsets.
MAX_SEED = 2**31 - 1


class Domain:
    """The values one field may take; `allowed` says which, in the words of the error message."""

    allowed: str

    def accepts(self, value) -> bool:
        raise NotImplementedError

    def check(self, name: str, value) -> None:
        if not self.accepts(value):
            raise ValueError(f"{name} must be {self.allowed}, got {value!r}")


def _is_int(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_real(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


@dataclass(frozen=True)
class Integer(Domain):
    """An integer from `low` to `high` (inclusive; None: unbounded); `optional`: None too."""

    low: int | None = None
    high: int | None = None
    optional: bool = False
    what: str | None = None

    @property
    def allowed(self) -> str:
        if self.what is not None:
            return self.what
        if self.high is None:
            base = {1: "a positive integer", 0: "a non-negative integer"}.get(
                self.low, "an integer" if self.low is None else f"an integer >= {self.low}"
            )
        else:
            base = f"an integer from {self.low} to {self.high}"
        return f"{base} or None" if self.optional else base

    def accepts(self, value) -> bool:
        if value is None:
            return self.optional
        if not _is_int(value):
            return False
        return (self.low is None or value >= self.low) and (self.high is None or value <= self.high)


@dataclass(frozen=True)
class Real(Domain):
    """A finite number (ints too) from `low` to `high`; `open_low` / `open_high` exclude the bound."""

    low: float = -math.inf
    high: float = math.inf
    open_low: bool = False
    open_high: bool = False
    optional: bool = False
    what: str | None = None

    @property
    def allowed(self) -> str:
        if self.what is not None:
            return self.what
        if self.high == math.inf:
            base = (
                "a positive finite number"
                if self.low == 0 and self.open_low
                else f"a finite number {'>' if self.open_low else '>='} {self.low:g}"
            )
        else:
            left, right = "(" if self.open_low else "[", ")" if self.open_high else "]"
            base = f"a number in {left}{self.low:g}, {self.high:g}{right}"
        return f"{base} or None" if self.optional else base

    def accepts(self, value) -> bool:
        if value is None:
            return self.optional
        if not _is_real(value) or not math.isfinite(value):
            return False
        above = value > self.low if self.open_low else value >= self.low
        below = value < self.high if self.open_high else value <= self.high
        return above and below


@dataclass(frozen=True)
class Choice(Domain):
    """One of `values` (strings compare as such: True is not 1)."""

    values: tuple

    @property
    def allowed(self) -> str:
        return f"one of {list(self.values)}"

    def accepts(self, value) -> bool:
        return isinstance(value, str) and value in self.values

    def check(self, name: str, value) -> None:
        if not self.accepts(value):
            raise ValueError(f"{name}={value!r} is not allowed; choose one of {list(self.values)}")


@dataclass(frozen=True)
class Flag(Domain):
    allowed: str = "True or False"

    def accepts(self, value) -> bool:
        return isinstance(value, bool)


@dataclass(frozen=True)
class Rule(Domain):
    """A domain said in words and tested by a function (names checked against a registry later, paths)."""

    allowed: str
    test: Callable[[Any], bool]

    def accepts(self, value) -> bool:
        return self.test(value)


def _sizes(value) -> bool:
    return isinstance(value, (tuple, list)) and len(value) > 0 and all(_is_int(v) and v >= 1 for v in value)


def _names(value) -> bool:
    if value is None or isinstance(value, str):
        return True
    return isinstance(value, (tuple, list)) and all(isinstance(v, str) for v in value)


def _ent_coef(value) -> bool:
    """SB3's spelling: "auto", "auto_<initial value>" (learned) or a fixed value, each > 0."""
    if not isinstance(value, str):
        return False
    if value == "auto":
        return True
    try:
        number = float(value.removeprefix("auto_"))
    except ValueError:
        return False
    return math.isfinite(number) and number > 0


def _text(value) -> bool:
    return isinstance(value, str) and value != ""


def _increasing_steps(value) -> bool:
    if value is None:
        return True
    if not isinstance(value, (tuple, list)) or not value:
        return False
    if not all(isinstance(v, numbers.Integral) and not isinstance(v, bool) and v > 0 for v in value):
        return False
    return all(a < b for a, b in zip(value, value[1:]))


def _path(value) -> bool:
    return value is None or (isinstance(value, (str, Path)) and str(value) != "")


POSITIVE = Integer(1)
COUNT = Integer(0)
RATE = Real(0, open_low=True)
SHARE = Real(0, 1)
DISCOUNT = Real(0, 1, open_low=True, optional=True, what="a discount in (0, 1] or None (the default)")
NET = Rule("a non-empty list of positive layer widths, e.g. 256 256", _sizes)

#: `TrainConfig`'s own fields.
TRAIN: dict[str, Domain] = {
    "task": Rule("a task id (raps tasks lists them)", _text),
    "robot": Rule("an arm name or None (the suite's default)", lambda v: v is None or _text(v)),
    "controller": Rule("a controller name or None (the suite's default)", lambda v: v is None or _text(v)),
    "algo": Choice(ALGOS),
    "control": Choice(CONTROLS),
    "prior": Rule("a prior directory (raps prior train --out DIR) or None", _path),
    "obs": Choice(OBSERVATIONS),
    "reward": Choice(("sparse", "dense", "progress")),
    "start_noise": Real(0, 0.5, what="between 0 and 0.5 (m)"),
    "start_fraction": Real(0, 1, open_low=True, what="a share in (0, 1]"),
    "total_steps": POSITIVE,
    "seed": Integer(0, MAX_SEED),
    "task_seed": Integer(
        0, MAX_SEED, optional=True, what=f"an int or None (the run's seed), 0 to {MAX_SEED}"
    ),
    "run_dir": Rule("a directory path or None (the default)", _path),
    "resume": Flag(),
    "force": Flag(),
    "device": Choice(("auto", "cpu", "cuda")),
    "horizon": Integer(1, optional=True),
    "image_size": Integer(36, 512, optional=True, what="None or an integer from 36 to 512 (pixels)"),
    "frame_stack": POSITIVE,
    "log_every": POSITIVE,
    "eval_every": POSITIVE,
    "eval_count": Integer(
        1, optional=True, what="a positive integer (evaluations over the budget) or None (eval_every)"
    ),
    "eval_at": Rule("None or increasing positive env steps, e.g. 1250 2500 3750", _increasing_steps),
    "eval_episodes": POSITIVE,
    "eval_starts": Choice(("reset", "offsets")),
    "eval_start_radius": Real(0, 0.5, open_low=True, what="a number in (0, 0.5] (m)"),
    "checkpoint_every": POSITIVE,
    "video": Flag(),
    "max_minutes": Real(0, open_low=True, optional=True, what="a positive number of minutes or None"),
    "max_cpu_minutes": Real(
        0, open_low=True, optional=True, what="a positive number of CPU minutes per CPU held, or None"
    ),
    "dummy": Choice(tuple(DUMMIES)),
    "primitive_set": Rule("primitive names (a,b,c) or None", _names),
    "progress": Flag(),
    "reproducible": Flag(),
}

SAC: dict[str, Domain] = {
    "learning_rate": RATE,
    "ent_coef_learning_rate": RATE,
    "batch_size": POSITIVE,
    "buffer_size": Integer(1, optional=True),
    "learning_starts": COUNT,
    "tau": Real(0, 1, open_low=True),
    "target_update_interval": POSITIVE,
    "train_freq": POSITIVE,
    "gradient_steps": POSITIVE,
    "net_arch": NET,
    "ent_coef": Rule(
        "'auto', 'auto_<initial value>' or a fixed value, each > 0 (e.g. auto_0.1, 0.05)", _ent_coef
    ),
    "gamma": DISCOUNT,
    "demos": COUNT,
    "demo_start_noise": Real(0, 0.5, what="between 0 and 0.5 (m)"),
    "demo_plans": Rule("a directory of plan files (raps plan --save) or None", _path),
    "bc_steps": COUNT,
    "bc_learning_rate": RATE,
    "critic_warmup": COUNT,
    "her": Flag(),
    "her_goals": POSITIVE,
    "her_strategy": Choice(GOAL_STRATEGIES),
    "primitive_explore": Real(0, 1, what="a probability between 0 and 1"),
    "self_imitation": Real(0, what="a finite weight >= 0"),
    "self_imitation_filter": Flag(),
    "self_imitation_capacity": POSITIVE,
    "target_divergence": Real(0, open_low=True),
    "prior_init_steps": COUNT,
}

PPO: dict[str, Domain] = {
    "learning_rate": RATE,
    "n_envs": POSITIVE,
    "n_steps": POSITIVE,
    "n_minibatches": POSITIVE,
    "n_epochs": POSITIVE,
    "clip_range": RATE,
    "ent_coef": Real(0),
    "vf_coef": Real(0),
    "max_grad_norm": RATE,
    "gae_lambda": SHARE,
    "net_arch": NET,
    "gamma": DISCOUNT,
}

DREAMER: dict[str, Domain] = {
    "model_lr": RATE,
    "actor_lr": RATE,
    "value_lr": RATE,
    "lambda_": SHARE,
    "entropy": Real(0),
    "target_update_every": POSITIVE,
    "reward_scale": RATE,
    "discount_scale": Real(0),
    "kl_balance": SHARE,
    "free_nats": Real(0),
    "model_hidden": POSITIVE,
    "deter": POSITIVE,
    "stoch": POSITIVE,
    "rssm_hidden": POSITIVE,
    "actor_layers": POSITIVE,
    "value_layers": POSITIVE,
    "grad_clip": RATE,
    "imag_horizon": Integer(1, optional=True),
    "batch_size": Integer(1, optional=True),
    "batch_length": Integer(2, optional=True),
    "prefill": COUNT,
    "train_every": Integer(1, optional=True),
    "train_steps": POSITIVE,
    "explore_p_random": SHARE,
    "explore_arg_noise": Real(0),
    "n_envs": Integer(1, optional=True),
    "raw_actor_dist": Choice(RAW_ACTOR_DISTS),
    "compile": Flag(),
}

#: Every field's domain, by dotted name.
DOMAINS: dict[str, Domain] = {
    **TRAIN,
    **{f"sac.{k}": d for k, d in SAC.items()},
    **{f"ppo.{k}": d for k, d in PPO.items()},
    **{f"dreamer.{k}": d for k, d in DREAMER.items()},
}


def config_values(cfg, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(dotted name, value) of every field of `cfg`, nested configs flattened."""
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            yield from config_values(value, f"{prefix}{f.name}.")
        else:
            yield prefix + f.name, value


def undeclared(cfg) -> list[str]:
    """Fields of `cfg` without a domain in `DOMAINS`."""
    return [name for name, _ in config_values(cfg) if name not in DOMAINS]


def check_domains(cfg) -> None:
    """Every field's value in its domain (ValueError naming the first that is not)."""
    for name, value in config_values(cfg):
        domain = DOMAINS.get(name)
        if domain is not None:  # a field without one fails tests/test_train_domains.py
            domain.check(name, value)
