"""SAC's and PPO's configs (torch-free: `raps.train` loads and validates configs without torch).

Defaults follow the paper's Tables 3 and 4. SACConfig's fields are flat (`--sac.her`, `--sac.demos`);
`raps.agents.sb3.options` groups the features among them and says what each one supports.
"""

from __future__ import annotations

from dataclasses import dataclass

#: SB3's goal-relabeling strategies (HER).
GOAL_STRATEGIES = ("future", "final", "episode")


@dataclass
class SACConfig:
    learning_rate: float = 2e-4
    """Actor, critic and encoder learning rate."""
    ent_coef_learning_rate: float = 1e-4
    """Learning rate of the entropy temperature (alpha; Table 3: 1e-4), when it is learned."""
    batch_size: int = 512
    buffer_size: int | None = None
    """Replay capacity in transitions. None: 1,000,000 from state; 100,000 from pixels (RAD/CURL's:
    a frame-stacked 64x64 observation is 49 KB, stored as obs and next obs, so 1M would need ~98 GB)."""
    learning_starts: int = 2500
    """Random warm-up steps before the first update."""
    tau: float = 0.01
    """Polyak averaging constant of the target critic."""
    target_update_interval: int = 2
    train_freq: int = 1
    gradient_steps: int = 1
    net_arch: tuple[int, ...] = (256, 256)
    ent_coef: str = "auto_0.1"
    """Entropy temperature: learned, starting at 0.1 (RAD/CURL's initial temperature)."""
    gamma: float | None = None
    """Discount; None = 1 - 1/H over primitives (the paper), 0.99 for raw actions."""
    demos: int = 0
    """Episodes of the task's scripted primitive solution put into the replay buffer before training
    (0: none, the paper's setting). For sparse-reward tasks that random exploration almost never
    solves; set `learning_starts` low with it. Over primitives only."""
    demo_start_noise: float = 0.0
    """Each demonstration starts with the hand moved by a uniform random offset of up to this many m per
    axis (reset option `start_offset`), so that the demonstrations cover more start states than the
    scene's one reset pose (0: from the reset pose)."""
    demo_plans: str | None = None
    """A directory of planner solutions (`raps plan --save`, e.g. docs/results/metaworld-50/plans) to
    demonstrate instead of the scripted solution: the task's successful plans at the run's placement
    (task_seed, else seed) that fit its horizon, cycled over the `demos` episodes."""
    bc_steps: int = 0
    """Gradient steps of behaviour cloning (squared error of the actor's deterministic action to the
    demonstrated one) before SAC starts, on the demonstrations only (0: none)."""
    bc_learning_rate: float = 1e-3
    critic_warmup: int = 0
    """Gradient steps that fit only the critic (SAC's soft Bellman loss; actor and temperature held) at the
    first update, on what the buffer holds then (0: none). With demonstrations and behaviour cloning, SAC's
    first actor updates otherwise follow the gradient of a critic still near its random start and undo the
    cloned policy within a few hundred updates (robosuite Door, docs/results/robosuite/READING.md); after
    the warm-up the critic values the cloned behaviour, so they start from a critic that has learned it."""
    her: bool = False
    """Hindsight experience replay (beyond the paper): stored transitions are also replayed with goals
    the object reached later in their episode, rewarded by the task's success test. Sparse reward, state
    observations, tasks whose success is an object-goal distance (`Task.goal_condition`)."""
    her_goals: int = 4
    """Relabeled goals per real one (SB3's n_sampled_goal: a share her_goals / (her_goals + 1) of each
    batch is relabeled)."""
    her_strategy: str = "future"
    """Where relabeled goals come from: "future" (later in the episode), "final" or "episode"."""
    primitive_explore: float = 0.0
    """After the warm-up, the probability that a step runs a uniformly random primitive instead of the
    policy's choice (its arguments stay the policy's sample), as the paper's Dreamer explores (0.3 there;
    0 here by default, as in the paper's SAC). Keeps trying other primitives once the policy's choice has
    become nearly deterministic. Over primitives only."""
    self_imitation: float = 0.0
    """Weight of self-imitation (beyond the paper; 0: off): SAC's actor loss gets a term that pulls the
    actor's deterministic action towards the actions of the agent's own successful training episodes
    (up to their first success), by squared error on the primitive scores and the chosen primitive's
    arguments, scaled by the batch's mean |Q| (at least 1) so that the weight does not depend on the
    reward's scale (as TD3+BC scales its Q term). SAC finds narrow solutions by chance, in a few
    training episodes, and then drifts off them; this keeps what worked. State observations only."""
    self_imitation_filter: bool = False
    """Imitate a stored action only where the critic values it above the actor's own action (the Q
    filter of Nair et al., 2018). Off by default: on sweep-into the policy held the goal without it and
    not with it (docs/benchmarks.md)."""
    self_imitation_capacity: int = 5000
    """Transitions of successful episodes kept for self-imitation (first in, first out)."""
    target_divergence: float = 5.0
    """control="spirl" only: the KL(pi(z|s) || p(z|s)) to the skill prior that the divergence weight
    (alpha, learned under `ent_coef`="auto_x") tracks, in nats; SPiRL's Kitchen value."""
    prior_init_steps: int = 500
    """control="spirl" only: gradient steps fitting the actor to the skill prior (minimising the KL on
    the warm-up's states) before SAC's first update, as SPiRL starts its policy from the prior (0:
    none). The warm-up's skills are drawn from the prior either way."""

    @classmethod
    def legacy_defaults(cls, saved: dict) -> dict:
        """Fields added later load as a saved config ran without them (`raps.runs.directory.from_json`):
        the temperature learned at the actor's rate."""
        return {"ent_coef_learning_rate": saved.get("learning_rate", 2e-4)}


@dataclass
class PPOConfig:
    learning_rate: float = 3e-4
    n_envs: int = 12
    n_steps: int = 50
    """Steps per env per rollout (a multiple of the primitive horizon keeps rollouts episode-aligned)."""
    n_minibatches: int = 10
    n_epochs: int = 4
    clip_range: float = 0.2
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    gae_lambda: float = 0.95
    net_arch: tuple[int, ...] = (256, 256)
    gamma: float | None = None
    """Discount; None = 1 - 1/H over primitives, 0.99 for raw actions."""


def replay_capacity(cfg: SACConfig, obs: str) -> int:
    """`cfg.buffer_size`, or its default for the observation kind."""
    if cfg.buffer_size is None:
        return 100_000 if obs == "pixels" else 1_000_000
    return cfg.buffer_size
