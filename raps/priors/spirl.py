"""SPiRL-CL: a skill VAE with a closed-loop decoder and a learned state-conditioned skill prior (Pertsch,
Lee and Lim, CoRL 2020; the closed-loop variant of its code base), as a `BehaviourPrior`.

The model, trained on 10-step chunks of a dataset's raw actions (cut within episodes):

* encoder q(z | a_t..a_{t+9}): an MLP over the flattened chunk. SPiRL's code uses an LSTM; a chunk
  here has a fixed length, so an MLP sees the same sequence at once, with no recurrence to unroll
  (cheaper per batch on a CPU), and loses nothing that a variable length would need;
* closed-loop decoder a_k = dec(z, s_k): an MLP over the skill and the *current* normalised state, so
  a skill corrects itself as it runs (SPiRL-CL's decoder; the open-loop SPiRL decodes the whole chunk
  from z and the first state);
* skill prior p(z | s_t): a Gaussian MLP on the chunk's first state, trained to match the posterior by
  KL(q || p) with the gradient stopped into q (SPiRL's), so the prior never pulls the skills.

Losses, both as means over their elements as in SPiRL's code: reconstruction MSE + beta * KL(q ||
N(0, I)) with SPiRL's beta = 5e-4, plus the prior's KL(sg(q) || p).

Settings from SPiRL's Kitchen configuration (as we read its code): chunk length 10 (n_rollout_steps),
10-D latent (nz_vae), beta 5e-4 (kl_div_weight), 128 hidden units (nz_mid), 5 processing layers in the
decoder and prior, batch 128, learning rate 1e-3 (SPiRL's optimizer is RAdam; the shared prior loop's
is Adam). Ours: the MLP encoder (3 layers), the training length (gradient steps, not SPiRL's 100
epochs of D4RL's 156k steps), the prior's std floor and the data-derived latent bound.

The latent bound. With beta this small the posteriors are not N(0, 1): their means spread over a scale
the data decides. The bound is therefore measured after training: the 99.5th percentile of |z| over
samples of p(z | s) at the training chunks' states (all dimensions pooled), rounded up to 0.1, so that
nearly all of the prior's mass lies inside the box the RL agent acts in (`Config.latent_bound` fixes it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.distributions import Independent, Normal

from raps.priors.base import MODEL_FILE, read_info
from raps.priors.data import MIN_STD, NORMALISED_CLIP, Normaliser, PriorDataset, split_episodes
from raps.priors.training import FitResult, TrainingConfig, base_record, fit, init_seeded

METHOD = "spirl"
#: Raw control periods one skill drives.
STEPS_PER_DECISION = 10
LOG_STD_RANGE = (-10.0, 2.0)
#: The skill prior's smallest std. Off the data its network extrapolates, and an unbounded confidence
#: there gives log-densities (and so SAC's KL estimates) of 1e7 nats and more, which swamp the critic's
#: target; 0.05 is a hundredth of a typical latent box (|z| < 2.5) and below most posteriors' stds.
PRIOR_MIN_STD = 0.05


@dataclass
class Config(TrainingConfig):
    """SPiRL-CL's hyper-parameters (defaults: SPiRL's Kitchen settings where known, see the module doc)
    on top of the shared loop's (steps, seed, learning rate, held-out share, logging, checkpoints)."""

    steps: int = 10_000
    """Gradient steps. On 400 scripted kitchen-mixed episodes (360 train) the held-out reconstruction
    stopped improving by 10,000 steps (MSE 0.020, 0.022 at 40,000) and the prior's held-out likelihood
    fell behind the state-independent Gaussian's after ~12,000 (it overfits): 10,000 by default."""
    batch_size: int = 128
    """SPiRL's batch size."""
    chunk_length: int = STEPS_PER_DECISION
    """Raw actions per skill (SPiRL's n_rollout_steps); one RL decision runs this many raw periods."""
    latent_dim: int = 10
    """Skill latent size (SPiRL's nz_vae)."""
    beta: float = 5e-4
    """Weight of KL(q || N(0, I)) (SPiRL's kl_div_weight)."""
    hidden: int = 128
    """Hidden units of every network (SPiRL's nz_mid)."""
    encoder_layers: int = 3
    decoder_layers: int = 5
    """Hidden layers of the closed-loop decoder (SPiRL's n_processing_layers)."""
    prior_layers: int = 5
    latent_bound: float | None = None
    """The box the RL agent's z lies in; None: measured from the trained prior (module doc)."""

    def check(self) -> None:
        super().check()
        for name in (
            "chunk_length",
            "latent_dim",
            "hidden",
            "encoder_layers",
            "decoder_layers",
            "prior_layers",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"spirl {name} must be a positive integer, got {value!r}")
        if not (isinstance(self.beta, (int, float)) and math.isfinite(self.beta) and self.beta >= 0):
            raise ValueError(f"spirl beta must be a finite number >= 0, got {self.beta!r}")
        bound = self.latent_bound
        if bound is not None and not (isinstance(bound, (int, float)) and 0 < bound < math.inf):
            raise ValueError(f"spirl latent_bound must be a positive finite number or None, got {bound!r}")


