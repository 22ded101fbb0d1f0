"""Dreamer (PyTorch, written here): world model + actor-critic learned in imagination.

Over primitives (the paper's changes): hybrid actor trained with REINFORCE and a value baseline, a
learned discount (continuation) predictor that down-weights imagined steps past the episode end,
primitive discount 1 - 1/H, imagination horizon H, batches of 2500 / H whole episodes. Over raw
actions: DreamerV2's truncated-normal actor trained by backpropagating lambda-returns through the
learned dynamics.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn

from raps.agents.dreamer.actors import ContinuousActor, HybridActor
from raps.agents.dreamer.config import DreamerConfig, primitive_batch
from raps.agents.dreamer.networks import RSSM, ConvDecoder, ConvEncoder, kl_balanced, mlp

# DreamerConfig and primitive_batch live in the torch-free config module; imported from here as well.
__all__ = ["Dreamer", "DreamerConfig", "primitive_batch"]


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
