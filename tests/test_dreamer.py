"""Dreamer's parts on toy cases: hybrid actor log-prob/entropy, REINFORCE direction, world-model overfit."""

import numpy as np
import pytest
import torch
from torch.distributions import Categorical, Normal

import raps
from raps.agents.dreamer.agent import Dreamer, DreamerConfig
from raps.agents.dreamer.networks import HybridActor
from raps.agents.dreamer.trainer import EpisodeReplay, run_episode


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