# ---- data ------------------------------------------------------------------------------------------
@dataclass
class Chunks:
    """Every window of `length` consecutive raw periods inside an episode: states (N, L, S) seen at
    each period and the actions (N, L, A) taken there."""

    states: np.ndarray
    actions: np.ndarray

    def __len__(self) -> int:
        return len(self.actions)


def cut_chunks(episodes: list[tuple[np.ndarray, np.ndarray]], length: int) -> Chunks:
    """Chunks of `length` from (states (T+1, S), actions (T, A)) episodes (a Minari episode's
    observations and actions); episodes shorter than `length` give none. Windows never cross episodes."""
    states, actions = [], []
    for obs, act in episodes:
        obs, act = np.asarray(obs, np.float32), np.asarray(act, np.float32)
        if len(obs) < len(act):
            raise ValueError(
                f"an episode has {len(obs)} states for {len(act)} actions; it needs one per action"
            )
        for t in range(len(act) - length + 1):
            states.append(obs[t : t + length])
            actions.append(act[t : t + length])
    if not actions:
        raise ValueError(f"no episode has {length} raw actions: no skill chunk to train on")
    return Chunks(np.stack(states), np.stack(actions))


# ---- networks --------------------------------------------------------------------------------------
def mlp(inputs: int, hidden: int, layers: int, outputs: int) -> nn.Sequential:
    mods: list[nn.Module] = []
    size = inputs
    for _ in range(layers):
        mods += [nn.Linear(size, hidden), nn.LeakyReLU(0.2)]
        size = hidden
    mods.append(nn.Linear(size, outputs))
    return nn.Sequential(*mods)


