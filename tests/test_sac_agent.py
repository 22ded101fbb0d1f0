"""SAC's assembly on SB3: RAD/CURL's encoder sharing from pixels and the temperature's own learning rate."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from raps.agents.sb3.config import SACConfig
from raps.agents.sb3.models import make_sac
from raps.agents.sb3.sac import PrimitiveSAC

ACTION_DIM = 25  # Meta-World's flat primitive action


class FrameStackLikeEnv(gym.Env):
    """Random 64x64 frames, 4 stacked (12 channels, channel-last as VecFrameStack gives them)."""

    observation_space = gym.spaces.Box(0, 255, (64, 64, 12), np.uint8)
    action_space = gym.spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._frame(), {}

    def step(self, action):
        return self._frame(), float(self.np_random.random() < 0.3), False, False, {}

    def _frame(self):
        return self.np_random.integers(0, 256, self.observation_space.shape, dtype=np.uint8)


def _pixel_sac(**changes) -> PrimitiveSAC:
    cfg = SACConfig(batch_size=8, buffer_size=64, learning_starts=0, net_arch=(32, 32), **changes)
    model = make_sac(cfg, DummyVecEnv([FrameStackLikeEnv]), "pixels", gamma=0.8, seed=0, device="cpu")
    rng = np.random.default_rng(0)
    shape = model.observation_space.shape  # channels first: SB3 transposed the frames
    for _ in range(16):
        obs, next_obs = (rng.integers(0, 256, (1, *shape), dtype=np.uint8) for _ in range(2))
        action = rng.uniform(-1, 1, (1, ACTION_DIM)).astype(np.float32)
        model.replay_buffer.add(obs, next_obs, action, rng.random(1), np.zeros(1), [{}])
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))  # no stray folder in the temp dir
    return model


def _convs(module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.features_extractor.convs.parameters()]


def _batch(model):
    data = model.replay_buffer.sample(8)
    return data.observations, data.actions


def test_critic_owns_the_encoder_and_the_actor_reuses_its_conv_layers():
    model = _pixel_sac()
    actor, critic, target = model.actor, model.critic, model.critic_target
    assert actor.features_extractor.convs is critic.features_extractor.convs
    assert actor.features_extractor.head is not critic.features_extractor.head  # each its own projection
    convs = {id(p) for p in critic.features_extractor.convs.parameters()}
    critic_opt = {id(p) for g in critic.optimizer.param_groups for p in g["params"]}
    actor_opt = {id(p) for g in actor.optimizer.param_groups for p in g["params"]}
    assert convs <= critic_opt and not convs & actor_opt
    assert {id(p) for p in actor.features_extractor.head.parameters()} <= actor_opt
    # The target critic has an encoder of its own, equal to the critic's at the start.
    assert not convs & {id(p) for p in target.parameters()}
    assert all(torch.equal(a, b) for a, b in zip(_convs(critic), _convs(target)))


def test_actor_loss_puts_no_gradient_into_the_encoder_and_the_critic_loss_does():
    model = _pixel_sac()
    obs, actions = _batch(model)
    convs = list(model.critic.features_extractor.convs.parameters())
    # SAC's actor loss, as SB3 computes it.
    actions_pi, log_prob = model.actor.action_log_prob(obs)
    q_pi = torch.cat(model.critic(obs, actions_pi), dim=1).min(dim=1).values
    (0.1 * log_prob - q_pi).mean().backward()
    assert all(p.grad is None for p in convs)
    assert all(
        p.grad is not None and p.grad.abs().sum() > 0
        for p in model.actor.features_extractor.head.parameters()
    )
    # The critic's TD loss on replayed actions reaches the conv layers.
    sum(q.pow(2).mean() for q in model.critic(obs, actions)).backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in convs)


def test_one_update_moves_the_encoder_by_the_critics_step_only():
    model = _pixel_sac()
    before, target_before = _convs(model.critic), _convs(model.critic_target)
    model.actor.optimizer.step = lambda *args, **kwargs: None  # only the critic's optimizer steps
    model.train(gradient_steps=1, batch_size=8)
    after = _convs(model.critic)
    assert all(not torch.equal(a, b) for a, b in zip(before, after))
    # One Adam step of the critic's gradient, left in .grad (the actor's loss added none).
    lr, eps = model.critic.optimizer.param_groups[0]["lr"], model.critic.optimizer.param_groups[0]["eps"]
    for b, a, p in zip(before, after, model.critic.features_extractor.convs.parameters()):
        torch.testing.assert_close(a, b - lr * p.grad / (p.grad.abs() + eps))
    # The target critic's encoder follows by polyak averaging (tau), not by sharing.
    tau = model.tau
    for t0, t1, a in zip(target_before, _convs(model.critic_target), after):
        torch.testing.assert_close(t1, (1 - tau) * t0 + tau * a)

    model = _pixel_sac()
    before = _convs(model.critic)
    model.critic.optimizer.step = lambda *args, **kwargs: None  # only the actor's optimizer steps
    model.train(gradient_steps=1, batch_size=8)
    assert all(torch.equal(a, b) for a, b in zip(before, _convs(model.critic)))
    assert all(torch.equal(a, b) for a, b in zip(before, _convs(model.actor)))


def test_pixel_sac_round_trip_keeps_the_tie_and_every_optimizer_state(tmp_path):
    model = _pixel_sac()
    model.train(gradient_steps=2, batch_size=8)
    model.save(tmp_path / "model.zip")
    loaded = PrimitiveSAC.load(tmp_path / "model.zip", env=DummyVecEnv([FrameStackLikeEnv]), device="cpu")
    assert loaded.actor.features_extractor.convs is loaded.critic.features_extractor.convs
    convs = {id(p) for p in loaded.critic.features_extractor.convs.parameters()}
    assert convs <= {id(p) for p in loaded.critic.optimizer.param_groups[0]["params"]}
    for (ka, va), (kb, vb) in zip(model.policy.state_dict().items(), loaded.policy.state_dict().items()):
        assert ka == kb and torch.equal(va, vb), ka
    for name in ("actor", "critic"):
        saved, restored = getattr(model, name).optimizer, getattr(loaded, name).optimizer
        assert [len(g["params"]) for g in saved.param_groups] == [
            len(g["params"]) for g in restored.param_groups
        ]
        for p, q in zip(saved.param_groups[0]["params"], restored.param_groups[0]["params"]):
            torch.testing.assert_close(saved.state[p]["exp_avg"], restored.state[q]["exp_avg"])
    # Training goes on from the restored state: the loaded critic's step still moves the shared convs.
    loaded.set_logger(model.logger)
    loaded.replay_buffer = model.replay_buffer
    before = _convs(loaded.actor)
    loaded.train(gradient_steps=1, batch_size=8)
    assert all(not torch.equal(a, b) for a, b in zip(before, _convs(loaded.actor)))


def _lrs(model) -> tuple[float, float, float]:
    return tuple(
        o.param_groups[0]["lr"]
        for o in (model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer)
    )


@pytest.mark.parametrize("alpha_lr", [None, 3e-5])
def test_temperature_learns_at_its_own_rate_through_training_and_reload(tmp_path, alpha_lr):
    changes = {} if alpha_lr is None else {"ent_coef_learning_rate": alpha_lr}
    model = _pixel_sac(**changes)
    expected = (2e-4, 2e-4, 1e-4 if alpha_lr is None else alpha_lr)  # Table 3's defaults
    assert _lrs(model) == expected
    model.train(gradient_steps=1, batch_size=8)  # SB3's train() resets the learning rates first
    assert _lrs(model) == expected
    model.save(tmp_path / "model.zip")
    loaded = PrimitiveSAC.load(tmp_path / "model.zip", env=DummyVecEnv([FrameStackLikeEnv]), device="cpu")
    assert _lrs(loaded) == expected and loaded.ent_coef_learning_rate == expected[2]
    loaded.set_logger(model.logger)
    loaded.replay_buffer = model.replay_buffer
    loaded.train(gradient_steps=1, batch_size=8)
    assert _lrs(loaded) == expected


@pytest.mark.parametrize("bad", [0.0, -1e-4, float("nan"), float("inf"), "1e-4", True])
def test_bad_temperature_learning_rate(bad):
    with pytest.raises(ValueError, match="ent_coef_learning_rate must be a positive finite number"):
        _pixel_sac(ent_coef_learning_rate=bad)


def test_replay_capacity_defaults_fit_pixels_in_memory():
    from raps.agents.sb3.config import replay_capacity

    assert replay_capacity(SACConfig(), "state") == 1_000_000
    assert replay_capacity(SACConfig(), "pixels") == 100_000  # RAD/CURL's; 1M frames would need ~98 GB
    assert replay_capacity(SACConfig(buffer_size=500), "pixels") == 500


@pytest.mark.parametrize(
    "sac, match",
    [
        ({"ent_coef_learning_rate": 0.0}, "ent_coef_learning_rate"),
        ({"ent_coef_learning_rate": float("nan")}, "ent_coef_learning_rate"),
        ({"buffer_size": 0}, "buffer_size"),
    ],
)
def test_bad_sac_rates_and_sizes_fail_before_a_run_directory(tmp_path, sac, match):
    import dataclasses

    from raps.train import TrainConfig, validate

    cfg = TrainConfig(run_dir=tmp_path / "run", sac=dataclasses.replace(SACConfig(), **sac))
    with pytest.raises(ValueError, match=match):
        validate(cfg)
    assert not (tmp_path / "run").exists()


def test_sac_options_are_saved_with_the_model_and_a_load_can_override_them(tmp_path):
    """Primitive exploration, self-imitation and the action layout are constructor options: SB3 saves and
    restores them; a resumed run passes its config's values to `load` (older checkpoints lacked them)."""
    from raps.agents.sb3.models import sac_options

    cfg = SACConfig(
        batch_size=8,
        buffer_size=64,
        learning_starts=0,
        net_arch=(8,),
        primitive_explore=0.3,
        self_imitation=0.5,
    )
    layout = {"n_primitives": 10, "arg_slices": (slice(10, 11), slice(11, 25))}
    env = DummyVecEnv([FrameStackLikeEnv])
    model = make_sac(cfg, env, "pixels", gamma=0.8, seed=0, device="cpu", **layout)
    options = sac_options(cfg, **layout)
    assert options == {
        "primitive_explore": 0.3,
        "self_imitation": 0.5,
        "self_imitation_filter": False,
        **layout,
    }
    assert {name: getattr(model, name) for name in options} == options
    model.save(tmp_path / "model.zip")
    loaded = PrimitiveSAC.load(tmp_path / "model.zip", env=env, device="cpu")
    assert {name: getattr(loaded, name) for name in options} == options
    overridden = PrimitiveSAC.load(tmp_path / "model.zip", env=env, device="cpu", primitive_explore=0.0)
    assert overridden.primitive_explore == 0.0 and overridden.self_imitation == 0.5


@pytest.mark.parametrize(
    "name",
    ["SuccessStore", "RADPolicy", "PixelEncoder", "DetachedConvActor", "EncoderCritic", "PrimitiveSAC"],
)
def test_classes_older_checkpoints_pickled_still_resolve(name):
    """Models saved before raps.agents.sb3 became a package name these classes `raps.agents.sb3.<name>`
    (SB3 pickles the policy class, its features extractor and the success store by reference)."""
    import importlib
    import pickle

    cls = pickle.loads(f"craps.agents.sb3\n{name}\n.".encode())  # a pickle's global reference, as saved
    assert cls.__name__ == name and cls is getattr(importlib.import_module(cls.__module__), name)
