"""Dreamer's parts on toy cases: hybrid actor log-prob/entropy, REINFORCE direction, world-model overfit,
the truncated-normal raw actor, the one batch definition shared by the trainer and the benchmark."""

import json

import numpy as np
import pytest
import torch
from torch.distributions import Categorical, Normal

import raps
from raps.agents.config import Derived
from raps.agents.dreamer import trainer
from raps.agents.dreamer.actors import ContinuousActor, HybridActor, TruncatedNormal
from raps.agents.dreamer.agent import Dreamer, DreamerConfig, primitive_batch
from raps.agents.dreamer.trainer import EpisodeReplay, run_episode
from raps.bench import dreamer_throughput


def toy_actor():
    torch.manual_seed(0)
    # 3 primitives with 1, 2 and 1 args: flat layout [3 scores | a0 | a1 a1 | a2]
    return HybridActor(
        feat_dim=4, num_primitives=3, arg_slices=[slice(3, 4), slice(4, 6), slice(6, 7)], hidden=8, layers=1
    )


def test_hybrid_log_prob_and_entropy_match_the_distributions():
    actor = toy_actor()
    feat = torch.randn(64, 4)
    action, logp, entropy = actor.sample(feat)
    cat, normal = actor.dists(feat)
    idx = action[:, :3].argmax(-1)
    args = action[:, 3:]
    mask = actor.arg_mask[idx]
    raw = torch.atanh(args.clamp(-0.999999, 0.999999))
    expected = cat.log_prob(idx) + ((normal.log_prob(raw) - torch.log(1 - args**2 + 1e-6)) * mask).sum(-1)
    torch.testing.assert_close(logp, expected, atol=2e-3, rtol=1e-3)
    torch.testing.assert_close(entropy, cat.entropy() + (normal.entropy() * mask).sum(-1))
    # Scores are a +-1 one-hot, args inside (-1, 1); only the chosen primitive's args count.
    scores = action[:, :3].detach()
    assert torch.allclose(scores.abs(), torch.ones_like(scores), atol=1e-5)
    assert mask.sum(-1).tolist() == [[1, 2, 1][i] for i in idx.tolist()]


def test_reinforce_gradient_moves_toward_the_rewarded_primitive():
    actor = toy_actor()
    opt = torch.optim.Adam(actor.parameters(), lr=1e-2)
    feat = torch.zeros(256, 4)
    for _ in range(60):
        action, logp, _ = actor.sample(feat)
        reward = (action[:, :3].argmax(-1) == 2).float()
        loss = -(logp * (reward - reward.mean())).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    probs = Categorical(logits=actor.net(feat[:1])[:, :3]).probs[0]
    assert probs[2] > 0.8


def test_straight_through_one_hot_passes_gradients():
    actor = toy_actor()
    action, _, _ = actor.sample(torch.randn(8, 4))
    action[:, :3].sum().backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in actor.parameters())


def test_args_are_tanh_normal():
    actor = toy_actor()
    _, normal = actor.dists(torch.zeros(1, 4))
    assert isinstance(normal, Normal) and torch.all(normal.scale >= actor.min_std)


@pytest.mark.parametrize("obs", ["state", "pixels"])
def test_world_model_overfits_one_batch(obs):
    torch.manual_seed(0)
    env = raps.make("metaworld-drawer-close", obs=obs)
    u = env.unwrapped
    cfg = DreamerConfig(model_hidden=64, deter=32, stoch=8, rssm_hidden=32)
    obs_dim = None if obs == "pixels" else env.observation_space.shape[0]
    agent = Dreamer(cfg, obs, obs_dim, 25, (u.codec.num_primitives, u.codec.arg_slices), 0.8, 5, "cpu", 0)
    replay = EpisodeReplay(0)
    rng = np.random.default_rng(0)
    for _ in range(2):
        replay.add(run_episode(env, None, rng, explore=True)[0])
    batch = {k: torch.as_tensor(v) for k, v in replay.sample(4, 6).items()}
    losses = [agent.train_world_model(batch)[0]["model/loss"] for _ in range(120 if obs == "state" else 20)]
    assert losses[-1] < 0.6 * losses[0], losses


