"""Dreamer's networks (PyTorch): encoders/decoders, the RSSM with a layer-normed GRU, heads, actors.

Sizes follow the paper's Table 2 (DreamerV2 settings): deterministic state 200, stochastic 50 (Gaussian,
std >= 0.1), RSSM hidden 200, model MLP hidden 400, pixel embedding 1024 (4 conv layers, depth 32).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn
from torch.distributions import Normal

from raps.agents.dreamer.config import RAW_ACTOR_DISTS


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


class HybridActor(nn.Module):
    """Categorical over K primitives (straight-through one-hot) + tanh-normal args for all primitives.

    Flat action = [one-hot * 2 - 1 | tanh args], matching the env's Box layout.
    The args stay tanh-normal although Table 2 lists a truncated-normal actor: that table gives the
    DreamerV2 settings, which the released RAPS code uses over raw actions (dist="trunc_normal"), while
    its primitive experiments set dist="tanh_normal_dreamer_v1" for the args. REINFORCE needs only exact
    log-probs of the sampled args, which the tanh change of variables gives.
    """

    def __init__(
        self,
        feat_dim: int,
        num_primitives: int,
        arg_slices: list[slice],
        hidden: int = 400,
        layers: int = 4,
        init_std: float = 1.0,
        min_std: float = 0.1,
    ):
        super().__init__()
        self.k, self.arg_slices = num_primitives, arg_slices
        self.num_args = arg_slices[-1].stop - num_primitives
        self.net = mlp(feat_dim, num_primitives + 2 * self.num_args, hidden, layers)
        self.min_std = min_std
        self._std_bias = float(torch.log(torch.expm1(torch.tensor(init_std - min_std))))
        # mask[i] selects primitive i's args among all args
        mask = torch.zeros(num_primitives, self.num_args)
        for i, s in enumerate(arg_slices):
            mask[i, s.start - num_primitives : s.stop - num_primitives] = 1.0
        self.register_buffer("arg_mask", mask)

    def dists(self, feat: torch.Tensor):
        out = self.net(feat)
        logits, mean, std = (
            out[..., : self.k],
            out[..., self.k : self.k + self.num_args],
            out[..., self.k + self.num_args :],
        )
        std = F.softplus(std + self._std_bias) + self.min_std
        return torch.distributions.Categorical(logits=logits), Normal(mean, std)

    def sample(self, feat: torch.Tensor, explore: dict | None = None):
        """Returns (flat action, log-prob of the chosen primitive and its args, entropy)."""
        cat, normal = self.dists(feat)
        idx = cat.sample()
        if explore is not None and explore.get("gen") is not None:
            # Exploration: random primitive with probability p (drawn from the agent's generator).
            g = explore["gen"]
            flip = torch.rand(idx.shape, generator=g) < explore["p_random"]
            idx = torch.where(flip, torch.randint(0, self.k, idx.shape, generator=g), idx)
        one_hot = F.one_hot(idx, self.k).float()
        one_hot = one_hot + cat.probs - cat.probs.detach()  # straight-through
        raw = normal.rsample()
        args = torch.tanh(raw)
        mask = self.arg_mask[idx]
        # tanh change of variables; only the chosen primitive's args enter the log-prob
        arg_logp = ((normal.log_prob(raw) - torch.log(1 - args.pow(2) + 1e-6)) * mask).sum(-1)
        logp = cat.log_prob(idx) + arg_logp
        entropy = cat.entropy() + (normal.entropy() * mask).sum(-1)
        return torch.cat([one_hot * 2 - 1, args], -1), logp, entropy

    def mode(self, feat: torch.Tensor) -> torch.Tensor:
        cat, normal = self.dists(feat)
        one_hot = F.one_hot(cat.probs.argmax(-1), self.k).float()
        return torch.cat([one_hot * 2 - 1, torch.tanh(normal.mean)], -1)


def _std_normal_cdf(x: torch.Tensor) -> torch.Tensor:
    # erfc keeps relative precision in the lower tail; torch.special.ndtr (through erf) is 0 below -9.
    return 0.5 * torch.special.erfc(-x / math.sqrt(2.0))


def _log_diff_exp(log_a: torch.Tensor, log_b: torch.Tensor) -> torch.Tensor:
    """log(exp(log_a) - exp(log_b)) for log_a > log_b, without cancellation."""
    d = log_b - log_a
    return log_a + torch.where(d > -math.log(2.0), torch.log(-torch.expm1(d)), torch.log1p(-torch.exp(d)))


class TruncatedNormal:
    """Normal(loc, scale) truncated to [low, high], elementwise: DreamerV2's actor distribution for
    continuous control (the paper's Table 2), written here with torch.special.

    rsample inverts the CDF: u ~ U(Phi(a), Phi(b)) and x = loc + scale * Phi^-1(u), with a, b the bounds in
    standard units. Every step is differentiable in loc and scale, so the sample carries the
    reparameterization gradient that backpropagation through the dynamics needs (the same gradient as
    TFP's implicit one). The CDF arithmetic runs in float64: with scale >= 0.1 on [-1, 1] a bound can sit
    20 standard deviations out, where float32 CDF values underflow; an interval in the upper tail is
    mirrored into the lower one, where Phi keeps its precision. Samples are then clipped `clip` inside the
    bounds with a straight-through gradient (as DreamerV2's PyTorch ports do), so log_prob stays finite.
    """

    def __init__(
        self, loc: torch.Tensor, scale: torch.Tensor, low: float = -1.0, high: float = 1.0, clip: float = 1e-6
    ):
        if not low < high:
            raise ValueError(f"TruncatedNormal needs low < high, got low={low}, high={high}")
        if not 0.0 <= clip < (high - low) / 2:
            raise ValueError(f"clip must be in [0, (high - low) / 2), got {clip}")
        self.loc, self.scale = torch.broadcast_tensors(loc, scale)
        self.low, self.high, self.clip = low, high, clip

    def _standard_bounds(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """float64 (a, b, mirrored): the bounds in standard units, mirrored (a, b = -beta, -alpha) where
        the interval lies in the upper tail, so that a < 0 always."""
        loc, scale = self.loc.double(), self.scale.double()
        alpha, beta = (self.low - loc) / scale, (self.high - loc) / scale
        mirrored = alpha > 0
        return torch.where(mirrored, -beta, alpha), torch.where(mirrored, -alpha, beta), mirrored

    @staticmethod
    def _log_mass(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """log Z = log(Phi(b) - Phi(a)), accurate however far out the bounds are."""
        return _log_diff_exp(torch.special.log_ndtr(b), torch.special.log_ndtr(a))

    def rsample(self, sample_shape: torch.Size | tuple = (), generator: torch.Generator | None = None):
        """Reparameterized sample of shape sample_shape + loc.shape, in [low + clip, high - clip]."""
        a, b, mirrored = self._standard_bounds()
        shape = torch.Size(sample_shape) + self.loc.shape
        uniform = torch.rand(shape, generator=generator, dtype=torch.float64, device=self.loc.device)
        cdf_a, cdf_b = _std_normal_cdf(a), _std_normal_cdf(b)
        u = cdf_a + uniform * (cdf_b - cdf_a)
        # ndtri(0) and ndtri(1) are infinite: u rounds to 1 where b is far out, to 0 past 37 std devs
        u = u.clamp(torch.finfo(torch.float64).tiny, 1.0 - torch.finfo(torch.float64).eps / 2)
        z = torch.minimum(torch.maximum(torch.special.ndtri(u), a), b)
        z = torch.where(mirrored, -z, z)
        x = (self.loc.double() + self.scale.double() * z).to(self.loc.dtype)
        clipped = x.clamp(self.low + self.clip, self.high - self.clip)
        return x + (clipped - x).detach()  # straight-through: the value is clipped, the gradient is x's

    def log_prob(self, x: torch.Tensor) -> torch.Tensor:
        """Elementwise log density; -inf outside [low, high]."""
        a, b, _ = self._standard_bounds()
        z = (x.double() - self.loc.double()) / self.scale.double()
        logp = (
            -0.5 * z**2 - torch.log(self.scale.double()) - 0.5 * math.log(2 * math.pi) - self._log_mass(a, b)
        )
        inside = (x >= self.low) & (x <= self.high)
        return torch.where(inside, logp, torch.full_like(logp, -math.inf)).to(self.loc.dtype)

    def entropy(self) -> torch.Tensor:
        """Exact elementwise entropy, the closed form (TFP's TruncatedNormal, which DreamerV2's actor
        uses, has the same): log(sqrt(2 pi e) scale Z) + (a phi(a) - b phi(b)) / (2 Z)."""
        a, b, _ = self._standard_bounds()  # the form is unchanged by mirroring
        log_z = self._log_mass(a, b)

        def pdf_over_z(t: torch.Tensor) -> torch.Tensor:  # phi(t) / Z in log space: both may underflow
            return torch.exp(-0.5 * t**2 - 0.5 * math.log(2 * math.pi) - log_z)

        tails = (a * pdf_over_z(a) - b * pdf_over_z(b)) / 2
        ent = 0.5 * math.log(2 * math.pi * math.e) + torch.log(self.scale.double()) + log_z + tails
        return ent.to(self.loc.dtype)

    @property
    def mode(self) -> torch.Tensor:
        return self.loc.clamp(self.low, self.high)


class ContinuousActor(nn.Module):
    """Actor over raw actions in [-1, 1], trained by backpropagating returns through the dynamics.

    dist="trunc_normal" (default; the paper's Table 2 and DreamerV2's): Normal(tanh(m), 2 sigmoid(s / 2) +
    min_std) truncated to [-1, 1] (std 1.1 at s = 0, as DreamerV2's init_std 0), exact entropy.
    dist="tanh_normal" (DreamerV1's, this project's earlier actor): tanh(Normal(m, softplus(s + b) +
    min_std)) with std init_std at s = 0; its entropy bonus is the Normal's before the tanh.
    """

    def __init__(
        self,
        feat_dim: int,
        action_dim: int,
        hidden: int = 400,
        layers: int = 4,
        init_std: float = 1.0,
        min_std: float = 0.1,
        dist: str = "trunc_normal",
    ):
        super().__init__()
        if dist not in RAW_ACTOR_DISTS:
            raise ValueError(f"raw actor dist {dist!r} is not allowed; choose one of {list(RAW_ACTOR_DISTS)}")
        self.dist_name = dist
        self.net = mlp(feat_dim, 2 * action_dim, hidden, layers)
        self.min_std = min_std
        self._std_bias = float(torch.log(torch.expm1(torch.tensor(init_std - min_std))))

    def dist(self, feat: torch.Tensor) -> TruncatedNormal | Normal:
        """The action distribution (trunc_normal) or the Normal before the tanh (tanh_normal)."""
        mean, std = self.net(feat).chunk(2, -1)
        if self.dist_name == "trunc_normal":
            return TruncatedNormal(torch.tanh(mean), 2 * torch.sigmoid(std / 2) + self.min_std)
        return Normal(mean, F.softplus(std + self._std_bias) + self.min_std)

    def sample(
        self, feat: torch.Tensor, explore: dict | None = None, generator: torch.Generator | None = None
    ):
        """(action with a reparameterization gradient, log-prob, entropy). The torch default generator
        draws unless `generator` is given."""
        dist = self.dist(feat)
        if isinstance(dist, TruncatedNormal):
            action = dist.rsample(generator=generator)
            return action, dist.log_prob(action).sum(-1), dist.entropy().sum(-1)
        eps = torch.randn(dist.loc.shape, generator=generator, dtype=dist.loc.dtype, device=dist.loc.device)
        raw = dist.loc + dist.scale * eps
        action = torch.tanh(raw)
        logp = (dist.log_prob(raw) - torch.log(1 - action.pow(2) + 1e-6)).sum(-1)
        return action, logp, dist.entropy().sum(-1)

    def mode(self, feat: torch.Tensor) -> torch.Tensor:
        # tanh(m) for both: the truncated normal's mode is its loc, which lies inside [-1, 1]
        mean, _ = self.net(feat).chunk(2, -1)
        return torch.tanh(mean)
