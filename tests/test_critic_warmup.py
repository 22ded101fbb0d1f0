"""The critic warm-up of SAC (`sac.critic_warmup`): at the first update it fits the critic alone, once,
towards the soft Bellman target of the actor as it is; the actor and the temperature do not move."""

import dataclasses

import numpy as np
import pytest
import torch
from test_self_imitation import _model
from tiny_run import tiny

from raps.train import train


def _params(module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def _fill_buffer(model, venv, n=64):
    """n transitions of random actions, rewarded 1 when the first action entry is positive (a critic can
    learn that; at its random start it does not know it)."""
    rng = np.random.default_rng(0)
    obs = venv.reset()
    for _ in range(n):
        action = rng.uniform(-1, 1, (1, *model.action_space.shape)).astype(np.float32)
        next_obs, _, done, infos = venv.step(action)
        reward = np.array([float(action[0, 0] > 0)], dtype=np.float32)
        model.replay_buffer.add(obs, next_obs, action, reward, done, infos)
        obs = next_obs
    return rng


def _reward_gap(model) -> float:
    """Mean Q of the buffer's rewarded transitions minus that of the others: what a critic that has
    learned the reward ranks (~1: the next states' values are alike), ~0 at its random start."""
    n = model.replay_buffer.size()
    obs, actions = (
        torch.as_tensor(a[:n, 0]) for a in (model.replay_buffer.observations, model.replay_buffer.actions)
    )
    rewarded = torch.as_tensor(model.replay_buffer.rewards[:n, 0] > 0)
    with torch.no_grad():
        q = torch.cat(model.critic(obs, actions), dim=1).mean(1)
    return float(q[rewarded].mean() - q[~rewarded].mean())


def test_the_warmup_fits_only_the_critic_and_runs_once(tmp_path):
    model, venv, _ = _model(tmp_path, critic_warmup=500)
    _fill_buffer(model, venv)
    actor, temperature = _params(model.actor), model.log_ent_coef.detach().clone()
    target_before = _params(model.critic_target)
    before = _reward_gap(model)
    model.train(gradient_steps=0, batch_size=16)  # the warm-up, then no SAC update
    assert model.critic_warmup_done
    assert all(torch.equal(a, b) for a, b in zip(actor, _params(model.actor)))
    assert torch.equal(temperature, model.log_ent_coef.detach())
    assert abs(before) < 0.2 and _reward_gap(model) > 0.5, (before, _reward_gap(model))
    assert not all(torch.equal(a, b) for a, b in zip(target_before, _params(model.critic_target)))
    assert np.isfinite(model.logger.name_to_value["train/critic_warmup_loss"])
    critic = _params(model.critic)
    model.train(gradient_steps=0, batch_size=16)  # done: a second call fits nothing
    assert all(torch.equal(a, b) for a, b in zip(critic, _params(model.critic)))
    venv.close()


def test_the_done_flag_is_saved_so_a_resumed_model_does_not_fit_again(tmp_path):
    from raps.agents.sb3.sac import PrimitiveSAC

    model, venv, _ = _model(tmp_path, critic_warmup=5)
    _fill_buffer(model, venv, n=20)
    model.train(gradient_steps=1, batch_size=8)
    model.save(tmp_path / "model.zip")
    loaded = PrimitiveSAC.load(tmp_path / "model.zip", env=venv)
    assert loaded.critic_warmup == 5 and loaded.critic_warmup_done
    fresh, _, _ = _model(tmp_path / "fresh", critic_warmup=5)
    assert not fresh.critic_warmup_done
    venv.close()


def test_a_training_run_with_the_warmup_resumes_exactly(tmp_path):
    from tiny_run import rows, without_wall_clock

    base = tiny(tmp_path / "a", "sac", "primitives", total=40)
    cfg = dataclasses.replace(base, sac=dataclasses.replace(base.sac, critic_warmup=30))
    train(cfg)
    whole = without_wall_clock(rows(cfg.run_dir))
    half = dataclasses.replace(cfg, run_dir=tmp_path / "b", total_steps=20)
    train(half)
    train(dataclasses.replace(half, total_steps=40, resume=True))
    assert without_wall_clock(rows(tmp_path / "b")) == whole


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"sac.critic_warmup": -1}, "sac.critic_warmup must be a non-negative integer"),
        ({"algo": "ppo", "sac.critic_warmup": 10}, "sac.critic_warmup fits SAC's critic"),
    ],
)
def test_bad_warmups_are_refused_before_anything_runs(tmp_path, changes, match):
    cfg = tiny(tmp_path / "r", "sac", "primitives")
    sac = {k.split(".", 1)[1]: v for k, v in changes.items() if k.startswith("sac.")}
    top = {k: v for k, v in changes.items() if not k.startswith("sac.")}
    cfg = dataclasses.replace(cfg, sac=dataclasses.replace(cfg.sac, **sac), **top)
    with pytest.raises(ValueError, match=match):
        train(cfg)
    assert not (tmp_path / "r").exists()