def test_decoder_first_layer_matmul_equals_the_transposed_conv():
    from raps.agents.dreamer.networks import ConvDecoder

    torch.manual_seed(0)
    dec = ConvDecoder(20, depth=4)
    feat = torch.randn(3, 2, 20)
    fast = dec(feat)
    dec.first_as_matmul = False
    slow = dec(feat)
    assert fast.shape == slow.shape == (3, 2, 64, 64, 3)
    torch.testing.assert_close(fast, slow)


# ---- the batch: one definition for the trainer and the throughput benchmark ---------------------------


def test_primitive_batch_is_2500_over_h_whole_episodes():
    assert primitive_batch(5) == (500, 6)
    assert primitive_batch(15) == (166, 16)
    assert primitive_batch(np.int64(5)) == (500, 6)
    for bad in (0, -5, 2.5, True, "5"):
        with pytest.raises(ValueError, match="horizon must be a positive integer"):
            primitive_batch(bad)


def test_config_batch_shape_defaults_and_overrides():
    cfg = DreamerConfig()
    assert cfg.batch_shape(hybrid=True, horizon=5) == (500, 6)
    assert cfg.batch_shape(hybrid=True, horizon=15) == (166, 16)
    assert cfg.batch_shape(hybrid=False, horizon=500) == (50, 50)
    assert DreamerConfig(batch_size=8).batch_shape(True, 5) == (8, 6)
    assert DreamerConfig(batch_length=3).batch_shape(False, 500) == (50, 3)


def _derived(horizon: int) -> Derived:
    return Derived(horizon=horizon, gamma=0.8, image_size=64, n_envs=1, quantum=1, device="cpu")


def test_trainer_and_benchmark_use_the_config_batch(monkeypatch):
    cfg = DreamerConfig()
    assert trainer.batch_shape(cfg, _derived(5), hybrid=True) == (500, 6)
    cases = {hybrid: (b, t) for _, hybrid, b, t in dreamer_throughput.batch_cases(cfg)}
    assert cases == {True: (500, 6), False: (50, 50)}
    assert [label for label, *_ in dreamer_throughput.batch_cases(cfg)] == [
        "primitives (500 x 6)",
        "raw (50 x 50)",
    ]
    # Both read DreamerConfig.batch_shape: changing it changes both.
    monkeypatch.setattr(DreamerConfig, "batch_shape", lambda self, hybrid, horizon: (7, horizon + 2))
    assert trainer.batch_shape(cfg, _derived(5), hybrid=True) == (7, 7)
    cases = {hybrid: (b, t) for _, hybrid, b, t in dreamer_throughput.batch_cases(cfg)}
    assert cases == {True: (7, 7), False: (7, 502)}


def test_throughput_benchmark_runs_end_to_end_on_a_tiny_agent():
    cfg = DreamerConfig(model_hidden=16, deter=8, stoch=4, rssm_hidden=8, batch_size=2, batch_length=None)
    results = dreamer_throughput.run(obs="state", repeats=1, write=False, cfg=cfg)
    assert set(results) == {"primitives (2 x 6)", "raw (2 x 50)"}
    for r in results.values():
        assert r["sequences_per_s"] > 0 and np.isfinite(r["behaviour_s"])


# ---- the truncated-normal raw actor ----------------------------------------------------------------

# means in (-1, 1) as tanh gives them, near the bounds too; stds from min_std 0.1 to the top 2.1
LOCS = torch.tensor([0.0, 0.5, -0.9, 0.999, -0.99999, 0.3])
SCALES = torch.tensor([1.1, 0.1, 0.3, 0.1, 0.1, 2.1])


def test_truncated_normal_samples_stay_inside_the_clipped_bounds():
    dist = TruncatedNormal(LOCS, SCALES)
    x = dist.rsample((20000,), generator=torch.Generator().manual_seed(0))
    assert x.shape == (20000, 6) and x.dtype == torch.float32
    assert x.min() >= -1 + 1e-6 and x.max() <= 1 - 1e-6
    assert x.min() < -0.99 and x.max() > 0.99  # the bounds are reached, clipped just inside
    assert torch.isfinite(dist.log_prob(x)).all()
    # a mean at the bound with the smallest std piles samples onto it: clipped, not +-1 or nan
    edge = TruncatedNormal(torch.ones(1000), torch.full((1000,), 0.1)).rsample()
    assert torch.isfinite(edge).all() and edge.max() <= 1 - 1e-6


