"""PrimitiveSAC: SB3's SAC with primitive exploration, self-imitation, a critic warm-up and the
temperature's own learning rate (1e-4, Table 3, separate from actor and critic's 2e-4)."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from stable_baselines3 import SAC
from stable_baselines3.common.utils import polyak_update, update_learning_rate

from raps.agents.sb3.success_store import SuccessStore


class PrimitiveSAC(SAC):
    """SB3's SAC plus primitive exploration (`SACConfig.primitive_explore`) and self-imitation of its
    own successful episodes (`SACConfig.self_imitation`); with both at 0, SAC itself.

    Its options are constructor arguments and instance state, so SB3 saves them with the model and
    restores them on load (a load's keyword arguments override them):
    - primitive_explore: after the warm-up, the probability that a step runs a uniformly random primitive
    - n_primitives: leading action entries that score the primitives (0: raw actions, no primitive
      exploration); arg_slices: the action entries of each primitive's arguments, in primitive order
    - self_imitation: the imitation term's weight (0: off); self_imitation_filter: the Q filter;
      self_imitation_capacity: transitions the success store keeps
    - ent_coef_learning_rate: the entropy temperature's own learning rate
    - critic_warmup: gradient steps of the critic alone before the first update (`fit_critic`);
      critic_warmup_done says whether they ran (saved: a resumed run does not fit again)
    """

    def __init__(
        self,
        *args,
        primitive_explore: float = 0.0,
        n_primitives: int = 0,
        arg_slices: tuple[slice, ...] = (),
        self_imitation: float = 0.0,
        self_imitation_filter: bool = False,
        self_imitation_capacity: int = 5000,
        ent_coef_learning_rate: float = 1e-4,
        critic_warmup: int = 0,
        **kwargs,
    ):
        rate = ent_coef_learning_rate
        if isinstance(rate, bool) or not (isinstance(rate, (int, float)) and 0 < rate < np.inf):
            raise ValueError(f"ent_coef_learning_rate must be a positive finite number, got {rate!r}")
        self.primitive_explore = float(primitive_explore)
        self.n_primitives, self.arg_slices = int(n_primitives), tuple(arg_slices)
        self.self_imitation, self.self_imitation_filter = float(self_imitation), bool(self_imitation_filter)
        self.successes = SuccessStore(self_imitation_capacity, seed=kwargs.get("seed") or 0)
        self.ent_coef_learning_rate = float(rate)
        if isinstance(critic_warmup, bool) or not isinstance(critic_warmup, int) or critic_warmup < 0:
            raise ValueError(f"critic_warmup must be an integer >= 0, got {critic_warmup!r}")
        self.critic_warmup, self.critic_warmup_done = critic_warmup, False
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
        if not getattr(self, "critic_warmup_done", True):  # models saved before it had no warm-up
            if self.critic_warmup:
                self.policy.set_training_mode(True)
                loss = self.fit_critic(self.critic_warmup, batch_size)
                self.logger.record("train/critic_warmup_loss", loss)
            self.critic_warmup_done = True
        super().train(gradient_steps, batch_size)

    def fit_critic(self, steps: int, batch_size: int) -> float:
        """`steps` gradient steps of SAC's critic loss alone (the soft Bellman target of the current actor
        and temperature, which stay as they are; the target critic follows by Polyak averaging as in
        SAC); returns the last batch's loss."""
        ent_coef = torch.exp(self.log_ent_coef.detach()) if self.ent_coef_optimizer else self.ent_coef_tensor
        loss = float("nan")
        for step in range(steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            with torch.no_grad():
                next_actions, next_log_prob = self.actor.action_log_prob(data.next_observations)
                next_q = torch.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                next_q = next_q.min(dim=1, keepdim=True).values - ent_coef * next_log_prob.reshape(-1, 1)
                discounts = data.discounts if data.discounts is not None else self.gamma
                target = data.rewards + (1 - data.dones) * discounts * next_q
            current = self.critic(data.observations, data.actions)
            critic_loss = 0.5 * sum(F.mse_loss(q, target) for q in current)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            if step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
            loss = float(critic_loss.item())
        return loss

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
