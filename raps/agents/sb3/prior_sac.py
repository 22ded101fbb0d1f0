"""PriorSAC: SAC in a learned skill space regularised towards the skill prior (SPiRL's RL, Pertsch et al.
2020), for control="spirl".

SAC's entropy bonus becomes a divergence penalty: in the critic's target and the actor's loss,
alpha * log pi(a|s) is replaced by alpha * KL(pi(z|s) || p(z|s)), p the prior's state-conditioned skill
distribution, and alpha is tuned by dual gradient descent on log alpha so that the divergence tracks
`target_divergence` (SPiRL's automatic KL weight, the counterpart of SAC's entropy target):
loss(log alpha) = -log alpha * (KL - target), so alpha grows while the policy strays further from the
prior than the target and shrinks while it stays closer.

The KL is the one-sample estimate log pi(z|s) - log p(z|s) at the policy's own sample z (SPiRL's
non-analytic divergence). The two densities must be over the same variable:

* SB3's actor samples u ~ N(mu, sigma) and squashes it, a = tanh(u) in (-1, 1); its log-probability
  is already that of a (the Gaussian's minus sum log(1 - tanh(u)^2), the change of variables);
* the control scales a by the prior's latent bound B before the skill starts (`raps.priors.base`), so
  the skill is z = B * a, whose density is pi(a) / B^d: log pi(z|s) = log pi(a|s) - d log B;
* the prior's p(z|s) is a Gaussian over the unbounded latent, evaluated at that same z.

So the estimate is log pi(a|s) - d log B - log p(B a | s). The policy's density is normalised over the
box [-B, B]^d, the prior's over all of R^d: the estimate is that of KL(pi || p restricted to the box),
larger by -log P_p(box) >= 0 than a KL to the renormalised prior. The box is chosen to hold nearly all
of the prior's mass (`raps.priors.spirl`: the 99.5th percentile of prior samples), so the difference
is small. It does not depend on the policy, but it does on the state, and it enters the critic's
target through alpha times the divergence, so it is a state-dependent penalty there (alpha times
-log P_p(box | s) per decision: small where the box holds nearly all of p(. | s)), not only a shift of
the level alpha settles at.

The prior reads the state part of the observation: with obs="state" the observation is the state the
prior was trained on (the env's `obs="state"` vector).

Starting from the prior, as SPiRL does (its policy starts from the prior network's weights; SB3's
squashed actor has another shape, so it is fitted instead): the warm-up's skills are drawn from
p(z|s) (clipped to the box) instead of uniformly, so the first transitions are the prior's behaviour,
and before the first update `prior_init_steps` gradient steps fit the actor to the prior by minimising
the same KL estimate on the warm-up's states.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3.common.utils import polyak_update

from raps.agents.sb3.sac import PrimitiveSAC

#: SPiRL's target divergence on Kitchen (its kitchen SAC configuration, td_schedule p = 5).
TARGET_DIVERGENCE = 5.0


class PriorSAC(PrimitiveSAC):
    """PrimitiveSAC whose entropy term is the KL to a SPiRL skill prior (module docstring).

    - prior_path: the prior directory (`raps prior train --method spirl`); saved with the model, the
      prior itself is loaded from it (not pickled into model.zip)
    - target_divergence: the KL alpha tunes towards (nats); `ent_coef` keeps SB3's spelling: "auto_x"
      learns alpha from x, a number fixes it
    """

    def __init__(
        self,
        *args,
        prior_path: str = "",
        target_divergence: float = TARGET_DIVERGENCE,
        prior_init_steps: int = 0,
        **kwargs,
    ):
        target = target_divergence
        if isinstance(target, bool) or not (isinstance(target, (int, float)) and math.isfinite(target)):
            raise ValueError(f"target_divergence must be a finite number (nats), got {target!r}")
        if (
            isinstance(prior_init_steps, bool)
            or not isinstance(prior_init_steps, int)
            or prior_init_steps < 0
        ):
            raise ValueError(f"prior_init_steps must be an integer >= 0, got {prior_init_steps!r}")
        self.prior_path, self.target_divergence = str(prior_path), float(target)
        self.prior_init_steps, self.prior_init_done = int(prior_init_steps), False
        self._behaviour_prior = None
        super().__init__(*args, **kwargs)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_behaviour_prior"]

    @property
    def behaviour_prior(self):
        """The SPiRL prior of `prior_path`, loaded on first use (also after `load`)."""
        if self._behaviour_prior is None:
            from raps.priors import load_prior

            prior = load_prior(self.prior_path)
            if prior.prior(torch.zeros(1, prior.state_dim)) is None:
                raise ValueError(
                    f"prior {self.prior_path!r} ({prior.method}) has no skill prior p(z|s): "
                    "PriorSAC needs a SPiRL prior"
                )
            prior.model.to(self.device)  # this copy serves the updates (the env loads its own)
            for p in prior.model.parameters():
                p.requires_grad_(False)  # the prior is fixed; gradients flow only through z
            self._behaviour_prior = prior
        return self._behaviour_prior

    def _setup_model(self) -> None:
        super()._setup_model()
        prior = self.behaviour_prior
        space, obs = self.action_space, self.observation_space
        if not (
            isinstance(space, spaces.Box)
            and space.shape == (prior.latent_dim,)
            and np.all(space.low == -1)
            and np.all(space.high == 1)
        ):
            raise ValueError(
                f"PriorSAC acts in the skill space Box(-1, 1, ({prior.latent_dim},)) of control='spirl', "
                f"the env's action space is {space}"
            )
        if not (isinstance(obs, spaces.Box) and obs.shape == (prior.state_dim,)):
            raise ValueError(
                f"PriorSAC reads the prior's state from the observation: it needs obs='state' (a "
                f"({prior.state_dim},) vector), the env's observation space is {obs}"
            )

    def _sample_action(self, learning_starts, action_noise=None, n_envs=1):
        if self.num_timesteps >= learning_starts:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        # Warm-up: skills from the prior, z ~ p(z|s), through the action space's generator (seeded by
        # SB3 and saved in every checkpoint), scaled into the agent's Box(-1, 1).
        prior = self.behaviour_prior
        with torch.no_grad():
            dist = prior.prior(torch.as_tensor(self._last_obs, dtype=torch.float32, device=self.device))
        noise = self.action_space.np_random.standard_normal(tuple(dist.mean.shape))
        z = dist.mean.cpu().numpy() + dist.stddev.cpu().numpy() * noise
        action = np.clip(z / prior.latent_bound, -1.0, 1.0).astype(np.float32)
        return action, action

    def fit_actor_to_prior(self, steps: int, batch_size: int) -> float:
        """Minimise the KL estimate alone over the actor, on replayed states (module docstring);
        returns the last batch's mean KL. A fresh Adam, so the actor's own optimizer starts clean."""
        optimizer = torch.optim.Adam(self.actor.parameters(), lr=self.actor.optimizer.param_groups[0]["lr"])
        kl = float("nan")
        for _ in range(steps):
            obs = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env).observations
            actions, log_prob = self.actor.action_log_prob(obs)
            loss = self.prior_divergence(obs, actions, log_prob).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            kl = float(loss.item())
        return kl

    def prior_divergence(self, observations: torch.Tensor, actions: torch.Tensor, log_prob: torch.Tensor):
        """Per-sample KL estimate log pi(z|s) - log p(z|s) (N, 1) for the policy's squashed actions a
        in (-1, 1) and their SB3 log-probabilities (module docstring)."""
        prior = self.behaviour_prior
        bound = float(prior.latent_bound)
        log_pi_z = log_prob.reshape(-1) - prior.latent_dim * math.log(bound)
        log_p_z = prior.prior(observations.to(torch.float32)).log_prob(bound * actions)
        return (log_pi_z - log_p_z).reshape(-1, 1)

    def alpha_loss(self, divergence: torch.Tensor) -> torch.Tensor:
        """Dual loss of log alpha: its gradient step raises alpha while the KL is above the target."""
        return -(self.log_ent_coef * (divergence - self.target_divergence).detach()).mean()

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        # SB3's SAC.train (2.x) with the entropy term replaced by the prior divergence.
        self._imitation_batch_size = batch_size
        self.policy.set_training_mode(True)
        if not self.prior_init_done:
            if self.prior_init_steps:
                kl = self.fit_actor_to_prior(self.prior_init_steps, batch_size)
                self.logger.record("train/prior_init_kl", kl)
            self.prior_init_done = True  # saved with the model: a resumed run does not fit again
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)

        alphas, alpha_losses, divergences, actor_losses, critic_losses = [], [], [], [], []
        for gradient_step in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = data.discounts if data.discounts is not None else self.gamma
            if self.use_sde:
                self.actor.reset_noise()

            actions_pi, log_prob = self.actor.action_log_prob(data.observations)
            divergence = self.prior_divergence(data.observations, actions_pi, log_prob)
            divergences.append(float(divergence.mean().item()))

            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                alpha = torch.exp(self.log_ent_coef.detach())
                loss = self.alpha_loss(divergence)
                alpha_losses.append(float(loss.item()))
                self.ent_coef_optimizer.zero_grad()
                loss.backward()
                self.ent_coef_optimizer.step()
            else:
                alpha = self.ent_coef_tensor
            alphas.append(float(alpha.item()))

            with torch.no_grad():
                next_actions, next_log_prob = self.actor.action_log_prob(data.next_observations)
                next_divergence = self.prior_divergence(data.next_observations, next_actions, next_log_prob)
                next_q = torch.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                next_q, _ = torch.min(next_q, dim=1, keepdim=True)
                next_q = next_q - alpha * next_divergence
                target_q = data.rewards + (1 - data.dones) * discounts * next_q

            current_q = self.critic(data.observations, data.actions)
            critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
            critic_losses.append(float(critic_loss.item()))
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()

            q_pi = torch.cat(self.critic(data.observations, actions_pi), dim=1)
            min_q_pi, _ = torch.min(q_pi, dim=1, keepdim=True)
            actor_loss = (alpha * divergence - min_q_pi).mean()
            actor_losses.append(float(actor_loss.item()))
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()

            if gradient_step % self.target_update_interval == 0:
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        # ent_coef is alpha, the KL's weight here (the name SAC's logs and plots already read).
        self.logger.record("train/ent_coef", np.mean(alphas))
        self.logger.record("train/prior_kl", np.mean(divergences))
        self.logger.record("train/target_divergence", self.target_divergence)
        self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        if alpha_losses:
            self.logger.record("train/ent_coef_loss", np.mean(alpha_losses))
