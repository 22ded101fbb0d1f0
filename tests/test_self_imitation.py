"""Self-imitation for SAC: which transitions are kept, what the imitation step does, exact resume."""

import dataclasses

import numpy as np
import pytest
import torch
from tiny_run import rows, tiny, without_wall_clock

from raps.agents.sb3.success_store import SuccessStore
from raps.train import train


def _step(store, obs, dones, successes):
    actions = obs * 10.0
    infos = [{"success": s} for s in successes]
    store.record(obs, actions, np.array(dones), infos, lambda a: a > 0)


def test_store_keeps_successful_episodes_up_to_their_first_success():
    store = SuccessStore(capacity=4)
    # Env 0 succeeds at its second step and goes on; env 1 never succeeds.
    _step(store, np.array([[1.0], [-1.0]]), [False, False], [False, False])
    _step(store, np.array([[2.0], [-2.0]]), [False, False], [True, False])
    assert len(store) == 0  # nothing is kept before the episode ends
    _step(store, np.array([[3.0], [-3.0]]), [True, True], [True, False])
    assert len(store) == 2 and store.episodes == 1
    np.testing.assert_array_equal(store.obs[:2, 0], [1.0, 2.0])
    np.testing.assert_array_equal(store.actions[:2, 0], [10.0, 20.0])
    np.testing.assert_array_equal(store.masks[:2, 0], [1.0, 1.0])
    # A success on an episode's last step counts; the oldest transitions make room (first in, first out).
    _step(store, np.array([[4.0], [5.0]]), [False, False], [False, False])
    _step(store, np.array([[6.0], [7.0]]), [True, True], [False, True])
    assert len(store) == 4 and store.episodes == 2
    assert sorted(store.obs[:, 0]) == [1.0, 2.0, 5.0, 7.0]
    _step(store, np.array([[8.0], [9.0]]), [True, True], [True, False])
    assert len(store) == 4 and sorted(store.obs[:, 0]) == [2.0, 5.0, 7.0, 8.0]
    obs, actions, masks = store.sample(16)
    assert obs.shape == (16, 1) and set(obs[:, 0]) <= {2.0, 5.0, 7.0, 8.0}
    np.testing.assert_array_equal(actions, obs * 10.0)


def test_store_refuses_dict_observations_and_bad_capacity():
    with pytest.raises(ValueError, match="positive integer"):
        SuccessStore(capacity=0)
    with pytest.raises(ValueError, match="flat state observations"):
        SuccessStore(capacity=2).record(
            {"observation": np.zeros((1, 2))}, np.zeros((1, 2)), [False], [{}], None
        )


def _model(tmp_path, **sac):
    """A tiny SAC over primitives as the trainer sets it up, without training."""
    from stable_baselines3.common.logger import Logger

    from raps.agents.sb3.models import make_sac
    from raps.agents.sb3.trainer import action_layout, make_vec_env
    from raps.train import derive

    cfg = tiny(tmp_path / "m", "sac", "primitives")
    cfg = dataclasses.replace(cfg, sac=dataclasses.replace(cfg.sac, **sac))
    derived = derive(cfg)
    venv = make_vec_env(cfg, derived, 1, cfg.seed, training=True)
    model = make_sac(cfg.sac, venv, "state", derived.gamma, cfg.seed, "cpu", **action_layout(venv))
    model.set_logger(Logger(folder=None, output_formats=[]))  # no stray folder in the temp dir
    return model, venv, venv.envs[0].unwrapped.codec


def test_relevant_dims_are_the_scores_and_the_chosen_primitives_args(tmp_path):
    model, venv, codec = _model(tmp_path)
    action = codec.encode("move_delta_ee_pose", 0.05, 0.0, -0.05)
    mask = model.relevant_dims(action)
    chosen = codec.arg_slices[codec.index("move_delta_ee_pose")]
    expected = np.zeros(codec.size, dtype=bool)
    expected[: codec.num_primitives] = True
    expected[chosen] = True
    np.testing.assert_array_equal(mask, expected)
    venv.close()


