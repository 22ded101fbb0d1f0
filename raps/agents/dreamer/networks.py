"""Dreamer's world-model networks (PyTorch): encoders/decoders, the RSSM with a layer-normed GRU, heads
(the actors are in `raps.agents.dreamer.actors`).

Sizes follow the paper's Table 2 (DreamerV2 settings): deterministic state 200, stochastic 50 (Gaussian,
std >= 0.1), RSSM hidden 200, model MLP hidden 400, pixel embedding 1024 (4 conv layers, depth 32).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn
from torch.distributions import Normal


def mlp(inp: int, out: int, hidden: int, layers: int, act=nn.ELU) -> nn.Sequential:
    mods: list[nn.Module] = []
    for i in range(layers):
        mods += [nn.Linear(inp if i == 0 else hidden, hidden), act()]
    mods.append(nn.Linear(hidden if layers else inp, out))
    return nn.Sequential(*mods)


class ConvEncoder(nn.Module):
    """64x64x3 uint8 -> 1024-D embedding (kernels 4, stride 2, depth 32, 64, 128, 256)."""

    def __init__(self, depth: int = 32):
        super().__init__()
        chans = [3, depth, 2 * depth, 4 * depth, 8 * depth]
        layers: list[nn.Module] = []
        for a, b in zip(chans[:-1], chans[1:]):
            layers += [nn.Conv2d(a, b, 4, 2), nn.ELU()]
        self.net = nn.Sequential(*layers, nn.Flatten())
        # Channels-last convolutions: ~1.5x faster on CPU (oneDNN), and our frames arrive as HWC anyway.
        self.net.to(memory_format=torch.channels_last)
        self.embed_dim = 8 * depth * 2 * 2

    @staticmethod
    def preprocess(obs: torch.Tensor) -> torch.Tensor:
        """(..., H, W, 3) uint8 -> (..., H, W, 3) float in [-0.5, 0.5], also the decoder's target."""
        return obs.float() / 255.0 - 0.5

    def embed(self, x: torch.Tensor) -> torch.Tensor:  # preprocessed (..., H, W, 3)
        lead = x.shape[:-3]
        # HWC frames viewed as NCHW are already channels-last: no copy before the first conv.
        x = x.reshape(-1, *x.shape[-3:]).permute(0, 3, 1, 2)
        return self.net(x.contiguous(memory_format=torch.channels_last)).reshape(*lead, -1)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:  # (..., H, W, 3) uint8
        return self.embed(self.preprocess(obs))


class ConvDecoder(nn.Module):
    """Feature -> 64x64x3 image mean (in the encoder's [-0.5, 0.5] scale)."""

    def __init__(self, feat_dim: int, depth: int = 32):
        super().__init__()
        self.fc = nn.Linear(feat_dim, 32 * depth)
        self.net = nn.Sequential(
            nn.ConvTranspose2d(32 * depth, 4 * depth, 5, 2),
            nn.ELU(),
            nn.ConvTranspose2d(4 * depth, 2 * depth, 5, 2),
            nn.ELU(),
            nn.ConvTranspose2d(2 * depth, depth, 6, 2),
            nn.ELU(),
            nn.ConvTranspose2d(depth, 3, 6, 2),
        )
        self.net.to(memory_format=torch.channels_last)

        self.first_as_matmul = True
        """Run the first transposed conv as the matmul it is (bench switch; False: ATen's conv path)."""

    def forward(self, feat: torch.Tensor) -> torch.Tensor:
        lead = feat.shape[:-1]
        x = self.fc(feat.reshape(-1, feat.shape[-1]))
        first = self.net[0]
        if self.first_as_matmul:
            # On a 1x1 input a transposed conv is x @ W (W: in x out*k*k) plus a per-channel bias; ATen
            # runs it through its generic transposed-conv path, ~8x slower than this matmul on CPU.
            # Same parameters, same function (up to float rounding).
            k = first.kernel_size
            w = first.weight.reshape(first.in_channels, -1)
            x = torch.addmm(first.bias.repeat_interleave(k[0] * k[1]), x, w)
            x = x.reshape(-1, first.out_channels, *k).contiguous(memory_format=torch.channels_last)
        else:
            x = first(x[:, :, None, None].contiguous(memory_format=torch.channels_last))
        x = self.net[1:](x)
        return x.permute(0, 2, 3, 1).reshape(*lead, 64, 64, 3)  # channels-last: this permute is free


