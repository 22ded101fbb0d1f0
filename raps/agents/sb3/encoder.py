"""The RAD/CURL pixel encoder for SB3 and SAC's encoder sharing.

Pixel observations go through the RAD/CURL-style encoder (4 conv layers of 32 3x3 filters, the first
with stride 2, a 50-D linear projection, LayerNorm, tanh), without augmentation, on 4 stacked frames;
state observations use SB3's MLP.

SAC from pixels shares the encoder as RAD/CURL do (`RADPolicy`): the critic owns it and trains it with
its TD loss; the actor reuses its conv layers, detached, under a 50-D projection of its own that the
actor's loss trains.
"""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.preprocessing import preprocess_obs
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.sac.policies import Actor, SACPolicy
from torch import nn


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
