"""Training smoke tests on tiny budgets: every algo x control end to end, exact resume, CLI errors."""

import csv
import json
import zipfile

import numpy as np
import pytest

from raps.cli import main
from raps.train import TrainConfig, train

TASK = "metaworld-drawer-close"


def tiny(run_dir, algo, control, total=40, task=TASK, **kw):
    from raps.agents.dreamer.agent import DreamerConfig
    from raps.agents.sb3 import PPOConfig, SACConfig

    return TrainConfig(
        task=task,
        algo=algo,
        control=control,
        obs=kw.pop("obs", "state"),
        total_steps=total,
        seed=0,
        run_dir=run_dir,
        device="cpu",
        horizon=kw.pop("horizon", 5 if control == "primitives" else 10),
        log_every=10,
        eval_every=20,
        eval_episodes=1,
        checkpoint_every=20,
        progress=False,
        video=kw.pop("video", False),
        sac=SACConfig(learning_starts=10, batch_size=16, buffer_size=1000, net_arch=(32, 32)),
        ppo=PPOConfig(n_envs=2, n_steps=10, n_minibatches=2, n_epochs=1, net_arch=(32, 32)),
        dreamer=DreamerConfig(
            model_hidden=32,
            deter=16,
            stoch=8,
            rssm_hidden=16,
            batch_size=4,
            batch_length=kw.pop("batch_length", None),
            prefill=10,
            n_envs=2,
        ),
        **kw,
    )


def rows(run):
    with open(run / "metrics.csv") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize("algo", ["sac", "ppo", "dreamer"])
@pytest.mark.parametrize("control", ["primitives", "raw"])
def test_train_writes_every_artifact(tmp_path, algo, control):
    run = train(tiny(tmp_path / "run", algo, control, video=(control == "primitives")))
    metrics = rows(run)
    assert metrics and int(metrics[-1]["env_steps"]) >= 40
    last = metrics[-1]
    assert int(last["low_level_steps"]) > int(last["env_steps"])  # primitives and frame skip both > 1
    assert last["eval_success"] != "" and int(last["updates"]) > 0
    usage = {k: int(v) for k, v in last.items() if k.startswith("usage_")}
    assert sum(usage.values()) == int(last["env_steps"])
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["config"]["algo"] == algo and cfg["derived"]["gamma"] == (
        0.8 if control == "primitives" else 0.99
    )
    assert list((run / "tb").glob("events.out.tfevents.*"))
    ckpt = sorted((run / "checkpoints").glob("step_*"))[-1]
    files = {p.name for p in ckpt.iterdir()}
    if algo == "dreamer":
        assert {"agent.pt", "replay.pkl", "counters.json"} <= files
    else:
        assert {"model.zip", "rng.pkl", "counters.json"} <= files and zipfile.is_zipfile(ckpt / "model.zip")
    if algo == "sac":
        assert (ckpt / "replay_buffer.pkl").exists()
    if control == "primitives":
        assert list((run / "videos").glob("*.mp4"))


def test_pixels_sac_trains(tmp_path):
    run = train(tiny(tmp_path / "pix", "sac", "primitives", obs="pixels", total=20))
    assert rows(run)


@pytest.mark.parametrize("algo", ["sac", "ppo", "dreamer"])
def test_resume_equals_uninterrupted(tmp_path, algo):
    full = train(tiny(tmp_path / "full", algo, "primitives", total=80))
    part = train(tiny(tmp_path / "part", algo, "primitives", total=40))
    train(tiny(tmp_path / "part", algo, "primitives", total=80, resume=True))

    def strip(rs):
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in rs]

    assert strip(rows(full)) == strip(rows(part))
    import torch

    if algo == "dreamer":
        a = torch.load(full / "checkpoints" / "step_80" / "agent.pt", weights_only=False)["params"]
        b = torch.load(part / "checkpoints" / "step_80" / "agent.pt", weights_only=False)["params"]
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
        return

    from raps.agents.sb3_trainer import algo_class

    cls = algo_class(algo)
    a = cls.load(sorted((full / "checkpoints").glob("step_80"))[0] / "model.zip", device="cpu")
    b = cls.load(sorted((part / "checkpoints").glob("step_80"))[0] / "model.zip", device="cpu")
    for (ka, va), (kb, vb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items()):
        assert ka == kb and torch.equal(va, vb), ka


