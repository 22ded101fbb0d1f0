"""SPiRL-CL (`raps.priors.spirl`) and SAC regularised towards its skill prior (`PriorSAC`), on a real
small dataset: the session's scripted kitchen-slide-cabinet episodes (tests/prior_fixtures.py, shared
with the PARROT tests) in the raw layout."""

import json
import math

import gymnasium as gym
import numpy as np
import prior_fixtures
import pytest
import torch

pytest.importorskip("minari")

from prior_fixtures import DATASET, TASK, data_path_kept  # noqa: E402

from raps.priors import BehaviourPrior, load_prior, spirl, train_prior  # noqa: E402
from raps.priors.base import read_info  # noqa: E402

# One worker runs every prior test: the session fixtures (prior_fixtures.py) are made once, not per worker.
pytestmark = pytest.mark.xdist_group("priors")

#: The session fixture (shared with tests/test_priors.py and tests/test_parrot.py).
slide_data = prior_fixtures.slide_data
#: A small model that trains in seconds (the defaults are SPiRL's, see raps.priors.spirl).
SMALL = {"hidden": 64, "encoder_layers": 2, "decoder_layers": 3, "prior_layers": 3, "held_out": 0.25}


@pytest.fixture(scope="module")
def data_path(slide_data):
    return slide_data[0]


@pytest.fixture(scope="module")
def prior_dir(data_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("spirl-prior") / "prior"
    config = spirl.Config(steps=400, eval_every=200, checkpoint_every=200, **SMALL)
    with data_path_kept():
        train_prior("spirl", DATASET, out, data_path=data_path, config=config)
    return out


def test_chunks_stay_inside_episodes():
    a = np.arange(12, dtype=np.float32).reshape(12, 1)
    b = 100 + np.arange(5, dtype=np.float32).reshape(5, 1)
    chunks = spirl.cut_chunks([(np.vstack([a, [[-1]]]), a), (np.vstack([b, [[-1]]]), b)], 4)
    # 12 - 4 + 1 windows of the first episode; the second (5 actions) gives 2; none straddle the two.
    assert len(chunks) == 9 + 2
    assert np.all(np.diff(chunks.actions[..., 0], axis=1) == 1)
    assert np.array_equal(chunks.states[:, :, 0], chunks.actions[:, :, 0])
    with pytest.raises(ValueError, match="no episode has 20 raw actions"):
        spirl.cut_chunks([(np.vstack([a, [[-1]]]), a)], 20)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"latent_dim": 0}, "latent_dim must be a positive integer"),
        ({"beta": -1.0}, "beta must be a finite number >= 0"),
        ({"latent_bound": 0.0}, "latent_bound must be a positive finite number or None"),
        ({"held_out": 1.0}, r"held_out must be a share in \(0, 1\)"),
    ],
)
def test_bad_config_is_refused(change, message):
    with pytest.raises(ValueError, match=message):
        spirl.Config(**change).check()


def test_held_out_reconstruction_and_prior_beat_baselines(prior_dir):
    record = json.loads((prior_dir / "prior.json").read_text())
    held = record["held_out"]
    assert held["chunks"] > 100
    # Well below predicting every held-out chunk by the training data's mean chunk.
    assert held["reconstruction_mse"] < 0.5 * held["mean_chunk_mse"], held
    # The state-conditioned prior explains the held-out skills better than one Gaussian for all states.
    assert held["prior_log_likelihood"] > held["gaussian_log_likelihood"], held
    assert record["steps_per_decision"] == 10 and record["latent_dim"] == 10
    assert 0 < record["latent_bound"] < 20 and record["cost"]["cpu_seconds"] > 0


def test_loaded_prior_is_a_behaviour_prior(prior_dir):
    prior = load_prior(prior_dir)
    info = read_info(prior_dir)
    assert isinstance(prior, BehaviourPrior) and prior.method == "spirl"
    assert (prior.state_dim, prior.action_dim) == (info.state_dim, 7)
    assert prior.latent_bound == info.latent_bound
    state = np.zeros(prior.state_dim, np.float32)
    with pytest.raises(RuntimeError, match="before begin"):
        prior.action(state)
    prior.reset()
    prior.begin(np.full(10, 50.0, np.float32), state)  # far outside the data: the action stays clipped
    action = prior.action(state)
    assert action.shape == (7,) and action.dtype == np.float32 and np.all(np.abs(action) <= 1)
    with pytest.raises(ValueError, match=r"\(10,\) vector"):
        prior.begin(np.zeros(3), state)
    dist = prior.prior(torch.zeros(5, prior.state_dim))
    assert dist.batch_shape == (5,) and dist.event_shape == (10,)
    # The prior's means lie inside the box the RL agent acts in (the measured bound).
    assert torch.all(dist.mean.abs() < prior.latent_bound)