def test_truncated_normal_log_prob_and_entropy_match_scipy():
    stats = pytest.importorskip("scipy.stats")
    loc, scale = LOCS.double().numpy(), SCALES.double().numpy()
    ref = stats.truncnorm((-1 - loc) / scale, (1 - loc) / scale, loc=loc, scale=scale)
    dist = TruncatedNormal(LOCS, SCALES)
    x = torch.tensor([0.2, 0.55, -0.95, 0.9, -0.99, 0.99])
    np.testing.assert_allclose(dist.log_prob(x).numpy(), ref.logpdf(x.double().numpy()), atol=1e-5)
    np.testing.assert_allclose(dist.entropy().numpy(), ref.entropy(), atol=1e-5)
    assert dist.log_prob(torch.tensor([1.5, 0, 0, 0, 0, -1.01]))[[0, 5]].tolist() == [-np.inf, -np.inf]
    # the samples follow the distribution: mean and std within sampling error
    x = dist.rsample((50000,), generator=torch.Generator().manual_seed(1)).double()
    np.testing.assert_allclose(x.mean(0).numpy(), ref.mean(), atol=5 * ref.std().max() / np.sqrt(50000))
    np.testing.assert_allclose(x.std(0).numpy(), ref.std(), rtol=0.02)


def test_truncated_normal_bounds_far_in_a_tail_stay_finite():
    # loc 20-40 std devs from both bounds, either side: a naive erf-based CDF gives 0 there
    dist = TruncatedNormal(torch.tensor([3.0, -3.0]), torch.tensor([0.1, 0.1]))
    x = dist.rsample((100,), generator=torch.Generator().manual_seed(0))
    assert torch.isfinite(x).all() and (x[:, 0] > 0.9).all() and (x[:, 1] < -0.9).all()
    assert torch.isfinite(dist.log_prob(x)).all() and torch.isfinite(dist.entropy()).all()
    torch.testing.assert_close(dist.entropy()[0], dist.entropy()[1])


def test_truncated_normal_rsample_gradient_is_the_reparameterization():
    loc = LOCS.clone().requires_grad_()
    scale = SCALES.clone().requires_grad_()
    TruncatedNormal(loc, scale).rsample((64,), generator=torch.Generator().manual_seed(0)).sum().backward()
    for grad in (loc.grad, scale.grad):
        assert torch.isfinite(grad).all() and (grad != 0).all()

    # exact: the sample as a function of (loc, scale) at fixed uniforms, against finite differences
    def sample(loc, scale):
        gen = torch.Generator().manual_seed(2)
        return TruncatedNormal(loc, scale, clip=0.0).rsample((3,), generator=gen)

    params = (LOCS[:4].double().requires_grad_(), SCALES[:4].double().requires_grad_())
    assert torch.autograd.gradcheck(sample, params)
    assert torch.autograd.gradcheck(lambda m, s: TruncatedNormal(m, s).entropy(), params)


def test_truncated_normal_is_deterministic_under_a_seeded_generator():
    dist = TruncatedNormal(LOCS, SCALES)

    def draw(seed):
        return dist.rsample((5,), generator=torch.Generator().manual_seed(seed))

    assert torch.equal(draw(3), draw(3)) and not torch.equal(draw(3), draw(4))


def test_raw_actor_distribution_choice():
    assert DreamerConfig().raw_actor_dist == "trunc_normal"
    with pytest.raises(
        ValueError, match="raw_actor_dist='gaussian' is not allowed.*trunc_normal.*tanh_normal"
    ):
        DreamerConfig(raw_actor_dist="gaussian")
    with pytest.raises(ValueError, match="not allowed"):
        ContinuousActor(4, 2, hidden=8, layers=1, dist="beta")
    torch.manual_seed(0)
    feat = torch.randn(32, 4)
    for name in ("trunc_normal", "tanh_normal"):
        actor = ContinuousActor(4, 2, hidden=8, layers=1, dist=name)
        gen = torch.Generator().manual_seed(0)
        action, logp, entropy = actor.sample(feat, generator=gen)
        again, _, _ = actor.sample(feat, generator=torch.Generator().manual_seed(0))
        assert torch.equal(action, again) and action.abs().max() < 1
        assert torch.isfinite(logp).all() and entropy.shape == (32,)
        mean = actor.net(feat).chunk(2, -1)[0]
        torch.testing.assert_close(actor.mode(feat), torch.tanh(mean))
        (action.sum() + entropy.sum()).backward()
        assert all(torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0 for p in actor.parameters())
    assert isinstance(ContinuousActor(4, 2, hidden=8, layers=1).dist(feat), TruncatedNormal)