def test_existing_run_is_never_overwritten(tmp_path):
    run = train(tiny(tmp_path / "r", "sac", "primitives", total=20))
    before = (run / "metrics.csv").read_text()
    with pytest.raises(ValueError, match="already exists.*--resume.*--force"):
        train(tiny(tmp_path / "r", "sac", "primitives", total=20))
    assert (run / "metrics.csv").read_text() == before
    train(tiny(tmp_path / "r", "sac", "primitives", total=20, force=True))
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("r.old-")]
    assert len(aside) == 1 and (aside[0] / "metrics.csv").read_text() == before


def test_eval_reports_usage(tmp_path, capsys):
    run = train(tiny(tmp_path / "e", "sac", "primitives", total=20))
    assert main(["eval", "--run", str(run), "--episodes", "2"]) == 0
    out = json.loads((run / f"eval_{TASK}.json").read_text())
    assert out["episodes"] == 2 and sum(out["usage"].values()) == 10 and 1 <= out["unique_per_episode"] <= 5
    # Another task seed writes its own file, next to the first.
    assert main(["eval", "--run", str(run), "--episodes", "1", "--seed", "3"]) == 0
    assert json.loads((run / f"eval_{TASK}_seed3.json").read_text())["seed"] == 3
    assert json.loads((run / f"eval_{TASK}.json").read_text()) == out


SWEEP = "metaworld-sweep-into"


def test_best_policy_is_kept_and_evaluated(tmp_path, capsys):
    # The dense reward makes evaluations differ in return, so "best" is a real choice among them.
    run = train(tiny(tmp_path / "b", "sac", "primitives", total=80, reward="dense", task=SWEEP))
    scored = [r for r in rows(run) if r["eval_success"] != ""]
    assert len({r["eval_return"] for r in scored}) > 1
    best_row = max(scored, key=lambda r: (float(r["eval_success"]), float(r["eval_return"])))
    best = json.loads((run / "best" / "eval.json").read_text())
    assert (best["success"], best["return_mean"]) == (
        float(best_row["eval_success"]),
        float(best_row["eval_return"]),
    )
    assert best["step"] == int(best_row["env_steps"])  # the first evaluation with that score
    assert not (run / "best.tmp").exists() and not (run / "best.old").exists()
    assert main(["eval", "--run", str(run), "--episodes", "1", "--checkpoint", "best"]) == 0
    out = json.loads((run / f"eval_{SWEEP}_best.json").read_text())
    assert out["checkpoint"] == f"best (step {best['step']})"
    # The policy in best/ is the one that scored: evaluating it again (deterministic env) gives that return,
    # which the latest policy does not (its return differs).
    assert out["return_mean"] == pytest.approx(best["return_mean"])
    if float(scored[-1]["eval_return"]) != best["return_mean"]:
        assert main(["eval", "--run", str(run), "--episodes", "1"]) == 0
        latest = json.loads((run / f"eval_{SWEEP}.json").read_text())
        assert latest["return_mean"] != pytest.approx(best["return_mean"])

    # Resume: the interrupted run ends with the same best policy as the uninterrupted one.
    train(tiny(tmp_path / "p", "sac", "primitives", total=40, reward="dense", task=SWEEP))
    part = train(tiny(tmp_path / "p", "sac", "primitives", total=80, reward="dense", task=SWEEP, resume=True))
    resumed = json.loads((part / "best" / "eval.json").read_text())
    assert {k: v for k, v in resumed.items() if k != "wall_time"} == {
        k: v for k, v in best.items() if k != "wall_time"
    }


def test_best_policy_errors(tmp_path, capsys):
    run = train(tiny(tmp_path / "d", "dreamer", "primitives", total=20))
    assert main(["eval", "--run", str(run), "--checkpoint", "best"]) == 2
    assert "kept for SAC and PPO runs" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv,match",
    [
        (["train", "--task", "metaworld-nope", "--total-steps", "5"], "unknown task"),
        (["train", "--total-steps", "0"], "total_steps must be a positive integer"),
        (["train", "--resume", "--force"], "exclude each other"),
        (["eval", "--run", "/nonexistent"], "not a run directory"),
    ],
)
def test_bad_cli_values(argv, match, capsys):
    assert main(argv) == 2
    assert match in capsys.readouterr().err