def test_decoder_is_closed_loop(prior_dir):
    """The same skill gives different actions in different states (the decoder reads the state)."""
    prior = load_prior(prior_dir)
    z = np.zeros(10, np.float32)
    prior.begin(z, np.zeros(prior.state_dim, np.float32))
    rng = np.random.default_rng(0)
    a = [prior.action(rng.normal(0, 1, prior.state_dim).astype(np.float32)) for _ in range(2)]
    assert not np.allclose(a[0], a[1])


def test_resumed_training_matches_uninterrupted(data_path, tmp_path):
    config = spirl.Config(steps=40, eval_every=20, checkpoint_every=20, **SMALL)
    short = spirl.Config(steps=20, eval_every=20, checkpoint_every=20, **SMALL)
    with data_path_kept():
        train_prior("spirl", DATASET, tmp_path / "full", data_path=data_path, config=config)
        train_prior("spirl", DATASET, tmp_path / "part", data_path=data_path, config=short)
        train_prior("spirl", None, tmp_path / "part", data_path=data_path, steps=40, resume=True)
    full = torch.load(tmp_path / "full" / "model.pt", weights_only=True)
    part = torch.load(tmp_path / "part" / "model.pt", weights_only=True)
    assert all(torch.equal(full[k], part[k]) for k in full)


# ---- SAC towards the prior ------------------------------------------------------------------------
class SkillSpace(gym.Env):
    """The shape of control="spirl" from state for PriorSAC's own checks: observations are states of the
    dataset (drawn at random), actions skills in Box(-1, 1, (10,)); random rewards, 5-step episodes."""

    def __init__(self, states: np.ndarray):
        self.states = np.asarray(states, np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, self.states.shape[1:], np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (10,), np.float32)
        self.t = 0

    def _obs(self):
        return self.states[self.np_random.integers(len(self.states))]

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        return self._obs(), float(self.np_random.random()), False, self.t >= 5, {}


@pytest.fixture(scope="module")
def states(data_path):
    from raps.priors.data import load_dataset

    with data_path_kept():
        return np.concatenate([e.states for e in load_dataset(DATASET, data_path).episodes])


def _prior_sac(prior_dir, states, target: float, **kwargs):
    from stable_baselines3.common.logger import Logger

    from raps.agents.sb3.prior_sac import PriorSAC

    model = PriorSAC(
        "MlpPolicy",
        SkillSpace(states),
        prior_path=str(prior_dir),
        target_divergence=target,
        learning_starts=20,
        batch_size=32,
        ent_coef="auto_0.1",
        seed=0,
        **kwargs,
    )
    # No outputs, and no stray dated folder in the temp dir (SB3's default logger makes one per learn).
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


@pytest.mark.parametrize(("target", "direction"), [(-1e6, 1), (1e6, -1)])
def test_alpha_moves_towards_the_target_divergence(prior_dir, states, target, direction):
    """KL above its target raises alpha (the penalty tightens); below it, alpha falls."""
    model = _prior_sac(prior_dir, states, target)
    before = float(model.log_ent_coef.detach().exp())
    model.learn(40)
    after = float(model.log_ent_coef.detach().exp())
    assert math.copysign(1, after - before) == direction, (before, after)
    assert "train/prior_kl" in model.logger.name_to_value


def test_warm_up_draws_skills_from_the_prior_and_the_actor_starts_near_it(prior_dir, states):
    model = _prior_sac(prior_dir, states, 5.0, prior_init_steps=150)
    prior = model.behaviour_prior
    obs = torch.as_tensor(states[::40])

    def kl() -> float:
        with torch.no_grad():
            return float(model.prior_divergence(obs, *model.actor.action_log_prob(obs)).mean())

    before = kl()
    model.learn(21)  # 20 warm-up steps, then the fit and one update
    stored = model.replay_buffer.observations[:20, 0], model.replay_buffer.actions[:20, 0]
    with torch.no_grad():
        dist = prior.prior(torch.as_tensor(stored[0]))
    # Warm-up skills are prior samples: within a few stds of the prior's mean (uniform ones are not).
    z = torch.as_tensor(stored[1]) * prior.latent_bound
    assert float(((z - dist.mean) / dist.stddev).abs().mean()) < 2.0
    assert model.prior_init_done and kl() < 0.5 * before, (before, kl())


