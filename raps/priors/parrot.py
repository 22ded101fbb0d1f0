"""PARROT (Singh et al., ICLR 2021): a state-conditioned normalizing flow from a latent z to the raw
action, learned by maximum likelihood on successful trials; RL then acts in z (control="parrot").

The flow. a = g(z; s), z ~ N(0, I) of the raw action's size, is a conditional RealNVP (Dinh et al.
2017): `couplings` affine coupling layers with alternating masks m (even / odd action entries). Each
keeps the masked entries and maps the others affinely, with a log-scale and shift computed from the
masked entries and the state features h(s):

    y = m * x + (1 - m) * (x * exp(s(m * x, h)) + t(m * x, h)),      log|det dy/dx| = sum((1 - m) s)

s is a bounded tanh (times `MAX_LOG_SCALE`) so that one layer never scales by more than e^3. h(s) is an
MLP state encoder of the state normalised with the training data's statistics (stored in the model).
Training maximises log p(a | s) = log N(g^-1(a; s)) + log|det d g^-1 / da| over (state, action) pairs.

No tanh at the end: the flow models actions in R^A and the action is clipped to the raw action bounds
[-1, 1] only when the prior acts, as raw control clips its input anyway. The data put many actions
exactly on the bounds (speed-limited moves saturate at +-1, the gripper command is +-1), where a tanh's
inverse is infinite; without it the inverse and log-determinant are exact everywhere (tested to 1e-5
against a numerical Jacobian). Those point masses would let a flow's density grow without bound, so the
training actions are dequantised with Gaussian noise (`action_noise`, 0.02: 2% of the action's half-range,
well below the differences between the data's distinct actions), and the held-out log-likelihood is
measured on held-out actions with the same noise from a fixed seed, as is the Gaussian baseline's.
The training states get Gaussian noise too (`state_noise`, 0.3 of each entry's standard deviation):
where a motion ends, nearby states of the
data take different actions, and a flow fitted to exact states puts all its mass on one of them and
almost none on the others, so held-out episodes, whose motions end a little elsewhere, get huge negative
log-likelihoods (measured on 8 scripted slide-cabinet episodes, 6 trained on, 1,000 steps: held-out
mean -133 nats per action without it, median 14; 13.9 with it; the diagonal Gaussian 7.7).

The data. Only successful episodes (`raps.priors.data.SUCCESS_RULE`: the sparse reward was ever > 0,
i.e. the episode completed at least one of its targets; Kitchen chains count the subtasks they
finished) are used, as PARROT trains on successful trials; a seeded share of them is held out. Their
idle rows are dropped (`idle_threshold`): the raw layout waits for each phase to settle (zero motion,
gripper command held) in states that look like the state where the next motion starts, hand still at
its waypoint; a Markov prior cannot tell the two apart, and with the waits in the data its most likely
action at every waypoint is to stay (measured: a z = 0 rollout on slide-cabinet stopped at its first
waypoint). Without them, z = 0 follows the data's motions.

The control. One z drives one raw control period (`steps_per_decision` 1). The agent's action in
[-1, 1]^A is scaled by `latent_bound` (2): z then covers +-2 standard deviations of the base
distribution per coordinate (95% of its mass), where the flow was trained, and z = 0, the base's mode,
maps to the prior's most likely behaviour in each state (PARROT's reading: the image of the base's mode,
not exactly the mode of p(a | s)), which an agent starting near zero repeats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from raps.priors.base import MODEL_FILE, STEPS_PER_DECISION, read_info
from raps.priors.data import SUCCESS_RULE, Normaliser, PriorDataset, pairs, split_episodes
from raps.priors.training import FitResult, TrainingConfig, base_record, fit, init_seeded

METHOD = "parrot"
#: Bound of a coupling layer's log-scale (tanh times this).
MAX_LOG_SCALE = 3.0
#: Seed offset of the held-out dequantisation noise (fixed: every evaluation sees the same data).
HELD_OUT_NOISE_SEED = 7_2021


@dataclass
class Config(TrainingConfig):
    """PARROT's hyper-parameters (and the loop's, `TrainingConfig`)."""

    steps: int = 10_000
    learning_rate: float = 3e-4
    couplings: int = 6
    """Affine coupling layers (masks alternate)."""
    hidden: int = 256
    """Width of the two hidden layers of each coupling's scale/shift net."""
    state_features: int = 64
    """Size of the state encoder's output, given to every coupling."""
    encoder_hidden: int = 256
    latent_bound: float = 2.0
    """The agent's z lies in [-latent_bound, latent_bound]^A (see the module docstring)."""
    action_noise: float = 0.02
    """Standard deviation of the dequantisation noise on training (and held-out) actions."""
    successful_only: bool = True
    """Train on the successful episodes only (PARROT's setting); False: every episode."""
    state_noise: float = 0.3
    """Standard deviation of Gaussian noise on the training states, in units of each entry's standard
    deviation (see the module docstring; 0: none)."""
    idle_threshold: float | None = 0.02
    """Drop the idle rows (motion entries within +-this, gripper command unchanged; see the module
    docstring); None: keep every row."""

    def check(self) -> None:
        super().check()
        for name in ("couplings", "hidden", "state_features", "encoder_hidden"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")
        if not (self.latent_bound > 0 and math.isfinite(self.latent_bound)):
            raise ValueError(f"latent_bound must be a positive number, got {self.latent_bound!r}")
        if not self.action_noise >= 0:
            raise ValueError(f"action_noise must be >= 0, got {self.action_noise!r}")
        if not self.state_noise >= 0:
            raise ValueError(f"state_noise must be >= 0, got {self.state_noise!r}")
        if self.idle_threshold is not None and not 0 <= self.idle_threshold < 1:
            raise ValueError(f"idle_threshold must be None or in [0, 1), got {self.idle_threshold!r}")


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class AffineCoupling(nn.Module):
    """One conditional affine coupling layer (see the module docstring)."""

    def __init__(self, mask: torch.Tensor, features: int, hidden: int):
        super().__init__()
        self.register_buffer("mask", mask)
        dim = mask.numel()
        self.net = _mlp([dim + features, hidden, hidden, 2 * dim])
        # Start as the identity: the flow begins as the base distribution and learns away from it.
        nn.init.zeros_(self.net[-1].weight)
        nn.init.zeros_(self.net[-1].bias)

    def _scale_shift(self, kept: torch.Tensor, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        raw_s, t = self.net(torch.cat([kept, h], dim=-1)).chunk(2, dim=-1)
        free = 1.0 - self.mask
        return MAX_LOG_SCALE * torch.tanh(raw_s) * free, t * free

    def forward(self, x: torch.Tensor, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(y, log|det dy/dx|) in the generative direction z -> a."""
        s, t = self._scale_shift(x * self.mask, h)
        return x * torch.exp(s) + t, s.sum(dim=-1)

    def inverse(self, y: torch.Tensor, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(x, log|det dx/dy|): the exact inverse (the kept entries are unchanged, so s, t are too)."""
        s, t = self._scale_shift(y * self.mask, h)
        return (y - t) * torch.exp(-s), -s.sum(dim=-1)


class ConditionalRealNVP(nn.Module):
    """a = g(z; s): the state encoder, the coupling layers and the state normalisation statistics."""

    def __init__(self, state_dim: int, action_dim: int, config: Config):
        super().__init__()
        self.state_dim, self.action_dim = state_dim, action_dim
        self.register_buffer("state_mean", torch.zeros(state_dim))
        self.register_buffer("state_std", torch.ones(state_dim))
        self.encoder = _mlp([state_dim, config.encoder_hidden, config.encoder_hidden, config.state_features])
        even = (torch.arange(action_dim) % 2 == 0).float()
        self.couplings = nn.ModuleList(
            AffineCoupling(even if i % 2 == 0 else 1.0 - even, config.state_features, config.hidden)
            for i in range(config.couplings)
        )

    def set_normaliser(self, normaliser: Normaliser) -> None:
        self.state_mean.copy_(torch.as_tensor(normaliser.mean))
        self.state_std.copy_(torch.as_tensor(normaliser.std))

    def features(self, states: torch.Tensor) -> torch.Tensor:
        """h(s) of raw (unnormalised) states (see `raps.priors.data.Normaliser`)."""
        from raps.priors.data import NORMALISED_CLIP

        z = ((states - self.state_mean) / self.state_std).clamp(-NORMALISED_CLIP, NORMALISED_CLIP)
        return self.encoder(z)

    def forward(self, z: torch.Tensor, states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(a, log|det da/dz|): latent to action."""
        h, x = self.features(states), z
        log_det = torch.zeros(z.shape[0], dtype=z.dtype)
        for layer in self.couplings:
            x, ld = layer(x, h)
            log_det = log_det + ld
        return x, log_det

    def inverse(self, a: torch.Tensor, states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(z, log|det dz/da|): action to latent."""
        h, x = self.features(states), a
        log_det = torch.zeros(a.shape[0], dtype=a.dtype)
        for layer in reversed(self.couplings):
            x, ld = layer.inverse(x, h)
            log_det = log_det + ld
        return x, log_det

    def log_prob(self, a: torch.Tensor, states: torch.Tensor) -> torch.Tensor:
        """log p(a | s) per row (nats)."""
        z, log_det = self.inverse(a, states)
        base = -0.5 * (z**2).sum(dim=-1) - 0.5 * self.action_dim * math.log(2 * math.pi)
        return base + log_det


def gaussian_log_prob(actions: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """log N(a; mean, diag(var)) per row."""
    d = np.asarray(actions, np.float64) - mean
    return -0.5 * (d**2 / var + np.log(2 * np.pi * var)).sum(axis=-1)


def used_episodes(dataset: PriorDataset, config: Config):
    """The episodes the prior learns from (see the module docstring), with a clear error if too few."""
    episodes = [e for e in dataset.episodes if e.successful] if config.successful_only else dataset.episodes
    if len(episodes) < 2:
        raise ValueError(
            f"dataset {dataset.dataset_id!r} has {len(episodes)} successful episode(s) of "
            f"{len(dataset.episodes)}; PARROT needs at least 2 (one held out); collect more episodes"
        )
    return episodes


def train(config: Config, dataset: PriorDataset, out_dir: Path, *, resume: bool = False) -> FitResult:
    """Fit the flow on the dataset's successful episodes into the prior directory `out_dir`."""
    config.check()
    episodes = used_episodes(dataset, config)
    train_idx, held_idx = split_episodes(len(episodes), config.held_out, config.seed)
    train_states, train_actions = pairs([episodes[i] for i in train_idx], config.idle_threshold)
    held_states, held_actions = pairs([episodes[i] for i in held_idx], config.idle_threshold)
    normaliser = Normaliser.fit(train_states)
    state_dim, action_dim = dataset.state_dim, dataset.action_dim

    model = init_seeded(config.seed, lambda: ConditionalRealNVP(state_dim, action_dim, config))
    model.set_normaliser(normaliser)
    states_t, actions_t = torch.as_tensor(train_states), torch.as_tensor(train_actions)
    state_std = torch.as_tensor(normaliser.std)
    noise = config.action_noise
    held_noise = torch.randn(
        held_actions.shape, generator=torch.Generator().manual_seed(HELD_OUT_NOISE_SEED + config.seed)
    )
    held_states_t = torch.as_tensor(held_states)
    held_actions_t = torch.as_tensor(held_actions) + noise * held_noise

    # The baseline: a diagonal Gaussian fitted to the training actions (their variance plus the noise's).
    mean = train_actions.astype(np.float64).mean(axis=0)
    var = train_actions.astype(np.float64).var(axis=0) + noise**2 + 1e-12
    baseline = float(gaussian_log_prob(held_actions_t.numpy(), mean, var).mean())

    def loss(m: ConditionalRealNVP, generator: torch.Generator) -> dict:
        rows = torch.randint(len(states_t), (config.batch_size,), generator=generator)
        a = actions_t[rows] + noise * torch.randn((config.batch_size, action_dim), generator=generator)
        s = states_t[rows]
        if config.state_noise > 0:
            s = s + config.state_noise * state_std * torch.randn(s.shape, generator=generator)
        nll = -m.log_prob(a, s).mean()
        return {"loss": nll, "log_likelihood": -nll.detach()}

    def evaluate(m: ConditionalRealNVP) -> dict:
        lls = [
            m.log_prob(held_actions_t[i : i + 4096], held_states_t[i : i + 4096])
            for i in range(0, len(held_actions_t), 4096)
        ]
        return {"log_likelihood": float(torch.cat(lls).mean()), "gaussian_log_likelihood": baseline}

    record = base_record(
        METHOD,
        config,
        dataset,
        state_dim=state_dim,
        action_dim=action_dim,
        latent_dim=action_dim,
        latent_bound=float(config.latent_bound),
        steps_per_decision=STEPS_PER_DECISION[METHOD],
        success_rule=SUCCESS_RULE if config.successful_only else "every episode is used",
        episodes_used={
            "successful": sum(e.successful for e in dataset.episodes),
            "of": len(dataset.episodes),
            "train": [int(episodes[i].index) for i in train_idx],
            "held_out": [int(episodes[i].index) for i in held_idx],
            "train_steps": len(train_actions),
            "held_out_steps": len(held_actions),
        },
        held_out_metric="mean log-likelihood per held-out action (nats), dequantised as in training",
    )
    return fit(out_dir, config, model, loss, evaluate, record, resume=resume)


class ParrotPrior:
    """A trained PARROT flow as a `BehaviourPrior`: action(state) = clip(g(z; state), -1, 1)."""

    method = METHOD
    steps_per_decision = STEPS_PER_DECISION[METHOD]

    def __init__(self, model: ConditionalRealNVP, latent_bound: float):
        self.model = model.eval()
        self.state_dim, self.action_dim = model.state_dim, model.action_dim
        self.latent_dim, self.latent_bound = model.action_dim, float(latent_bound)
        self._z = np.zeros(self.latent_dim, dtype=np.float32)

    def reset(self) -> None:
        self._z = np.zeros(self.latent_dim, dtype=np.float32)

    def begin(self, z: np.ndarray, state: np.ndarray) -> None:
        z = np.asarray(z, dtype=np.float32)
        if z.shape != (self.latent_dim,):
            raise ValueError(f"z has shape {z.shape}, expected ({self.latent_dim},)")
        self._z = z

    def action(self, state: np.ndarray) -> np.ndarray:
        s = np.asarray(state, dtype=np.float32).reshape(1, self.state_dim)
        with torch.no_grad():
            a, _ = self.model(torch.as_tensor(self._z).reshape(1, -1), torch.as_tensor(s))
        return np.clip(a.numpy()[0].astype(np.float64), -1.0, 1.0)

    def prior(self, states):
        return None


def load(path) -> ParrotPrior:
    info = read_info(path)
    if info.method != METHOD:
        raise ValueError(f"prior {str(path)!r} is a {info.method!r} prior, not a PARROT one")
    fields = Config.__dataclass_fields__
    config = Config(**{k: v for k, v in info.record["config"].items() if k in fields})
    model = ConditionalRealNVP(info.state_dim, info.action_dim, config)
    model.load_state_dict(torch.load(Path(path) / MODEL_FILE, weights_only=True))
    return ParrotPrior(model, config.latent_bound)


__all__ = ["Config", "ConditionalRealNVP", "ParrotPrior", "gaussian_log_prob", "load", "train"]
