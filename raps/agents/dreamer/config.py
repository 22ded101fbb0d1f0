"""Dreamer's configuration (torch-free: `raps.train` loads and validates configs without torch)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

#: Actor distributions over raw actions (see `raps.agents.dreamer.actors.ContinuousActor`).
RAW_ACTOR_DISTS = ("trunc_normal", "tanh_normal")

PAPER_BATCH_TRANSITIONS = 2500
"""Dreamer's 50 x 50 batch, which the paper keeps over primitives as 2500 / H whole episodes."""


def primitive_batch(horizon: int) -> tuple[int, int]:
    """(sequences, length) of the paper's batch over primitives: 2500 / H whole episodes (rounded down),
    each H + 1 observations long (the reset observation and one per primitive), i.e. 2500 primitive
    transitions as Dreamer's 50 x 50. H = 5: (500, 6); H = 15: (166, 16)."""
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ValueError(f"the primitive horizon must be a positive integer, got {horizon!r}")
    return max(1, PAPER_BATCH_TRANSITIONS // int(horizon)), int(horizon) + 1


@dataclass
class DreamerConfig:
    """Paper Table 2 (DreamerV2 settings) plus the RAPS-specific switches."""

    model_lr: float = 3e-4
    actor_lr: float = 8e-5
    value_lr: float = 8e-5
    lambda_: float = 0.95
    entropy: float = 1e-4
    target_update_every: int = 100
    reward_scale: float = 2.0
    discount_scale: float = 10.0
    kl_balance: float = 0.8
    free_nats: float = 1.0
    model_hidden: int = 400
    deter: int = 200
    stoch: int = 50
    rssm_hidden: int = 200
    actor_layers: int = 4
    value_layers: int = 3
    grad_clip: float = 100.0
    imag_horizon: int | None = None
    """None: the task horizon over primitives (5 or 15), 15 over raw actions."""
    batch_size: int | None = None
    """Sequences per batch; None: 2500 / H over primitives (500 for H = 5), 50 over raw actions."""
    batch_length: int | None = None
    """None: H + 1 (whole primitive episodes), 50 over raw actions. See batch_shape."""
    prefill: int = 2500
    """Random-action environment steps before training."""
    train_every: int | None = None
    """Environment steps between training phases. None: 1 over primitives (one update per primitive:
    with DreamerV2's 5, a 28-minute state run and a 118-minute pixel run on drawer-close did not learn;
    with 1 both did, in 11 and 29 minutes on 2 CPU cores, docs/benchmarks.md), 5 over raw actions."""
    train_steps: int = 1
    """Gradient updates per training phase."""
    explore_p_random: float = 0.3
    explore_arg_noise: float = 0.3
    n_envs: int | None = None
    """Environments collected in lockstep with batched policy calls. None: the paper's, 5 on Kitchen and
    10 on the other suites (`DreamerConfig.envs_for`)."""
    raw_actor_dist: Literal["trunc_normal", "tanh_normal"] = "trunc_normal"
    """Actor distribution over raw actions: "trunc_normal" (the paper's Table 2, DreamerV2's: a Normal
    truncated to [-1, 1], exact entropy) or "tanh_normal" (DreamerV1's, this project's earlier actor).
    Primitive arguments are tanh-normal either way (see HybridActor)."""
    compile: bool = False
    """torch.compile the world-model loss (CPU inductor). Measured on 2 CPU cores, 64x64 pixels, batch
    417 sequences x 6 (the throughput benchmark's batch then; training's is 500 x 6): ~100 s to compile
    for ~4% per update (pays off after ~170 updates), so off by default. Compiled code draws the RSSM's
    noise with inductor's own RNG, so its numbers differ from eager's."""

    def __post_init__(self):
        if self.raw_actor_dist not in RAW_ACTOR_DISTS:
            raise ValueError(
                f"dreamer.raw_actor_dist={self.raw_actor_dist!r} is not allowed; "
                f"choose one of {list(RAW_ACTOR_DISTS)}"
            )

    def batch_shape(self, hybrid: bool, horizon: int) -> tuple[int, int]:
        """(sequences, length) of a training batch: batch_size and batch_length where set, else the
        paper's primitive_batch(horizon) over primitives and Dreamer's 50 x 50 over raw actions. The
        trainer and `raps bench dreamer-throughput` both take their batch from here."""
        sequences, length = primitive_batch(horizon) if hybrid else (50, 50)
        return self.batch_size or sequences, self.batch_length or length

    def envs_for(self, task: str) -> int:
        """Parallel collection envs for `task`: `n_envs`, or the paper's 5 (Kitchen) / 10 (others)."""
        if self.n_envs is None:
            return 5 if task.startswith("kitchen-") else 10
        if not isinstance(self.n_envs, int) or isinstance(self.n_envs, bool) or self.n_envs < 1:
            raise ValueError(f"dreamer.n_envs must be a positive integer or None, got {self.n_envs!r}")
        return self.n_envs

    @classmethod
    def legacy_defaults(cls, saved: dict) -> dict:
        """Fields added later load as a saved config ran without them (`raps.runs.directory.from_json`):
        the raw actor was tanh-normal, collection used 10 envs."""
        return {"raw_actor_dist": "tanh_normal", "n_envs": 10}
