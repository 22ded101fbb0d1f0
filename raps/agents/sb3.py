"""SAC and PPO through Stable-Baselines3 on the flat primitive Box (or raw actions).

Defaults follow the paper's Tables 3 and 4. Pixel observations go through the RAD/CURL-style encoder
(4 conv layers of 32 3x3 filters, the first with stride 2, a 50-D linear projection, LayerNorm, tanh),
without augmentation, on 4 stacked frames; state observations use SB3's MLP.

SAC from pixels shares the encoder as RAD/CURL do (`RADPolicy`): the critic owns it and trains it with
its TD loss; the actor reuses its conv layers, detached, under a 50-D projection of its own that the
actor's loss trains. The entropy temperature has its own learning rate (1e-4, Table 3), separate from
actor and critic's 2e-4.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.utils import update_learning_rate
from stable_baselines3.sac.policies import Actor, SACPolicy
from torch import nn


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
    bc_steps: int = 0
    """Gradient steps of behaviour cloning (squared error of the actor's deterministic action to the
    demonstrated one) before SAC starts, on the demonstrations only (0: none)."""
    bc_learning_rate: float = 1e-3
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


class PixelEncoder(BaseFeaturesExtractor):
    """The RAD/CURL pixel encoder as an SB3 features extractor (channels-first uint8 input)."""

    def __init__(self, observation_space: gym.spaces.Box, features_dim: int = 50, filters: int = 32):
        super().__init__(observation_space, features_dim)
        channels = observation_space.shape[0]
        layers: list[nn.Module] = [nn.Conv2d(channels, filters, 3, stride=2), nn.ReLU()]
        for _ in range(3):
            layers += [nn.Conv2d(filters, filters, 3, stride=1), nn.ReLU()]
        self.convs = nn.Sequential(*layers, nn.Flatten())
        with torch.no_grad():
            n_flat = self.convs(torch.zeros(1, *observation_space.shape)).shape[1]
        self.head = nn.Sequential(nn.Linear(n_flat, features_dim), nn.LayerNorm(features_dim), nn.Tanh())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        # SB3 already scales uint8 images to [0, 1] for image spaces.
        return self.head(self.convs(observations))


def policy_kwargs(obs: str, net_arch: tuple[int, ...], shared_encoder: bool) -> dict:
    kwargs: dict = {"net_arch": list(net_arch)}
    if obs == "pixels":
        kwargs["features_extractor_class"] = PixelEncoder
        kwargs["features_extractor_kwargs"] = {"features_dim": 50}
        kwargs["share_features_extractor"] = shared_encoder
        kwargs["normalize_images"] = True
    return kwargs


class DetachedConvActor(Actor):
    """SAC's actor over the critic's conv layers: their output is computed without gradient, so the
    actor's loss trains only its own projection head and MLP (RAD/CURL's `detach_encoder=True`)."""

    def extract_features(self, obs, features_extractor: PixelEncoder) -> torch.Tensor:
        obs = preprocess_obs(obs, self.observation_space, normalize_images=self.normalize_images)
        with torch.no_grad():
            conv = features_extractor.convs(obs)
        return features_extractor.head(conv)


class EncoderCritic(ContinuousCritic):
    """SAC's twin Q-networks with their own encoder, which they train with the TD loss.

    SB3 calls the critic twice per update: on replayed actions for the TD loss, and on the actor's
    reparameterized actions (which carry gradient) for the actor's loss. The latter only needs dQ/da,
    so there the encoder runs without gradient and the actor's loss leaves it untouched, as in RAD/CURL
    (which detach the critic's encoder in the actor's update)."""

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, ...]:
        with torch.set_grad_enabled(torch.is_grad_enabled() and not actions.requires_grad):
            features = self.extract_features(obs, self.features_extractor)
        qvalue_input = torch.cat([features, actions], dim=1)
        return tuple(q_net(qvalue_input) for q_net in self.q_networks)


class RADPolicy(SACPolicy):
    """SB3's SAC policy with RAD/CURL's encoder sharing (pixels, `PixelEncoder`).

    SB3's `share_features_extractor=True` does the reverse: the actor's loss trains the shared encoder
    and the critic's optimizer leaves it out. Here the critic owns the encoder and its optimizer
    includes it; the actor has a `PixelEncoder` of its own whose conv layers are the critic's (the same
    modules, detached in its forward, left out of its optimizer) and whose 50-D projection head it
    trains. The target critic keeps a full encoder copy of its own, updated by SB3's polyak step over
    `critic.parameters()`. On load SB3 rebuilds this policy (ties included) and then loads the weights.
    """

    def make_actor(self, features_extractor: BaseFeaturesExtractor | None = None) -> DetachedConvActor:
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return DetachedConvActor(**actor_kwargs).to(self.device)

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> EncoderCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return EncoderCritic(**critic_kwargs).to(self.device)

    def _build(self, lr_schedule) -> None:
        if not issubclass(self.features_extractor_class, PixelEncoder):
            raise ValueError(
                f"RADPolicy shares PixelEncoder's conv layers; got features_extractor_class="
                f"{self.features_extractor_class.__name__}"
            )
        self.actor = self.make_actor()
        self.critic = self.make_critic()
        # Tie the conv layers (RAD's copy_conv_weights_from); each network keeps its own head.
        self.actor.features_extractor.convs = self.critic.features_extractor.convs
        shared = {id(p) for p in self.critic.features_extractor.convs.parameters()}
        actor_parameters = [p for p in self.actor.parameters() if id(p) not in shared]
        self.actor.optimizer = self.optimizer_class(
            actor_parameters, lr=lr_schedule(1), **self.optimizer_kwargs
        )
        self.critic.optimizer = self.optimizer_class(
            self.critic.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )
        self.critic_target = self.make_critic()
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic_target.set_training_mode(False)


class PrimitiveSAC(SAC):
    """SB3's SAC plus primitive exploration (`SACConfig.primitive_explore`) and self-imitation of its
    own successful episodes (`SACConfig.self_imitation`); with both at 0, SAC itself."""

    # Set from the config on every start (SB3 saves instance state, not these class attributes).
    primitive_explore: float = 0.0
    #: Leading action entries that score the primitives (0: raw actions, no primitive exploration).
    n_primitives: int = 0
    #: Action entries of each primitive's arguments, in primitive order (empty for raw actions).
    arg_slices: tuple[slice, ...] = ()
    self_imitation: float = 0.0
    self_imitation_filter: bool = False

    def __init__(
        self, *args, self_imitation_capacity: int = 5000, ent_coef_learning_rate: float = 1e-4, **kwargs
    ):
        rate = ent_coef_learning_rate
        if isinstance(rate, bool) or not (isinstance(rate, (int, float)) and 0 < rate < np.inf):
            raise ValueError(f"ent_coef_learning_rate must be a positive finite number, got {rate!r}")
        # Instance state, saved with the model: on load SB3 restores it over these initial values.
        self.successes = SuccessStore(self_imitation_capacity, seed=kwargs.get("seed") or 0)
        self.ent_coef_learning_rate = float(rate)
        super().__init__(*args, **kwargs)

    def _sample_action(self, learning_starts, action_noise=None, n_envs=1):
        action, buffer_action = super()._sample_action(learning_starts, action_noise, n_envs)
        if self.primitive_explore > 0 and self.n_primitives and self.num_timesteps >= learning_starts:
            # The action space's generator: seeded by SB3 and saved in every checkpoint (exact resume).
            rng = self.action_space.np_random
            for i in range(n_envs):
                if rng.random() < self.primitive_explore:
                    # Fresh uniform scores: their argmax is a uniformly random primitive. The buffer
                    # stores the action that ran, so SAC's off-policy update stays correct.
                    buffer_action[i, : self.n_primitives] = rng.uniform(-1.0, 1.0, self.n_primitives)
            action = self.policy.unscale_action(buffer_action)
        return action, buffer_action

    def _store_transition(self, replay_buffer, buffer_action, new_obs, reward, dones, infos) -> None:
        if self.self_imitation > 0:
            self.successes.record(self._last_obs, buffer_action, dones, infos, self.relevant_dims)
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def relevant_dims(self, action: np.ndarray) -> np.ndarray:
        """Mask of the entries of a flat action that decide what it does: over primitives the scores
        and the arguments of the primitive they choose, over raw actions everything."""
        if not self.n_primitives:
            return np.ones(action.shape, dtype=bool)
        mask = np.zeros(action.shape, dtype=bool)
        mask[: self.n_primitives] = True
        mask[self.arg_slices[int(np.argmax(action[: self.n_primitives]))]] = True
        return mask

    def _setup_model(self) -> None:
        super()._setup_model()
        if self.ent_coef_optimizer is not None:
            # SB3 builds the temperature's Adam with the actor/critic learning rate; the paper's is its own.
            # On load, SB3 then restores this optimizer's saved state over it.
            self.ent_coef_optimizer = torch.optim.Adam([self.log_ent_coef], lr=self.ent_coef_learning_rate)
        # The imitation term joins SAC's actor loss inside the same optimizer step: the hook adds its
        # gradient to the one SAC's actor loss has just left (a separate Adam step would also replay
        # SAC's momentum). Registered on every build and load; hooks are not saved.
        self.actor.optimizer.register_step_pre_hook(self._add_imitation_gradient)

    def _update_learning_rate(self, optimizers) -> None:
        # SB3's train() sets every optimizer, the temperature's included, to the one schedule: keep the
        # temperature at its own learning rate.
        optimizers = optimizers if isinstance(optimizers, list) else [optimizers]
        super()._update_learning_rate([o for o in optimizers if o is not self.ent_coef_optimizer])
        if self.ent_coef_optimizer is not None:
            update_learning_rate(self.ent_coef_optimizer, self.ent_coef_learning_rate)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        self._imitation_batch_size = batch_size
        super().train(gradient_steps, batch_size)

    def _add_imitation_gradient(self, optimizer, args, kwargs) -> None:
        if self.self_imitation > 0 and len(self.successes):
            with torch.enable_grad():
                self.imitation_loss(getattr(self, "_imitation_batch_size", 256)).backward()

    def imitation_loss(self, batch_size: int) -> torch.Tensor:
        """W * mean|Q| * squared error of the deterministic action to stored successful actions, on a
        batch from the success store (only where the critic prefers them, with the Q filter)."""
        obs, actions, mask = (
            torch.as_tensor(a, device=self.device) for a in self.successes.sample(batch_size)
        )
        # Stored scores of +-1 (demonstrations) would pull the Gaussian's mean without bound.
        actions = actions.clamp(-0.98, 0.98)
        mean, _, _ = self.actor.get_action_dist_params(obs)
        policy_action = torch.tanh(mean)
        with torch.no_grad():
            q_policy = torch.min(torch.cat(self.critic(obs, policy_action), dim=1), dim=1).values
            keep = torch.ones_like(q_policy)
            if self.self_imitation_filter:
                q_stored = torch.min(torch.cat(self.critic(obs, actions), dim=1), dim=1).values
                keep = (q_stored > q_policy).float()
            scale = q_policy.abs().mean().clamp(min=1.0)
        error = (((policy_action - actions) ** 2) * mask).sum(-1) / mask.sum(-1)
        loss = self.self_imitation * scale * (keep * error).mean()
        self.logger.record("train/self_imitation_loss", float(loss.item()))
        self.logger.record("train/self_imitation_kept", float(keep.mean().item()))
        self.logger.record("train/self_imitation_transitions", len(self.successes))
        return loss


class SuccessStore:
    """The transitions of successful training episodes, up to each one's first success: a ring of
    `capacity` (observation, action, relevant-entry mask) triples. It samples with its own generator,
    which is saved with the model, so a resumed run draws the same batches."""

    def __init__(self, capacity: int, seed: int = 0):
        if capacity < 1:
            raise ValueError(f"self_imitation_capacity must be a positive integer, got {capacity!r}")
        self.capacity = capacity
        self.rng = np.random.default_rng([seed, 23])
        self.obs = self.actions = self.masks = None
        self.size = self.next = 0
        self.episodes = 0
        self._pending: dict[int, list] = {}  # env index -> this episode's (obs, action, mask) so far
        self._succeeded: set[int] = set()  # envs whose current episode has succeeded

    def __len__(self) -> int:
        return self.size

    def record(self, obs, actions, dones, infos, relevant_dims) -> None:
        """One vector-env step: `obs` the observations the `actions` were taken in."""
        if isinstance(obs, dict):
            raise ValueError("self-imitation takes flat state observations, not dict observations")
        for i in range(len(dones)):
            if i not in self._succeeded:
                self._pending.setdefault(i, []).append(
                    (np.array(obs[i]), np.array(actions[i]), relevant_dims(actions[i]))
                )
                if infos[i].get("success"):
                    self._succeeded.add(i)
            if dones[i]:
                self.finish(i)

    def drop_partial_episodes(self) -> None:
        """Forget the episodes in progress (their envs are reset, as on resume)."""
        self._pending.clear()
        self._succeeded.clear()

    def finish(self, i: int = 0) -> None:
        """End env `i`'s episode (done, or cut short by its caller): keep it if it succeeded."""
        if i in self._succeeded:
            self._add(self._pending.get(i, []))
            self.episodes += 1
        self._pending.pop(i, None)
        self._succeeded.discard(i)

    def _add(self, transitions: list) -> None:
        for obs, action, mask in transitions:
            if self.obs is None:
                self.obs = np.zeros((self.capacity, *obs.shape), dtype=np.float32)
                self.actions = np.zeros((self.capacity, *action.shape), dtype=np.float32)
                self.masks = np.zeros((self.capacity, *action.shape), dtype=np.float32)
            self.obs[self.next], self.actions[self.next], self.masks[self.next] = obs, action, mask
            self.next = (self.next + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        idx = self.rng.integers(0, self.size, size=batch_size)
        return self.obs[idx], self.actions[idx], self.masks[idx]


def replay_capacity(cfg: SACConfig, obs: str) -> int:
    """`cfg.buffer_size`, or its default for the observation kind."""
    if cfg.buffer_size is None:
        return 100_000 if obs == "pixels" else 1_000_000
    return cfg.buffer_size


def make_sac(cfg: SACConfig, env, obs: str, gamma: float, seed: int, device: str):
    her: dict = {}
    if cfg.her:
        from stable_baselines3 import HerReplayBuffer

        her = {
            "replay_buffer_class": HerReplayBuffer,
            "replay_buffer_kwargs": {
                "n_sampled_goal": cfg.her_goals,
                "goal_selection_strategy": cfg.her_strategy,
            },
        }
    kwargs = policy_kwargs(obs, cfg.net_arch, shared_encoder=True)
    policy = "MultiInputPolicy" if cfg.her else "MlpPolicy"
    if obs == "pixels":
        policy = RADPolicy
        del kwargs["share_features_extractor"]  # RADPolicy shares the conv layers its own way
    return PrimitiveSAC(
        policy,
        env,
        **her,
        learning_rate=cfg.learning_rate,
        ent_coef_learning_rate=cfg.ent_coef_learning_rate,
        buffer_size=replay_capacity(cfg, obs),
        learning_starts=cfg.learning_starts,
        batch_size=cfg.batch_size,
        tau=cfg.tau,
        gamma=gamma,
        train_freq=cfg.train_freq,
        gradient_steps=cfg.gradient_steps,
        target_update_interval=cfg.target_update_interval,
        ent_coef=cfg.ent_coef,
        policy_kwargs=kwargs,
        self_imitation_capacity=cfg.self_imitation_capacity,
        optimize_memory_usage=False,
        seed=seed,
        device=device,
        verbose=0,
    )


def make_ppo(cfg: PPOConfig, env, obs: str, gamma: float, seed: int, device: str):
    from stable_baselines3 import PPO

    rollout = cfg.n_steps * env.num_envs
    if rollout % cfg.n_minibatches:
        raise ValueError(
            f"n_steps * n_envs = {rollout} must be divisible by n_minibatches = {cfg.n_minibatches}"
        )
    return PPO(
        "CnnPolicy" if obs == "pixels" else "MlpPolicy",
        env,
        learning_rate=cfg.learning_rate,
        n_steps=cfg.n_steps,
        batch_size=rollout // cfg.n_minibatches,
        n_epochs=cfg.n_epochs,
        gamma=gamma,
        gae_lambda=cfg.gae_lambda,
        clip_range=cfg.clip_range,
        ent_coef=cfg.ent_coef,
        vf_coef=cfg.vf_coef,
        max_grad_norm=cfg.max_grad_norm,
        policy_kwargs=policy_kwargs(obs, cfg.net_arch, shared_encoder=True),
        seed=seed,
        device=device,
        verbose=0,
    )
