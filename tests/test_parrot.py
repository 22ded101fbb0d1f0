"""PARROT (raps.priors.parrot): the conditional RealNVP flow's exact inverse and log-determinant, its
held-out likelihood against a diagonal Gaussian on real data, what it learns from (successful
episodes, idle rows dropped), and its z = 0 behaviour in the env (control="parrot")."""

from __future__ import annotations

import json

import numpy as np
import prior_fixtures
import pytest
import torch
from prior_fixtures import TASK, data_path_kept

from raps.priors import load_prior
from raps.priors.data import idle_rows, load_dataset, pairs
from raps.priors.parrot import ConditionalRealNVP, Config, gaussian_log_prob

# One worker runs every prior test: the session fixtures (prior_fixtures.py) are made once, not per worker.
pytestmark = pytest.mark.xdist_group("priors")

#: The session fixtures (shared with tests/test_priors.py).
slide_data, parrot_dir = prior_fixtures.slide_data, prior_fixtures.parrot_dir


def random_flow(state_dim=5, action_dim=3, seed=0) -> ConditionalRealNVP:
    """A small float64 flow with every weight random (the couplings start as the identity)."""
    torch.manual_seed(seed)
    flow = ConditionalRealNVP(
        state_dim, action_dim, Config(couplings=4, hidden=16, state_features=8)
    ).double()
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in flow.parameters():
            p.copy_(0.5 * torch.randn(p.shape, generator=g, dtype=p.dtype))
    return flow


@pytest.mark.parametrize("action_dim", [1, 3, 4])
def test_the_flow_inverts_to_1e_5(action_dim):
    flow = random_flow(action_dim=action_dim)
    g = torch.Generator().manual_seed(1)
    z = torch.randn((64, action_dim), generator=g, dtype=torch.float64)
    s = torch.randn((64, 5), generator=g, dtype=torch.float64)
    a, log_det = flow(z, s)
    back, log_det_inverse = flow.inverse(a, s)
    assert torch.max(torch.abs(back - z)) < 1e-5
    assert torch.max(torch.abs(log_det + log_det_inverse)) < 1e-5
    assert torch.max(torch.abs(a - z)) > 0.1  # not the identity: the test checks something


def test_the_log_det_matches_a_numerical_jacobian():
    flow = random_flow(action_dim=4)
    g = torch.Generator().manual_seed(2)
    for _ in range(3):
        z = torch.randn((1, 4), generator=g, dtype=torch.float64)
        s = torch.randn((1, 5), generator=g, dtype=torch.float64)
        jacobian = torch.autograd.functional.jacobian(lambda x, s=s: flow(x.reshape(1, 4), s)[0][0], z[0])
        _, log_det = flow(z, s)
        assert abs(float(torch.linalg.slogdet(jacobian)[1]) - float(log_det[0])) < 1e-5
        a = flow(z, s)[0]
        inverse_jacobian = torch.autograd.functional.jacobian(
            lambda y, s=s: flow.inverse(y.reshape(1, 4), s)[0][0], a[0]
        )
        assert abs(float(torch.linalg.slogdet(inverse_jacobian)[1]) - float(flow.inverse(a, s)[1][0])) < 1e-5


def test_log_prob_is_the_change_of_variables():
    flow = random_flow(action_dim=3)
    g = torch.Generator().manual_seed(3)
    z = torch.randn((8, 3), generator=g, dtype=torch.float64)
    s = torch.randn((8, 5), generator=g, dtype=torch.float64)
    a, log_det = flow(z, s)
    base = torch.distributions.Normal(0.0, 1.0).log_prob(z).sum(-1)
    assert torch.allclose(flow.log_prob(a, s), base - log_det, atol=1e-9)


def test_idle_rows_are_waits_with_the_gripper_held():
    actions = np.array(
        [[0.0, 0, 0, -1], [0.5, 0, 0, -1], [0.01, 0, 0, -1], [0.0, 0, 0, 1], [0.0, 0, 0, 1], [0, 0.3, 0, 1]]
    )
    assert idle_rows(actions, 0.02).tolist() == [False, False, True, False, True, False]