@pytest.mark.parametrize("dist", ["trunc_normal", "tanh_normal"])
def test_tiny_raw_action_train_step(dist):
    torch.manual_seed(0)
    cfg = DreamerConfig(model_hidden=16, deter=8, stoch=4, rssm_hidden=8, imag_horizon=3, raw_actor_dist=dist)
    agent = Dreamer(cfg, "state", 6, 3, None, 0.99, 10, "cpu", 0)
    assert agent.actor.dist_name == dist
    gen = torch.Generator().manual_seed(0)
    batch = {
        "obs": torch.randn(3, 5, 6, generator=gen),
        "action": torch.rand(3, 5, 3, generator=gen) * 2 - 1,
        "reward": torch.rand(3, 5, generator=gen),
        "discount": torch.ones(3, 5),
    }
    before = [p.detach().clone() for p in agent.actor.parameters()]
    metrics = agent.train_step(batch)
    assert all(np.isfinite(v) for v in metrics.values()), metrics
    assert any(not torch.equal(b, p) for b, p in zip(before, agent.actor.parameters()))
    action, _, _ = agent.act(np.zeros((2, 6), np.float32), None, None, explore=True)
    assert action.shape == (2, 3) and np.abs(action).max() <= 1


@pytest.mark.train_smoke
def test_raw_action_resume_equals_uninterrupted(tmp_path):
    """The truncated-normal actor draws from torch's default generator, which checkpoints restore."""
    from tiny_run import rows, tiny, without_wall_clock

    from raps.train import train

    full = train(tiny(tmp_path / "full", "dreamer", "raw", total=40))
    train(tiny(tmp_path / "part", "dreamer", "raw", total=20))
    part = train(tiny(tmp_path / "part", "dreamer", "raw", total=40, resume=True))
    saved = json.loads((full / "config.json").read_text())["config"]["dreamer"]
    assert saved["raw_actor_dist"] == "trunc_normal"
    assert (
        without_wall_clock(rows(full)) == without_wall_clock(rows(part))
        and int(rows(full)[-1]["updates"]) > 0
    )
    a = torch.load(full / "checkpoints" / "step_40" / "agent.pt", weights_only=False)["params"]
    b = torch.load(part / "checkpoints" / "step_40" / "agent.pt", weights_only=False)["params"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_collection_envs_default_to_the_papers_per_suite():
    from raps.agents.dreamer.agent import DreamerConfig

    assert DreamerConfig().envs_for("kitchen-microwave") == 5
    assert DreamerConfig().envs_for("kitchen-multitask-1") == 5
    assert DreamerConfig().envs_for("metaworld-drawer-close") == 10
    assert DreamerConfig(n_envs=3).envs_for("kitchen-microwave") == 3
    with pytest.raises(ValueError, match="dreamer.n_envs"):
        DreamerConfig(n_envs=0).envs_for("metaworld-drawer-close")


@pytest.mark.slow  # two Dreamer runs (~20 s); make test-slow
def test_how_often_a_run_evaluates_does_not_change_what_it_learns(tmp_path):
    import dataclasses

    import torch
    from tiny_run import tiny

    from raps.train import train

    often = train(tiny(tmp_path / "often", "dreamer", "primitives", total=60))  # an evaluation every 20
    rarely = train(
        dataclasses.replace(tiny(tmp_path / "rarely", "dreamer", "primitives", total=60), eval_every=60)
    )
    a = torch.load(often / "checkpoints" / "step_60" / "agent.pt", weights_only=False)["params"]
    b = torch.load(rarely / "checkpoints" / "step_60" / "agent.pt", weights_only=False)["params"]
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
