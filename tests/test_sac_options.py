"""SAC's options beyond the paper: demonstrations, behaviour cloning, primitive exploration."""

import json
from pathlib import Path

import numpy as np
import pytest
from tiny_run import TASK, tiny

from raps.cli import main
from raps.train import train


@pytest.mark.train_smoke
def test_sac_demonstrations_enter_the_replay_buffer(tmp_path):
    import dataclasses
    import pickle

    base = tiny(tmp_path / "d", "sac", "primitives", total=20)
    cfg = dataclasses.replace(base, sac=dataclasses.replace(base.sac, demos=2))
    run = train(cfg)
    demos = json.loads((run / "demos.json").read_text())
    # The scripted drawer-close solution: 3 primitives per episode, and it succeeds.
    assert demos["episodes"] == 2 and demos["successes"] == 2 and demos["env_steps"] == 6
    with open(run / "checkpoints" / "step_20" / "replay_buffer.pkl", "rb") as f:
        buffer = pickle.load(f)
    assert buffer.size() == 6 + 20
    # The demonstrations come first, with the success reward the script earned.
    assert buffer.rewards[:6].max() == 1.0
    # Resuming keeps the stored demonstrations and does not record new ones.
    train(dataclasses.replace(cfg, total_steps=40, resume=True))
    with open(run / "checkpoints" / "step_40" / "replay_buffer.pkl", "rb") as f:
        assert pickle.load(f).size() == 6 + 40


@pytest.mark.train_smoke
def test_behaviour_cloning_reproduces_the_scripted_solution(tmp_path, capsys):
    import dataclasses

    base = tiny(tmp_path / "bc", "sac", "primitives", total=5)
    # No RL update at all (learning_starts > total_steps): the policy is the cloned actor.
    sac = dataclasses.replace(base.sac, demos=1, bc_steps=1500, learning_starts=100, net_arch=(64, 64))
    run = train(dataclasses.replace(base, sac=sac))
    bc = json.loads((run / "demos.json").read_text())["bc"]
    assert bc["mse_after"] < 0.01 < bc["mse_before"]
    assert main(["eval", "--run", str(run), "--episodes", "1"]) == 0
    out = json.loads((run / f"eval_{TASK}.json").read_text())
    assert out["success"] == 1.0
    # The cloned policy calls the script's primitives in the script's order.
    import raps
    from raps.scripted import run_solution

    _, used, names = run_solution(raps.make(TASK, obs="state", seed=0), TASK)
    assert json.loads((run / "demos.json").read_text())["env_steps"] == used
    for name in set(names):
        assert out["usage"].get(name, 0) >= names.count(name)


@pytest.mark.train_smoke
def test_demonstrations_from_offset_starts(tmp_path):
    import dataclasses
    import pickle

    base = tiny(tmp_path / "n", "sac", "primitives", total=5)
    sac = dataclasses.replace(base.sac, demos=3, demo_start_noise=0.05, learning_starts=100)
    run = train(dataclasses.replace(base, sac=sac))
    with open(run / "checkpoints" / "step_5" / "replay_buffer.pkl", "rb") as f:
        buffer = pickle.load(f)
    # Each demonstration starts from its own hand position (the first observation's first 3 entries).
    assert json.loads((run / "demos.json").read_text())["env_steps"] == 9  # 3 primitives each
    starts = buffer.observations[[0, 3, 6], 0, :3]
    assert len({tuple(np.round(s, 4)) for s in starts}) == 3
    with pytest.raises(ValueError, match="demo_start_noise must be between 0 and 0.5"):
        train(dataclasses.replace(base, sac=dataclasses.replace(sac, demo_start_noise=2.0)))


PLANS = Path(__file__).resolve().parents[1] / "docs/results/metaworld-50/plans"


