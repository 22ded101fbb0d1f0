"""The training and evaluation envs a config builds: task seeds (placements), exploring starts."""

import numpy as np
import pytest
from tiny_run import TASK, tiny

from raps.train import train


def test_task_seed_fixes_the_placement_across_run_seeds(tmp_path):
    import dataclasses

    from raps.agents.sb3.trainer import make_vec_env
    from raps.train import derive

    def placement(seed, task_seed):
        cfg = dataclasses.replace(
            tiny(tmp_path / "p", "sac", "primitives", task="metaworld-sweep-into"),
            seed=seed,
            task_seed=task_seed,
        )
        return make_vec_env(cfg, derive(cfg), 1, seed).reset()[0, 4:7]  # the puck

    np.testing.assert_array_equal(placement(0, 5), placement(1, 5))
    assert not np.array_equal(placement(0, None), placement(1, None))
    np.testing.assert_array_equal(placement(1, None), placement(7, 1))
    with pytest.raises(ValueError, match="task_seed must be an int or None"):
        train(dataclasses.replace(tiny(tmp_path / "bad", "sac", "primitives"), task_seed="42"))
    assert not (tmp_path / "bad").exists()


def test_exploring_starts_move_training_resets_only(tmp_path):
    import dataclasses

    from raps.agents.sb3.trainer import make_vec_env
    from raps.train import derive

    cfg = dataclasses.replace(tiny(tmp_path / "s", "sac", "primitives"), start_noise=0.2)
    derived = derive(cfg)
    train_venv = make_vec_env(cfg, derived, 1, 0, training=True)
    eval_venv = make_vec_env(cfg, derived, 1, 0)
    train_hands = np.array([train_venv.reset()[0, :3] for _ in range(4)])
    eval_hands = np.array([eval_venv.reset()[0, :3] for _ in range(2)])
    np.testing.assert_array_equal(eval_hands[0], eval_hands[1])  # the task's own reset
    assert np.all(np.abs(train_hands - eval_hands[0]).max(axis=1) > 0.005)
    assert len({tuple(h.round(4)) for h in train_hands}) == 4
    assert np.all(np.abs(train_hands - eval_hands[0]) < 0.2 + 1e-3)


def test_exploring_starts_with_every_start_moved_keep_their_stream():
    """start_fraction = 1 draws no coin: the offsets are those runs made before start_fraction existed."""
    import gymnasium as gym

    import raps
    from raps.agents.common import RandomStart

    offsets = []

    class Recorder(gym.Wrapper):
        def reset(self, **kwargs):
            offsets.append(kwargs["options"]["start_offset"])
            return self.env.reset(**kwargs)

    env = RandomStart(Recorder(raps.make(TASK, obs="state", seed=0)), 0.2, [0, 11, 0])
    for _ in range(3):
        env.reset()
    expected = np.random.default_rng([0, 11, 0]).uniform(-0.2, 0.2, (3, 3))
    np.testing.assert_array_equal(np.array(offsets), expected)


def test_exploring_starts_fraction_mixes_in_the_reset_pose(tmp_path):
    import dataclasses

    from raps.agents.sb3.trainer import make_vec_env
    from raps.train import derive

    cfg = dataclasses.replace(tiny(tmp_path / "s", "sac", "primitives"), start_noise=0.2, start_fraction=0.5)
    train_venv = make_vec_env(cfg, derive(cfg), 1, 0, training=True)
    reset_hand = make_vec_env(cfg, derive(cfg), 1, 0).reset()[0, :3]
    moved = [not np.array_equal(train_venv.reset()[0, :3], reset_hand) for _ in range(12)]
    assert 0 < sum(moved) < 12  # some episodes from the reset pose, some moved
