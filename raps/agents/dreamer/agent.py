"""Dreamer (PyTorch, written here): world model + actor-critic learned in imagination.

Over primitives (the paper's changes): hybrid actor trained with REINFORCE and a value baseline, a
learned discount (continuation) predictor that down-weights imagined steps past the episode end,
primitive discount 1 - 1/H, imagination horizon H, batches of 2500 / H whole episodes. Over raw
actions: DreamerV2's truncated-normal actor trained by backpropagating lambda-returns through the
learned dynamics.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Literal

import numpy as np
import torch
from torch import nn

from raps.agents.dreamer.networks import (
    RAW_ACTOR_DISTS,
    RSSM,
    ContinuousActor,
    ConvDecoder,
    ConvEncoder,
    HybridActor,
    kl_balanced,
    mlp,
)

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


class Dreamer(nn.Module):
    def __init__(
        self,
        cfg: DreamerConfig,
        obs_kind: str,
        obs_dim: int | None,
        action_dim: int,
        primitives: tuple[int, list[slice]] | None,
        gamma: float,
        horizon: int,
        device: str,
        seed: int,
    ):
        super().__init__()
        self.cfg, self.obs_kind, self.gamma, self.device_name = cfg, obs_kind, gamma, device
        self.hybrid = primitives is not None
        self.imag_horizon = cfg.imag_horizon or (horizon if self.hybrid else 15)
        if obs_kind == "pixels":
            self.encoder: nn.Module = ConvEncoder()
            embed = self.encoder.embed_dim
        else:
            embed = cfg.model_hidden
            self.encoder = mlp(obs_dim, embed, cfg.model_hidden, 2)
        self.rssm = RSSM(action_dim, embed, cfg.deter, cfg.stoch, cfg.rssm_hidden)
        feat = self.rssm.feat_dim
        self.decoder = ConvDecoder(feat) if obs_kind == "pixels" else mlp(feat, obs_dim, cfg.model_hidden, 2)
        self.reward = mlp(feat, 1, cfg.model_hidden, 2)
        self.discount = mlp(feat, 1, cfg.model_hidden, 2) if self.hybrid else None
        if self.hybrid:
            self.actor: nn.Module = HybridActor(
                feat, primitives[0], primitives[1], cfg.model_hidden, cfg.actor_layers
            )
        else:
            self.actor = ContinuousActor(
                feat, action_dim, cfg.model_hidden, cfg.actor_layers, dist=cfg.raw_actor_dist
            )
        self.value = mlp(feat, 1, cfg.model_hidden, cfg.value_layers)
        self.target_value = copy.deepcopy(self.value).requires_grad_(False)
        model_params = [
            *self.encoder.parameters(),
            *self.rssm.parameters(),
            *self.decoder.parameters(),
            *self.reward.parameters(),
        ] + ([*self.discount.parameters()] if self.discount else [])
        self.model_params = model_params
        self.model_opt = torch.optim.Adam(model_params, lr=cfg.model_lr, eps=1e-5)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, eps=1e-5)
        self.value_opt = torch.optim.Adam(self.value.parameters(), lr=cfg.value_lr, eps=1e-5)
        self.updates = 0
        self._compiled_loss = None
        self.gen = torch.Generator().manual_seed(seed)  # exploration draws
        self.to(device)

    # ---- acting ------------------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, obs: np.ndarray, state: dict | None, prev_action: torch.Tensor | None, explore: bool):
        obs_t = torch.as_tensor(obs, device=self.device_name)
        if self.obs_kind != "pixels":
            obs_t = obs_t.float()
        b = obs_t.shape[0]
        if state is None:
            state = self.rssm.initial(b, self.device_name)
            prev_action = torch.zeros(b, self._action_dim(), device=self.device_name)
        state, _ = self.rssm.obs_step(state, prev_action, self.encoder(obs_t))
        feat = self.rssm.feat(state)
        if explore:
            if self.hybrid:
                action, _, _ = self.actor.sample(
                    feat, {"gen": self.gen, "p_random": self.cfg.explore_p_random}
                )
            else:
                action, _, _ = self.actor.sample(feat)
            noise = torch.randn(action.shape, generator=self.gen) * self.cfg.explore_arg_noise
            if self.hybrid:
                noise[:, : self.actor.k] = 0.0
            action = torch.clamp(action + noise.to(action.device), -1.0, 1.0)
        else:
            action = self.actor.mode(feat)
        return action.cpu().numpy(), state, action

    def _action_dim(self) -> int:
        return self.rssm.img_in[0].in_features - self.rssm.stoch

    # ---- learning ----------------------------------------------------------------------------------
    def _obs_loss(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        if self.obs_kind == "pixels":
            return ((pred - target) ** 2).sum((-3, -2, -1)).mean()
        return ((pred - target) ** 2).sum(-1).mean()

    def train_world_model(self, batch: dict) -> tuple[dict, dict]:
        if self.cfg.compile and self._compiled_loss is None:
            self._compiled_loss = torch.compile(self._world_model_loss)
        loss_fn = self._compiled_loss or self._world_model_loss
        loss, parts, post = loss_fn(batch["obs"], batch["action"], batch["reward"], batch["discount"])
        metrics = {f"model/{k}": v.item() for k, v in parts.items()}
        self.model_opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(self.model_params, self.cfg.grad_clip)
        self.model_opt.step()
        metrics["model/loss"] = loss.item()
        return metrics, {k: v.detach() for k, v in post.items()}

    def _world_model_loss(self, obs, actions, rewards, discounts) -> tuple[torch.Tensor, dict, dict]:
        if self.obs_kind == "pixels":
            # uint8 -> float once: the encoder's input is also the reconstruction target.
            obs = self.encoder.preprocess(obs)
            embed = self.encoder.embed(obs)
        else:
            embed = self.encoder(obs)
        post, prior = self.rssm.observe(embed, actions)
        feat = self.rssm.feat(post)
        obs_loss = self._obs_loss(self.decoder(feat), obs)
        reward_loss = ((self.reward(feat).squeeze(-1) - rewards) ** 2).mean()
        kl = kl_balanced(post, prior, self.cfg.kl_balance, self.cfg.free_nats)
        loss = obs_loss + self.cfg.reward_scale * reward_loss + kl
        parts = {"obs_loss": obs_loss, "reward_loss": reward_loss, "kl": kl}
        if self.discount is not None:
            logits = self.discount(feat).squeeze(-1)
            disc_loss = nn.functional.binary_cross_entropy_with_logits(logits, discounts)
            loss = loss + self.cfg.discount_scale * disc_loss
            parts["discount_loss"] = disc_loss
        return loss, {k: v.detach() for k, v in parts.items()}, post

    def imagine(self, start: dict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        state = {k: v.reshape(-1, v.shape[-1]) for k, v in start.items()}
        feats, logps, ents = [self.rssm.feat(state)], [], []
        for _ in range(self.imag_horizon):
            if self.hybrid:  # REINFORCE needs only log-probs: no gradient through the dynamics
                action, logp, ent = self.actor.sample(feats[-1].detach())
                with torch.no_grad():
                    state = self.rssm.img_step(state, action.detach())
            else:
                action, logp, ent = self.actor.sample(feats[-1])
                state = self.rssm.img_step(state, action)
            feats.append(self.rssm.feat(state))
            logps.append(logp)
            ents.append(ent)
        return torch.stack(feats), torch.stack(logps), torch.stack(ents)

    def lambda_returns(self, reward, value, pcont):
        """reward, pcont: (H, N); value: (H + 1, N) -> returns (H, N)."""
        out, last = [], value[-1]
        for t in reversed(range(reward.shape[0])):
            last = reward[t] + pcont[t] * ((1 - self.cfg.lambda_) * value[t + 1] + self.cfg.lambda_ * last)
            out.append(last)
        return torch.stack(out[::-1])

    def train_behaviour(self, post: dict) -> dict:
        self.rssm.requires_grad_(False)
        self.reward.requires_grad_(False)
        if self.discount is not None:
            self.discount.requires_grad_(False)
        feats, logps, ents = self.imagine(post)
        reward = self.reward(feats[1:]).squeeze(-1)
        if self.discount is not None:
            pcont = torch.sigmoid(self.discount(feats[1:]).squeeze(-1)) * self.gamma
        else:
            pcont = torch.full_like(reward, self.gamma)
        target_v = self.target_value(feats).squeeze(-1)
        returns = self.lambda_returns(reward, target_v, pcont)
        # weight of imagined step t: product of predicted continuations before it
        weight = torch.cumprod(torch.cat([torch.ones_like(pcont[:1]), pcont[:-1]], 0), 0).detach()
        value_pred = self.value(feats[:-1].detach()).squeeze(-1)
        if self.hybrid:
            advantage = (returns - value_pred).detach()
            actor_loss = -(weight * (logps * advantage + self.cfg.entropy * ents)).mean()
        else:
            actor_loss = -(weight * (returns + self.cfg.entropy * ents)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        nn.utils.clip_grad_norm_(self.actor.parameters(), self.cfg.grad_clip)
        self.actor_opt.step()
        value_loss = (weight * (value_pred - returns.detach()) ** 2).mean()
        self.value_opt.zero_grad(set_to_none=True)
        value_loss.backward()
        nn.utils.clip_grad_norm_(self.value.parameters(), self.cfg.grad_clip)
        self.value_opt.step()
        self.rssm.requires_grad_(True)
        self.reward.requires_grad_(True)
        if self.discount is not None:
            self.discount.requires_grad_(True)
        return {
            "behaviour/actor_loss": actor_loss.item(),
            "behaviour/value_loss": value_loss.item(),
            "behaviour/imag_return": returns.mean().item(),
            "behaviour/entropy": ents.mean().item(),
        }

    def train_step(self, batch: dict) -> dict:
        metrics, post = self.train_world_model(batch)
        metrics.update(self.train_behaviour(post))
        self.updates += 1
        if self.updates % self.cfg.target_update_every == 0:
            self.target_value.load_state_dict(self.value.state_dict())
        return metrics

    def optim_state(self) -> dict:
        return {
            "model": self.model_opt.state_dict(),
            "actor": self.actor_opt.state_dict(),
            "value": self.value_opt.state_dict(),
            "updates": self.updates,
            "gen": self.gen.get_state(),
        }

    def load_optim_state(self, state: dict) -> None:
        self.model_opt.load_state_dict(state["model"])
        self.actor_opt.load_state_dict(state["actor"])
        self.value_opt.load_state_dict(state["value"])
        self.updates = state["updates"]
        self.gen.set_state(state["gen"])