def _fill(model, venv, codec, n=8):
    obs = venv.reset()
    target = codec.encode("move_delta_ee_pose", 0.05, -0.04, 0.03)
    for _ in range(n):
        model.successes.record(obs, target[None], np.array([True]), [{"success": True}], model.relevant_dims)
    return obs, target


def _error(model, obs, target, mask):
    with torch.no_grad():
        mean, _, _ = model.actor.get_action_dist_params(torch.as_tensor(obs))
        return float((((torch.tanh(mean)[0].numpy() - target) ** 2) * mask).sum())


def test_imitation_loss_moves_the_actor_to_the_stored_action(tmp_path):
    model, venv, codec = _model(tmp_path, self_imitation=1.0, self_imitation_filter=False)
    obs, target = _fill(model, venv, codec)
    mask = model.relevant_dims(target)
    before = _error(model, obs, target, mask)
    opt = torch.optim.Adam(model.actor.parameters(), lr=1e-3)
    for _ in range(300):
        opt.zero_grad()
        model.imitation_loss(batch_size=8).backward()
        opt.step()
    after = _error(model, obs, target, mask)
    assert after < 0.05 * before
    # The actor now picks the stored primitive with (close to) the stored arguments.
    with torch.no_grad():
        action = model.policy.predict(obs, deterministic=True)[0][0]
    name, args = codec.decode(action)
    assert name == "move_delta_ee_pose"
    np.testing.assert_allclose(args, [0.05, -0.04, 0.03], atol=0.02)
    venv.close()


def _grads_after_hook(model):
    """Actor gradients as SAC's actor loss leaves them (fixed values here), then after the hook."""
    params = list(model.actor.parameters())
    for i, p in enumerate(params):
        p.grad = torch.full_like(p, 0.01 * (i + 1))
    before = [p.grad.clone() for p in params]
    model._add_imitation_gradient(model.actor.optimizer, (), {})
    return before, [p.grad for p in params]


def test_imitation_joins_sacs_actor_step(tmp_path):
    model, venv, codec = _model(tmp_path, self_imitation=1.0)
    obs, target = _fill(model, venv, codec)
    before, after = _grads_after_hook(model)
    # The hook adds the imitation gradient to the one already there...
    assert not all(torch.equal(a, b) for a, b in zip(before, after))
    # ...and is the optimizer's own: one actor step applies SAC's gradient plus the imitation term.
    assert model.actor.optimizer._optimizer_step_pre_hooks
    # Without successes, or with W = 0, SAC's gradient is left alone.
    model.self_imitation = 0.0
    before, after = _grads_after_hook(model)
    assert all(torch.equal(a, b) for a, b in zip(before, after))
    venv.close()


def test_q_filter_skips_actions_the_critic_does_not_prefer(tmp_path):
    model, venv, codec = _model(tmp_path, self_imitation=1.0, self_imitation_filter=True)
    obs, target = _fill(model, venv, codec)
    # A critic that values every action alike: no stored action beats the actor's own, nothing is added.
    model.critic = lambda o, a: (torch.ones(len(o), 1), torch.ones(len(o), 1))
    before, after = _grads_after_hook(model)
    assert all(torch.equal(a, b) for a, b in zip(before, after))
    # One that prefers the stored action: its gradient is added.
    model.critic = lambda o, a: (-((a - torch.as_tensor(target)) ** 2).sum(-1, keepdim=True),) * 2
    before, after = _grads_after_hook(model)
    assert not all(torch.equal(a, b) for a, b in zip(before, after))
    venv.close()


def _cfg(path, total, **kw):
    # Seed 1: random primitives close the drawer in training episodes before and after step 40.
    base = tiny(path, "sac", "primitives", total=total, **kw)
    return dataclasses.replace(base, seed=1, sac=dataclasses.replace(base.sac, self_imitation=1.0))