@pytest.mark.train_smoke
def test_demonstrations_from_the_planners_solutions(tmp_path):
    """sac.demo_plans: the committed plans of a task with no scripted solution replay as demonstrations
    at the run's placement (task_seed 42), cycled over the episodes, and fail clearly elsewhere."""
    import dataclasses
    import pickle

    from raps.scripted import solutions

    task = "metaworld-button-press-wall"
    assert task not in solutions()
    plans = sorted(p.name for p in PLANS.glob("button-press-wall-t42*.json"))
    base = tiny(tmp_path / "p", "sac", "primitives", total=5, task=task, horizon=5)
    sac = dataclasses.replace(base.sac, demos=2, demo_plans=str(PLANS), learning_starts=100)
    cfg = dataclasses.replace(base, task_seed=42, sac=sac)
    run = train(cfg)
    demos = json.loads((run / "demos.json").read_text())
    steps = len(json.loads((PLANS / plans[0]).read_text())["actions"])
    assert [p["file"] for p in demos["source"]] == plans[:1] and len(
        demos["source"][0]["actions_sha256"]
    ) == 64
    assert demos["successes"] == 2 and demos["env_steps"] == 2 * steps
    with open(run / "checkpoints" / "step_5" / "replay_buffer.pkl", "rb") as f:
        buffer = pickle.load(f)
    assert buffer.rewards[: 2 * steps].max() == 1.0  # the sparse success reward the plans earned
    saved = json.loads((run / "config.json").read_text())["config"]
    assert saved["sac"]["demo_plans"] == str(PLANS)
    for change, match in (
        ({"task_seed": 7}, r"no successful plan .* at task seed 7 .*none is for this task at this placement"),
        ({"horizon": 2}, rf"its plans there take \[{steps}\] decisions, more than the horizon 2"),
        ({"sac": dataclasses.replace(sac, demo_plans=str(tmp_path / "none"))}, "is not a directory"),
        ({"sac": dataclasses.replace(sac, demos=0)}, "act on demonstrations: set sac.demos > 0"),
        ({"sac": dataclasses.replace(sac, demo_start_noise=0.05)}, "open loop from the task's own reset"),
    ):
        with pytest.raises(ValueError, match=match):
            train(dataclasses.replace(cfg, run_dir=tmp_path / "bad", **change))
    # Plans are matched to the run's arm too (robosuite's arms; a plan of another arm is passed over).
    from raps.plan.record import plans_for

    assert [p["file"] for p in plans_for(PLANS, task, 42, max_steps=5)] == plans[:1]
    assert plans_for(PLANS, task, 42, robot="UR5e") == []


def test_primitive_exploration_replaces_the_primitive_choice(tmp_path):
    """With probability p a step's primitive scores are fresh uniform draws from the action space's
    (seeded, checkpointed) generator; the replay buffer gets the action that ran."""
    import raps
    from raps.agents.sb3.config import SACConfig
    from raps.agents.sb3.models import make_sac

    env = raps.make(TASK, obs="state", seed=0)
    k = len(env.unwrapped.primitives)
    # The layout reaches PrimitiveSAC as a constructor option (so SB3 saves and loads it).
    model = make_sac(
        SACConfig(learning_starts=0, net_arch=(16,)), env, "state", 0.8, 0, "cpu", n_primitives=k
    )
    model._last_obs = model.env.reset()
    assert model.n_primitives == k and model.primitive_explore == 0.0
    for p, replaced in ((1.0, True), (0.0, False)):
        model.primitive_explore = p
        model.set_random_seed(0)  # the same policy sample for both settings (torch and action space)
        rng_before = model.action_space.np_random.bit_generator.state
        action, buffer_action = model._sample_action(learning_starts=0)
        np.testing.assert_allclose(action, buffer_action, atol=1e-6)  # the Box is [-1, 1]: no rescaling
        replay = np.random.Generator(np.random.PCG64())
        replay.bit_generator.state = rng_before
        if replaced:
            assert replay.random() < p
            np.testing.assert_allclose(buffer_action[0, :k], replay.uniform(-1.0, 1.0, k), atol=1e-6)
            first = buffer_action[0, k:]
        else:
            np.testing.assert_array_equal(buffer_action[0, k:], first)  # the arguments are the policy's
            assert model.action_space.np_random.bit_generator.state == rng_before  # no draw at p = 0
    # Before the warm-up ends the action is SB3's own uniform random one, and nothing else is drawn.
    import copy

    model.primitive_explore = 1.0
    model.num_timesteps = 0
    space = copy.deepcopy(model.action_space)
    _, buffer_action = model._sample_action(learning_starts=10)
    np.testing.assert_allclose(buffer_action[0], space.sample(), atol=1e-6)
    assert model.action_space.np_random.bit_generator.state == space.np_random.bit_generator.state