def diagonal_gaussian(params: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    mean, log_std = params.chunk(2, dim=-1)
    return mean, log_std.clamp(*LOG_STD_RANGE)


def gaussian_kl(mean_q, log_std_q, mean_p, log_std_p) -> torch.Tensor:
    """Elementwise KL(N(mean_q, std_q) || N(mean_p, std_p)) of diagonal Gaussians."""
    var_q, var_p = (2 * log_std_q).exp(), (2 * log_std_p).exp()
    return log_std_p - log_std_q + (var_q + (mean_q - mean_p) ** 2) / (2 * var_p) - 0.5


class SpirlModel(nn.Module):
    """Encoder, closed-loop decoder and skill prior, with the state normalisation as buffers (so that
    model.pt alone reproduces the prior)."""

    def __init__(self, config: Config, state_dim: int, action_dim: int):
        super().__init__()
        self.config, self.state_dim, self.action_dim = config, int(state_dim), int(action_dim)
        c = config
        self.encoder = mlp(c.chunk_length * action_dim, c.hidden, c.encoder_layers, 2 * c.latent_dim)
        self.decoder = mlp(state_dim + c.latent_dim, c.hidden, c.decoder_layers, action_dim)
        self.skill_prior = mlp(state_dim, c.hidden, c.prior_layers, 2 * c.latent_dim)
        self.register_buffer("state_mean", torch.zeros(state_dim))
        self.register_buffer("state_std", torch.ones(state_dim))

    def set_normalisation(self, normaliser: Normaliser) -> None:
        """The training episodes' statistics (`raps.priors.data.Normaliser`: std floored at MIN_STD)."""
        self.state_mean.copy_(torch.as_tensor(normaliser.mean))
        self.state_std.copy_(torch.as_tensor(np.maximum(normaliser.std, MIN_STD)))

    def normalise(self, states: torch.Tensor) -> torch.Tensor:
        """As `Normaliser`, in torch (the decoder runs on it every raw period, SAC on every batch)."""
        return ((states - self.state_mean) / self.state_std).clamp(-NORMALISED_CLIP, NORMALISED_CLIP)

    def posterior(self, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """q(z | chunk): mean and log std, (N, latent_dim) each, from actions (N, L, A)."""
        return diagonal_gaussian(self.encoder(actions.flatten(1)))

    def prior_params(self, states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """p(z | s): mean and log std (at least log PRIOR_MIN_STD) from raw (unnormalised) states (..., S)."""
        mean, log_std = diagonal_gaussian(self.skill_prior(self.normalise(states)))
        return mean, log_std.clamp(min=math.log(PRIOR_MIN_STD))

    def decode(self, z: torch.Tensor, states: torch.Tensor) -> torch.Tensor:
        """a = dec(z, s) for raw states (..., S) and skills (..., latent_dim) that broadcast."""
        z = z.expand(*states.shape[:-1], z.shape[-1])
        return self.decoder(torch.cat([self.normalise(states), z], dim=-1))

    def losses(self, states: torch.Tensor, actions: torch.Tensor, noise: torch.Tensor) -> dict:
        """The training losses of a batch (states (N, L, S), actions (N, L, A)); `noise` (N, latent_dim)
        is the reparameterisation's standard normal draw (the caller's generator)."""
        mean_q, log_std_q = self.posterior(actions)
        z = mean_q + log_std_q.exp() * noise
        reconstruction = ((self.decode(z[:, None, :], states) - actions) ** 2).mean()
        zeros = torch.zeros_like(mean_q)
        kl_standard = gaussian_kl(mean_q, log_std_q, zeros, zeros).mean()
        mean_p, log_std_p = self.prior_params(states[:, 0])
        # The prior follows the posterior, never the reverse (SPiRL's stop-gradient).
        kl_prior = gaussian_kl(mean_q.detach(), log_std_q.detach(), mean_p, log_std_p).mean()
        total = reconstruction + self.config.beta * kl_standard + kl_prior
        logged = {"reconstruction": reconstruction, "kl": kl_standard, "prior_kl": kl_prior}
        return {"loss": total, **{k: v.detach() for k, v in logged.items()}}


# ---- metrics ---------------------------------------------------------------------------------------
@torch.no_grad()
def evaluate(model: SpirlModel, chunks: Chunks, fit_on: Chunks | None = None) -> dict:
    """Held-out metrics of `chunks`:

    * reconstruction_mse: the decoder's MSE from the posterior mean (closed loop on the recorded
      states), against two baselines: mean_chunk_mse, predicting every chunk by the mean chunk of
      `fit_on` (the data's average 10-step action sequence), and chunk_mean_mse, predicting every
      action of a chunk by that chunk's own mean action (a constant-action skill that knows the
      chunk, a much stronger bar where actions saturate);
    * prior_log_likelihood: mean log p(mu_q | s_t) of the posterior means under the learned prior
      (per chunk, summed over dimensions), against gaussian_log_likelihood: the same under one
      state-independent diagonal Gaussian fitted to the posterior means of `fit_on` (the training
      chunks; default `chunks` themselves, which favours the baseline).
    """
    model.eval()
    states, actions = torch.as_tensor(chunks.states), torch.as_tensor(chunks.actions)
    mean_q, _ = model.posterior(actions)
    reconstruction = float(((model.decode(mean_q[:, None, :], states) - actions) ** 2).mean())
    chunk_mean = float(((actions - actions.mean(1, keepdim=True)) ** 2).mean())
    reference = actions if fit_on is None else torch.as_tensor(fit_on.actions)
    mean_chunk = float(((actions - reference.mean(0)) ** 2).mean())
    mean_p, log_std_p = model.prior_params(states[:, 0])
    prior_ll = Independent(Normal(mean_p, log_std_p.exp()), 1).log_prob(mean_q)
    fit = mean_q if fit_on is None else model.posterior(torch.as_tensor(fit_on.actions))[0]
    baseline = Independent(Normal(fit.mean(0), fit.std(0).clamp(min=1e-6)), 1).log_prob(mean_q)
    model.train()
    return {
        "chunks": len(chunks),
        "reconstruction_mse": reconstruction,
        "mean_chunk_mse": mean_chunk,
        "chunk_mean_mse": chunk_mean,
        "prior_log_likelihood": float(prior_ll.mean()),
        "gaussian_log_likelihood": float(baseline.mean()),
    }


@torch.no_grad()
def measure_latent_bound(model: SpirlModel, states: np.ndarray, seed: int, quantile: float = 0.995) -> float:
    """The quantile of |z| over one draw of p(z | s) per state, rounded up to 0.1 (module doc)."""
    gen = torch.Generator().manual_seed(int(seed))
    mean, log_std = model.prior_params(torch.as_tensor(np.asarray(states, np.float32)))
    z = mean + log_std.exp() * torch.randn(mean.shape, generator=gen)
    value = float(torch.quantile(z.abs().flatten()[:1_000_000], quantile))
    return max(0.1, math.ceil(value * 10) / 10)


# ---- training --------------------------------------------------------------------------------------
def build_model(config: Config, state_dim: int, action_dim: int) -> SpirlModel:
    return init_seeded(config.seed, lambda: SpirlModel(config, state_dim, action_dim))


def train(config: Config, dataset: PriorDataset, out_dir: Path, *, resume: bool = False) -> FitResult:
    """Train SPiRL-CL on a raw-layout dataset into the prior directory `out_dir` (the shared loop of
    `raps.priors.training`: checkpoints, exact resume, TensorBoard), then measure the latent bound and
    write the held-out metrics and the bound into prior.json."""
    config.check()
    train_idx, held_idx = split_episodes(len(dataset.episodes), config.held_out, config.seed)
    episodes = [(e.states, e.actions) for e in dataset.episodes]
    train_chunks = cut_chunks([episodes[i] for i in train_idx], config.chunk_length)
    held_chunks = cut_chunks([episodes[i] for i in held_idx], config.chunk_length)
    model = build_model(config, dataset.state_dim, dataset.action_dim)
    model.set_normalisation(Normaliser.fit(np.concatenate([dataset.episodes[i].states for i in train_idx])))
    states, actions = torch.as_tensor(train_chunks.states), torch.as_tensor(train_chunks.actions)

    def loss(model: SpirlModel, generator: torch.Generator) -> dict:
        idx = torch.randint(0, len(train_chunks), (config.batch_size,), generator=generator)
        noise = torch.randn((config.batch_size, config.latent_dim), generator=generator)
        return model.losses(states[idx], actions[idx], noise)

    def held_out(model: SpirlModel) -> dict:
        return evaluate(model, held_chunks, fit_on=train_chunks)

    record = base_record(
        METHOD,
        config,
        dataset,
        state_dim=dataset.state_dim,
        action_dim=dataset.action_dim,
        latent_dim=config.latent_dim,
        # Provisional until training ends: measured from the trained prior (module doc).
        latent_bound=float(config.latent_bound or 0.0),
        steps_per_decision=config.chunk_length,
        split={"train_episodes": len(train_idx), "held_out_episodes": len(held_idx)},
        chunks={"train": len(train_chunks), "held_out": len(held_chunks)},
    )

    def finish(model: SpirlModel) -> dict:
        if config.latent_bound:
            return {"latent_bound": float(config.latent_bound), "latent_bound_rule": "fixed by the config"}
        bound = measure_latent_bound(model, train_chunks.states[:, 0], config.seed)
        rule = "99.5th percentile of |z| ~ p(z|s) at the training states"
        return {"latent_bound": float(bound), "latent_bound_rule": rule}

    return fit(out_dir, config, model, loss, held_out, record, resume=resume, finish=finish)


# ---- the behaviour prior ---------------------------------------------------------------------------
class SpirlPrior:
    """A trained SPiRL-CL model as a `raps.priors.base.BehaviourPrior`: `begin` holds the skill z,
    `action` decodes the current raw action from z and the current state (closed loop)."""

    method = METHOD

    def __init__(self, model: SpirlModel, latent_bound: float, action_low=-1.0, action_high=1.0):
        self.model = model.eval()
        self.latent_dim = int(model.config.latent_dim)
        self.latent_bound = float(latent_bound)
        self.steps_per_decision = int(model.config.chunk_length)
        self.state_dim, self.action_dim = model.state_dim, model.action_dim
        self.action_low, self.action_high = action_low, action_high
        self._z: torch.Tensor | None = None

    def reset(self) -> None:
        self._z = None

    def begin(self, z: np.ndarray, state: np.ndarray) -> None:
        z = np.asarray(z, dtype=np.float32)
        if z.shape != (self.latent_dim,) or not np.all(np.isfinite(z)):
            raise ValueError(f"a SPiRL skill is a finite ({self.latent_dim},) vector, got shape {z.shape}")
        self._z = torch.as_tensor(z)

    @torch.no_grad()
    def action(self, state: np.ndarray) -> np.ndarray:
        if self._z is None:
            raise RuntimeError("SpirlPrior.action before begin(z, state): no skill is running")
        s = torch.as_tensor(np.asarray(state, dtype=np.float32))
        if s.shape != (self.state_dim,):
            raise ValueError(
                f"the SPiRL prior conditions on a ({self.state_dim},) state, got {tuple(s.shape)}"
            )
        a = self.model.decode(self._z, s).numpy().astype(np.float32)
        return np.clip(a, self.action_low, self.action_high)

    def prior(self, states: torch.Tensor) -> torch.distributions.Distribution:
        """p(z | s), a diagonal Gaussian over the (unbounded) latent, batch shape states.shape[:-1]."""
        mean, log_std = self.model.prior_params(states.to(torch.float32))
        return Independent(Normal(mean, log_std.exp()), 1)


def load(path: Path) -> SpirlPrior:
    """The SPiRL-CL prior saved in directory `path` (by `train`)."""
    info = read_info(path)
    if info.method != METHOD:
        raise ValueError(f"prior {str(path)!r} is a {info.method!r} prior, not a SPiRL one")
    names = {f.name for f in fields(Config)}
    config = Config(**{k: v for k, v in info.record["config"].items() if k in names})
    model = SpirlModel(config, info.state_dim, info.action_dim)
    model.load_state_dict(torch.load(Path(path) / MODEL_FILE, map_location="cpu", weights_only=True))
    return SpirlPrior(model, info.latent_bound)