@pytest.mark.train_smoke
def test_self_imitation_trains_and_resumes_exactly(tmp_path):
    from raps.agents.sb3.sac import PrimitiveSAC

    full = train(_cfg(tmp_path / "full", 80))
    train(_cfg(tmp_path / "part", 40))
    part = train(_cfg(tmp_path / "part", 80, resume=True))
    assert without_wall_clock(rows(full)) == without_wall_clock(rows(part))
    a = PrimitiveSAC.load(full / "checkpoints" / "step_80" / "model.zip", device="cpu")
    b = PrimitiveSAC.load(part / "checkpoints" / "step_80" / "model.zip", device="cpu")
    # The store holds the successful training episodes, and was saved and restored with the model
    # (it already held some at the checkpoint the resumed run started from).
    half = PrimitiveSAC.load(part / "checkpoints" / "step_40" / "model.zip", device="cpu")
    assert 0 < len(half.successes) < len(a.successes) == len(b.successes)
    np.testing.assert_array_equal(a.successes.obs, b.successes.obs)
    assert a.successes.rng.bit_generator.state == b.successes.rng.bit_generator.state
    for (ka, va), (kb, vb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items()):
        assert ka == kb and torch.equal(va, vb), ka
    # Imitation changes what is learned: the same run without it ends with another actor.
    plain = train(dataclasses.replace(tiny(tmp_path / "plain", "sac", "primitives", total=80), seed=1))
    c = PrimitiveSAC.load(plain / "checkpoints" / "step_80" / "model.zip", device="cpu")
    assert not torch.equal(a.actor.mu.weight, c.actor.mu.weight)


@pytest.mark.train_smoke
def test_demonstrations_enter_the_success_store(tmp_path):
    from raps.agents.sb3.sac import PrimitiveSAC

    cfg = _cfg(tmp_path / "d", 20)
    run = train(dataclasses.replace(cfg, sac=dataclasses.replace(cfg.sac, demos=2)))
    model = PrimitiveSAC.load(run / "checkpoints" / "step_20" / "model.zip", device="cpu")
    # The two scripted solutions close the drawer in 3 of the episode's 5 steps: each is kept on its own.
    assert model.successes.episodes >= 2
    np.testing.assert_array_equal(model.successes.obs[0], model.successes.obs[3])  # both start at reset


@pytest.mark.parametrize(
    "change,match",
    [
        ({"self_imitation": -1.0}, "finite weight >= 0"),
        ({"self_imitation": float("inf")}, "finite weight >= 0"),
        ({"self_imitation_filter": "yes"}, "True or False"),
        ({"self_imitation_capacity": 0}, "positive integer"),
        ({"self_imitation": 1.0, "her": True}, "do not combine"),
    ],
)
def test_bad_self_imitation_configs(tmp_path, change, match):
    base = tiny(tmp_path / "bad", "sac", "primitives", task="metaworld-sweep-into")
    with pytest.raises(ValueError, match=match):
        train(dataclasses.replace(base, sac=dataclasses.replace(base.sac, **change)))
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("algo,obs", [("ppo", "state"), ("dreamer", "state"), ("sac", "pixels")])
def test_self_imitation_is_sac_from_state(tmp_path, algo, obs):
    base = tiny(tmp_path / "bad", algo, "primitives", obs=obs)
    with pytest.raises(ValueError, match="sac.self_imitation"):
        train(dataclasses.replace(base, sac=dataclasses.replace(base.sac, self_imitation=1.0)))
    assert not (tmp_path / "bad").exists()


@pytest.mark.train_smoke
def test_resume_refuses_a_store_that_did_not_load(tmp_path):
    import json

    run = train(_cfg(tmp_path / "r", 40))
    counters = run / "checkpoints" / "step_40" / "counters.json"
    saved = json.loads(counters.read_text())
    assert saved["self_imitation_store"] > 0
    counters.write_text(json.dumps({**saved, "self_imitation_store": saved["self_imitation_store"] + 1}))
    with pytest.raises(RuntimeError, match="did not load completely"):
        train(_cfg(tmp_path / "r", 80, resume=True))