def test_divergence_accounts_for_the_squashing_and_the_bound(prior_dir, states):
    """The estimate equals log pi(z|s) - log p(z|s) computed by hand for z = B tanh(u)."""
    model = _prior_sac(prior_dir, states, 5.0)
    prior = model.behaviour_prior
    obs = torch.as_tensor(states[::50][:6])
    mean, log_std, _ = model.actor.get_action_dist_params(obs)
    u = mean + log_std.exp() * torch.randn(mean.shape, generator=torch.Generator().manual_seed(1))
    a = torch.tanh(u)
    bound = prior.latent_bound
    log_pi_u = torch.distributions.Normal(mean, log_std.exp()).log_prob(u).sum(-1)
    log_pi_z = log_pi_u - torch.log(bound * (1 - a**2) + 1e-12).sum(-1)
    by_hand = log_pi_z - prior.prior(obs).log_prob(bound * a)
    log_prob = model.actor.action_dist.proba_distribution(mean, log_std).log_prob(a, u)
    assert torch.allclose(model.prior_divergence(obs, a, log_prob).reshape(-1), by_hand, atol=1e-3)


def test_prior_sac_saves_and_loads(prior_dir, states, tmp_path):
    from raps.agents.sb3.prior_sac import PriorSAC

    model = _prior_sac(prior_dir, states, 3.0)
    model.learn(25)
    model.save(tmp_path / "model.zip")
    loaded = PriorSAC.load(tmp_path / "model.zip", env=SkillSpace(states))
    assert loaded.prior_path == str(prior_dir) and loaded.target_divergence == 3.0
    assert loaded.behaviour_prior.latent_bound == model.behaviour_prior.latent_bound
    obs = np.zeros(model.behaviour_prior.state_dim, np.float32)
    assert np.array_equal(
        model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0]
    )


def test_prior_sac_refuses_spaces_it_cannot_read(prior_dir, states):
    from raps.agents.sb3.prior_sac import PriorSAC

    env = SkillSpace(states[:, :3])
    with pytest.raises(ValueError, match="it needs obs='state'"):
        PriorSAC("MlpPolicy", env, prior_path=str(prior_dir))


# ---- control="spirl" -------------------------------------------------------------------------------
def _spirl_env(prior_dir, **kwargs):
    import raps

    return raps.make(TASK, control="spirl", prior=str(prior_dir), obs="state", seed=42, **kwargs)


def test_spirl_control_passes_check_env_and_keeps_the_info_contract(prior_dir):
    from gymnasium.utils.env_checker import check_env

    env = _spirl_env(prior_dir)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (10,), np.float32)
    assert env.unwrapped.horizon == 28  # Kitchen's 280 raw periods, 10 per skill
    check_env(env, skip_render_check=True)
    env.reset(seed=0)
    keys = None
    for _ in range(3):
        _, reward, _, _, info = env.step(env.action_space.sample())
        assert info["primitive"] == "spirl" and info["primitive_index"] == -1
        assert info["low_level_steps"] == 10 * env.unwrapped.task.raw_low_level_steps
        assert isinstance(info["success"], bool) and info["args"].dtype == np.float64
        keys = keys or sorted(info)
        assert sorted(info) == keys and info["args"].shape == (10,)


def test_spirl_control_is_deterministic_for_a_seed(prior_dir):
    def rollout():
        env = _spirl_env(prior_dir)
        obs, _ = env.reset(seed=3)
        rng = np.random.default_rng(5)
        out = [obs]
        for _ in range(4):
            out.append(env.step(rng.uniform(-1, 1, 10).astype(np.float32))[0])
        return np.stack(out)

    assert np.array_equal(rollout(), rollout())


def test_prior_train_and_sac_over_skills_end_to_end(data_path, tmp_path):
    """`raps prior train --method spirl` then `raps train --control spirl --prior DIR --algo sac`."""
    from raps.cli import main

    out = tmp_path / "prior"
    with data_path_kept():
        main(["prior", "train", "--method", "spirl", "--dataset", DATASET, "--data-path", str(data_path),
              "--out", str(out), "--steps", "30"])  # fmt: skip
    assert load_prior(out).latent_dim == 10
    run = tmp_path / "run"
    # 3 episodes of 28 skills (840 raw periods): 30 warm-up steps, then SAC's updates.
    main(["train", "--task", TASK, "--control", "spirl", "--prior", str(out), "--algo", "sac",
          "--obs", "state", "--total-steps", "84", "--sac.learning-starts", "30", "--sac.batch-size", "32",
          "--sac.prior-init-steps", "20", "--eval-episodes", "1", "--eval-every", "56", "--no-video",
          "--no-progress", "--run-dir", str(run)])  # fmt: skip
    rows = (run / "metrics.csv").read_text().splitlines()
    assert rows[0].startswith("env_steps") and rows[-1].split(",")[0] == "84"
    assert json.loads((run / "config.json").read_text())["prior"]["path"] == str(out)