class LayerNormGRUCell(nn.Module):
    """GRU cell with layer norm on the gate pre-activations (DreamerV2)."""

    def __init__(self, inp: int, size: int):
        super().__init__()
        self.linear = nn.Linear(inp + size, 3 * size, bias=False)
        self.norm = nn.LayerNorm(3 * size)

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        parts = self.norm(self.linear(torch.cat([x, h], -1)))
        reset, cand, update = parts.chunk(3, -1)
        reset = torch.sigmoid(reset)
        cand = torch.tanh(reset * cand)
        update = torch.sigmoid(update - 1.0)  # bias toward keeping the state
        return update * cand + (1 - update) * h


class RSSM(nn.Module):
    def __init__(
        self,
        action_dim: int,
        embed_dim: int,
        deter: int = 200,
        stoch: int = 50,
        hidden: int = 200,
        min_std: float = 0.1,
    ):
        super().__init__()
        self.deter, self.stoch, self.min_std = deter, stoch, min_std
        self.img_in = nn.Sequential(nn.Linear(stoch + action_dim, hidden), nn.ELU())
        self.cell = LayerNormGRUCell(hidden, deter)
        self.img_out = nn.Sequential(nn.Linear(deter, hidden), nn.ELU(), nn.Linear(hidden, 2 * stoch))
        self.obs_out = nn.Sequential(
            nn.Linear(deter + embed_dim, hidden), nn.ELU(), nn.Linear(hidden, 2 * stoch)
        )

    @property
    def feat_dim(self) -> int:
        return self.deter + self.stoch

    def initial(self, batch: int, device) -> dict:
        z = torch.zeros(batch, self.stoch, device=device)
        return {"mean": z, "std": z + 1.0, "stoch": z, "deter": torch.zeros(batch, self.deter, device=device)}

    def _dist(self, stats: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, std = stats.chunk(2, -1)
        return mean, F.softplus(std) + self.min_std

    def img_step(self, state: dict, action: torch.Tensor) -> dict:
        deter = self.cell(self.img_in(torch.cat([state["stoch"], action], -1)), state["deter"])
        mean, std = self._dist(self.img_out(deter))
        return {"mean": mean, "std": std, "stoch": mean + std * torch.randn_like(std), "deter": deter}

    def obs_step(self, state: dict, action: torch.Tensor, embed: torch.Tensor) -> tuple[dict, dict]:
        prior = self.img_step(state, action)
        mean, std = self._dist(self.obs_out(torch.cat([prior["deter"], embed], -1)))
        post = {
            "mean": mean,
            "std": std,
            "stoch": mean + std * torch.randn_like(std),
            "deter": prior["deter"],
        }
        return post, prior

    def observe(
        self, embed: torch.Tensor, actions: torch.Tensor, state: dict | None = None
    ) -> tuple[dict, dict]:
        """Filter a (B, T) sequence; actions[:, t] is the action that led to observation t."""
        b, t = embed.shape[:2]
        state = state or self.initial(b, embed.device)
        posts, priors = [], []
        for i in range(t):
            state, prior = self.obs_step(state, actions[:, i], embed[:, i])
            posts.append(state)
            priors.append(prior)
        stack = lambda seq: {k: torch.stack([s[k] for s in seq], 1) for k in seq[0]}  # noqa: E731
        return stack(posts), stack(priors)

    @staticmethod
    def feat(state: dict) -> torch.Tensor:
        return torch.cat([state["stoch"], state["deter"]], -1)


def kl_balanced(post: dict, prior: dict, balance: float, free_nats: float) -> torch.Tensor:
    """KL balancing (DreamerV2): train the prior toward the posterior faster than the reverse."""

    def kl(p_mean, p_std, q_mean, q_std):
        return torch.distributions.kl_divergence(Normal(p_mean, p_std), Normal(q_mean, q_std)).sum(-1)

    sg = lambda d: {k: v.detach() for k, v in d.items()}  # noqa: E731
    post_sg, prior_sg = sg(post), sg(prior)
    to_prior = kl(post_sg["mean"], post_sg["std"], prior["mean"], prior["std"]).mean()
    to_post = kl(post["mean"], post["std"], prior_sg["mean"], prior_sg["std"]).mean()
    return balance * torch.clamp(to_prior, min=free_nats) + (1 - balance) * torch.clamp(
        to_post, min=free_nats
    )