def test_bad_choice_rejected_by_parser(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--algo", "dqn"])


def test_sac_trains_on_kitchen_joint_velocity(tmp_path):
    run = train(tiny(tmp_path / "run", "sac", "joint_velocity", task="kitchen-microwave"))
    assert int(rows(run)[-1]["env_steps"]) == 40
    assert json.loads((run / "config.json").read_text())["config"]["control"] == "joint_velocity"


def test_joint_velocity_is_kitchen_only(tmp_path):
    with pytest.raises(ValueError, match="joint_velocity"):
        train(tiny(tmp_path / "run", "sac", "joint_velocity"))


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


@pytest.mark.parametrize(
    "demos,control,task,match",
    [
        (-1, "primitives", TASK, "non-negative integer"),
        (2, "raw", TASK, "control='primitives'"),
        (2, "primitives", "metaworld-reach", "no scripted solution"),
    ],
)
def test_bad_demonstration_settings(tmp_path, demos, control, task, match):
    import dataclasses

    base = tiny(tmp_path / "d", "sac", control, task=task)
    with pytest.raises(ValueError, match=match):
        train(dataclasses.replace(base, sac=dataclasses.replace(base.sac, demos=demos)))


def test_resume_can_extend_the_time_budget(tmp_path):
    # A run stopped by its wall-clock budget continues when the resume grants more time.
    run = train(tiny(tmp_path / "t", "sac", "primitives", total=40, max_minutes=1e-6))
    stopped = int(rows(run)[-1]["env_steps"])
    assert stopped < 40
    train(tiny(tmp_path / "t", "sac", "primitives", total=40, max_minutes=10.0, resume=True))
    assert int(rows(run)[-1]["env_steps"]) == 40
    assert json.loads((run / "config.json").read_text())["config"]["max_minutes"] == 10.0


def test_cli_resume_without_total_steps_keeps_the_saved_target(tmp_path):
    run = train(tiny(tmp_path / "t", "sac", "primitives", total=40, max_minutes=1e-6))
    assert int(rows(run)[-1]["env_steps"]) < 40
    assert main(["train", "--run-dir", str(run), "--resume", "--max-minutes", "0.5", "--no-progress"]) == 0
    assert int(rows(run)[-1]["env_steps"]) == 40  # not the CLI's default 20,000
    assert json.loads((run / "config.json").read_text())["config"]["total_steps"] == 40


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
    from raps.scripted.metaworld import run_solution

    _, used, names = run_solution(raps.make(TASK, obs="state", seed=0), TASK)
    assert json.loads((run / "demos.json").read_text())["env_steps"] == used
    for name in set(names):
        assert out["usage"].get(name, 0) >= names.count(name)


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


def test_bc_steps_need_demonstrations(tmp_path):
    import dataclasses

    base = tiny(tmp_path / "b", "sac", "primitives")
    for change in ({"bc_steps": 10}, {"demo_start_noise": 0.1}):
        with pytest.raises(ValueError, match="act on demonstrations: set sac.demos > 0"):
            train(dataclasses.replace(base, sac=dataclasses.replace(base.sac, **change)))
    with pytest.raises(ValueError, match="bc_learning_rate must be a positive number"):
        train(dataclasses.replace(base, sac=dataclasses.replace(base.sac, demos=1, bc_learning_rate=0.0)))
    with pytest.raises(ValueError, match="is a SAC option"):
        train(dataclasses.replace(base, algo="ppo", sac=dataclasses.replace(base.sac, demos=1)))
    with pytest.raises(ValueError, match="obs='state' only"):
        train(dataclasses.replace(base, obs="pixels", sac=dataclasses.replace(base.sac, demos=1)))


def test_dense_reward_trains_and_is_recorded(tmp_path):
    run = train(tiny(tmp_path / "run", "sac", "primitives", total=20, reward="dense"))
    assert json.loads((run / "config.json").read_text())["config"]["reward"] == "dense"
    returns = [float(r["train_return"]) for r in rows(run) if r["train_return"]]
    # Meta-World's shaped reward: fractional returns, unlike the sparse reward's whole numbers.
    assert returns and all(0.0 < r < 50.0 and r != round(r) for r in returns)


def test_dense_reward_needs_a_shaped_reward(tmp_path, capsys):
    pytest.importorskip("gymnasium_robotics")
    run = tmp_path / "run"
    argv = ["train", "--task", "kitchen-microwave", "--reward", "dense", "--run-dir", str(run)]
    assert main(argv) == 2
    assert "kitchen-microwave does not offer it; it offers ['sparse']" in capsys.readouterr().err
    assert not run.exists()


@pytest.mark.parametrize(
    "tasks,reward,extra,match",
    [
        (("metaworld-nope",), "sparse", (), "unknown task"),
        ((TASK, "kitchen-microwave"), "dense", (), "does not offer it"),
        (("metaworld-sweep-into", TASK), "sparse", ("--sac.her",), "drawer-close has none"),
        ((TASK,), "sparse", ("--sac.no-such-flag", "1"), "bad training arguments"),
        ((TASK,), "sparse", ("--sac.primitive-explore", "0.3"), "over primitives"),
        ((TASK,), "sparse", ("--reward", "dense"), "may not set --reward"),
        ((TASK,), "sparse", ("--run_dir=/tmp/x",), "may not set --run-dir"),
    ],
)
def test_learning_benchmark_checks_every_job_first(tmp_path, tasks, reward, extra, match):
    from raps.bench import learning

    if "kitchen-microwave" in tasks:
        pytest.importorskip("gymnasium_robotics")
    with pytest.raises(ValueError, match=match):
        learning.run(
            tasks=tasks, seeds=(0,), minutes=0.02, out=tmp_path / "out", reward=reward, train_args=extra
        )
    assert not (tmp_path / "out").exists()


def test_learning_benchmark_runs_both_controls_with_the_reward_and_placement_asked_for(tmp_path, monkeypatch):
    from raps.bench import learning

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("RAPS_BENCH_FILE", str(tmp_path / "bench.md"))
    out = tmp_path / "out"
    summary = learning.run(tasks=(TASK,), seeds=(0,), minutes=0.02, out=out, reward="dense", task_seed=3)
    assert set(summary) == {(TASK, "primitives", 0), (TASK, "raw", 0)}
    for control in ("primitives", "raw"):
        (run,) = (out / "learning-dense-t3-cpu" / "runs").glob(f"{TASK}_s0_{control}_*")  # a sweep's trial
        saved = json.loads((run / "config.json").read_text())["config"]
        assert (saved["reward"], saved["control"], saved["seed"], saved["task_seed"]) == (
            "dense",
            control,
            0,
            3,
        )
    report = (tmp_path / "bench.md").read_text()
    assert "raps bench learning --minutes 0.02 --reward dense --task-seed 3" in report
    assert (tmp_path / "docs" / "plots" / f"learning_{TASK}_dense_t3.png").exists()


def test_task_seed_fixes_the_placement_across_run_seeds(tmp_path):
    import dataclasses

    from raps.agents.sb3_trainer import make_vec_env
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


def test_primitive_exploration_replaces_the_primitive_choice(tmp_path):
    """With probability p a step's primitive scores are fresh uniform draws from the action space's
    (seeded, checkpointed) generator; the replay buffer gets the action that ran."""
    import raps
    from raps.agents.sb3 import SACConfig, make_sac

    env = raps.make(TASK, obs="state", seed=0)
    k = len(env.unwrapped.primitives)
    model = make_sac(SACConfig(learning_starts=0, net_arch=(16,)), env, "state", 0.8, 0, "cpu")
    model._last_obs = model.env.reset()
    model.n_primitives = k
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


def test_resume_equals_uninterrupted_with_primitive_exploration(tmp_path):
    import dataclasses

    def cfg(path, total, **kw):
        base = tiny(path, "sac", "primitives", total=total, **kw)
        return dataclasses.replace(base, sac=dataclasses.replace(base.sac, primitive_explore=0.5))

    full = train(cfg(tmp_path / "full", 80))
    train(cfg(tmp_path / "part", 40))
    part = train(cfg(tmp_path / "part", 80, resume=True))
    keep = ("env_steps", "updates", "train_return", "eval_return")
    assert [[r[c] for c in keep] for r in rows(full)] == [[r[c] for c in keep] for r in rows(part)]
    usage = [c for c in rows(full)[0] if c.startswith("usage_")]
    assert [[r[c] for c in usage] for r in rows(full)] == [[r[c] for c in usage] for r in rows(part)]
    # The trainer turns exploration on: the same run without it chooses other primitives.
    plain = train(tiny(tmp_path / "plain", "sac", "primitives", total=80))
    assert [[r[c] for c in usage] for r in rows(plain)] != [[r[c] for c in usage] for r in rows(full)]


@pytest.mark.parametrize(
    "explore,algo,control,match",
    [
        (1.5, "sac", "primitives", "probability between 0 and 1"),
        (0.3, "sac", "raw", "SAC over primitives"),
        (0.3, "ppo", "primitives", "SAC over primitives"),
    ],
)
def test_bad_primitive_exploration(tmp_path, explore, algo, control, match):
    import dataclasses

    base = tiny(tmp_path / "d", algo, control)
    with pytest.raises(ValueError, match=match):
        train(dataclasses.replace(base, sac=dataclasses.replace(base.sac, primitive_explore=explore)))
    assert not (tmp_path / "d").exists()


def test_exploring_starts_move_training_resets_only(tmp_path):
    import dataclasses

    from raps.agents.sb3_trainer import make_vec_env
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
    from raps.train import RandomStart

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

    from raps.agents.sb3_trainer import make_vec_env
    from raps.train import derive

    cfg = dataclasses.replace(tiny(tmp_path / "s", "sac", "primitives"), start_noise=0.2, start_fraction=0.5)
    train_venv = make_vec_env(cfg, derive(cfg), 1, 0, training=True)
    reset_hand = make_vec_env(cfg, derive(cfg), 1, 0).reset()[0, :3]
    moved = [not np.array_equal(train_venv.reset()[0, :3], reset_hand) for _ in range(12)]
    assert 0 < sum(moved) < 12  # some episodes from the reset pose, some moved


def test_resume_equals_uninterrupted_with_exploring_starts(tmp_path):
    import dataclasses

    def cfg(path, total, **kw):
        return dataclasses.replace(tiny(path, "sac", "primitives", total=total, **kw), start_noise=0.2)

    full = train(cfg(tmp_path / "full", 80))
    train(cfg(tmp_path / "part", 40))
    part = train(cfg(tmp_path / "part", 80, resume=True))
    keep = ("env_steps", "updates", "low_level_steps", "train_return", "eval_return")
    assert [[r[c] for c in keep] for r in rows(full)] == [[r[c] for c in keep] for r in rows(part)]
    import pickle

    def observations(run):
        with open(run / "checkpoints" / "step_80" / "replay_buffer.pkl", "rb") as f:
            buffer = pickle.load(f)
        return buffer.observations[: buffer.pos]

    # Every stored state (the hand position first) is the same: the resumed run drew the same starts.
    np.testing.assert_array_equal(observations(full), observations(part))
    plain = train(tiny(tmp_path / "plain", "sac", "primitives", total=80))
    assert not np.array_equal(observations(plain)[:, 0, :3], observations(full)[:, 0, :3])


@pytest.mark.parametrize(
    "noise,algo,control,match",
    [
        (0.8, "sac", "primitives", "between 0 and 0.5"),
        (0.2, "dreamer", "primitives", "SAC and PPO"),
    ],
)
def test_bad_exploring_starts(tmp_path, noise, algo, control, match):
    import dataclasses

    with pytest.raises(ValueError, match=match):
        train(dataclasses.replace(tiny(tmp_path / "d", algo, control), start_noise=noise))
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize(
    "noise,fraction,match",
    [(0.2, 0.0, r"share in \(0, 1\]"), (0.2, 1.5, "share"), (0.0, 0.5, "set start_noise")],
)
def test_bad_start_fraction(tmp_path, noise, fraction, match):
    import dataclasses

    cfg = dataclasses.replace(
        tiny(tmp_path / "d", "sac", "primitives"), start_noise=noise, start_fraction=fraction
    )
    with pytest.raises(ValueError, match=match):
        train(cfg)
    assert not (tmp_path / "d").exists()
