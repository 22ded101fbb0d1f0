"""Dreamer's actors (PyTorch): the hybrid actor over primitives (a categorical over the primitive, a
Gaussian over its arguments) and the raw-action actor (truncated normal, DreamerV2's and the paper's
Table 2, or tanh-Normal as an option).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn
from torch.distributions import Normal

from raps.agents.dreamer.config import RAW_ACTOR_DISTS
from raps.agents.dreamer.networks import mlp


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