def test_it_learns_from_the_successful_episodes_and_records_the_rule(slide_data, parrot_dir):
    record = json.loads((parrot_dir / "prior.json").read_text())
    with data_path_kept():
        ds = load_dataset(slide_data[1], slide_data[0])
    successful = {e.index for e in ds.episodes if e.successful}
    used = set(record["episodes_used"]["train"]) | set(record["episodes_used"]["held_out"])
    assert used == successful and record["episodes_used"]["successful"] == len(successful)
    assert not set(record["episodes_used"]["train"]) & set(record["episodes_used"]["held_out"])
    assert "sparse reward is ever > 0" in record["success_rule"]
    assert record["method"] == "parrot" and record["steps_per_decision"] == 1
    assert record["latent_dim"] == record["action_dim"] == 7 and record["latent_bound"] == 2.0
    assert record["dataset"]["metadata"]["suite"] == "kitchen" and record["steps_done"] == 1000


def test_held_out_log_likelihood_beats_a_diagonal_gaussian(slide_data, parrot_dir):
    """Recomputed here from the data: the flow's mean log-likelihood of the held-out episodes' actions
    (dequantised like the training data, with this test's own noise) against a diagonal Gaussian
    fitted to the training episodes' actions."""
    record = json.loads((parrot_dir / "prior.json").read_text())
    assert record["held_out"]["log_likelihood"] > record["held_out"]["gaussian_log_likelihood"]
    with data_path_kept():
        ds = load_dataset(slide_data[1], slide_data[0])
    by_index = {e.index: e for e in ds.episodes}
    threshold, noise = record["config"]["idle_threshold"], record["config"]["action_noise"]
    _, train_actions = pairs([by_index[i] for i in record["episodes_used"]["train"]], threshold)
    states, actions = pairs([by_index[i] for i in record["episodes_used"]["held_out"]], threshold)
    actions = actions + noise * np.random.default_rng(5).standard_normal(actions.shape).astype(np.float32)
    prior = load_prior(parrot_dir)
    with torch.no_grad():
        flow = float(prior.model.log_prob(torch.as_tensor(actions), torch.as_tensor(states)).mean())
    mean, var = train_actions.mean(0), train_actions.var(0) + noise**2
    gaussian = float(gaussian_log_prob(actions, mean, var).mean())
    assert flow > gaussian, (flow, gaussian)


def test_the_z_0_prior_opens_the_slide_cabinet_sometimes(parrot_dir):
    """A learned prior does something: z = 0 (the flow's most likely behaviour) from three seeded hand
    offsets of the data's range opens the cabinet at least once (the fixture's prior: 3/3 here)."""
    import raps

    env = raps.make(TASK, control="parrot", prior=str(parrot_dir), obs="state", terminate_on_success=True)
    wins = 0
    for i in range(3):
        offset = np.random.default_rng([i, 5]).uniform(-0.03, 0.03, 3)
        env.reset(seed=i, options={"start_offset": offset})
        for _ in range(env.unwrapped.horizon):
            *_, terminated, truncated, info = env.step(np.zeros(7, np.float32))
            if terminated or truncated:
                break
        wins += bool(info["success"])
    env.close()
    assert wins >= 1


def test_the_prior_acts_closed_loop_within_the_raw_bounds(parrot_dir):
    prior = load_prior(parrot_dir)
    g = np.random.default_rng(0)
    prior.reset()
    for _ in range(5):
        state = g.normal(size=42).astype(np.float32)
        prior.begin(g.uniform(-2, 2, 7).astype(np.float32), state)
        a = prior.action(state)
        assert a.shape == (7,) and np.all(np.abs(a) <= 1.0) and np.all(np.isfinite(a))
        assert np.array_equal(a, prior.action(state))  # deterministic
    assert prior.prior(torch.zeros(3, 42)) is None
    with pytest.raises(ValueError, match=r"expected \(7,\)"):
        prior.begin(np.zeros(3), np.zeros(42))
