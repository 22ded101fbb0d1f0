"""The behaviour-prior infrastructure (raps.priors) and its wiring: datasets, held-out split and
normalisation, the training loop (no overwrite, exact resume), control="spirl" / "parrot" in the env
(check_env, determinism, the info contract, pixels, multi-task), the errors for missing or mismatched
priors, TrainConfig.prior, and `raps prior train` + `raps train --control parrot` end to end."""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil

import numpy as np
import prior_fixtures
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from prior_fixtures import DATASET, TASK, data_path_kept, small_parrot

import raps
from raps.priors import METHODS, load_prior, read_info, train_prior
from raps.priors.data import MIN_STD, Normaliser, load_dataset, split_episodes
from raps.priors.training import weights_sha256

# One worker runs every prior test: the session fixtures (prior_fixtures.py) are made once, not per worker.
pytestmark = pytest.mark.xdist_group("priors")

#: The session fixtures (shared with tests/test_parrot.py).
slide_data, parrot_dir = prior_fixtures.slide_data, prior_fixtures.parrot_dir

INFO_KEYS = {"primitive", "primitive_index", "low_level_steps", "success", "args", "num_args", "pos_error"}


def tiny_parrot(**changes):
    base = dict(steps=40, hidden=16, encoder_hidden=16, state_features=8, batch_size=32)
    return small_parrot(**{**base, **changes})


@pytest.fixture(scope="module")
def spirl_dir(slide_data, tmp_path_factory):
    """A SPiRL-CL prior trained for a few steps on the same data (the control tests need only its shape)."""
    config = METHODS["spirl"].Config(
        steps=20, hidden=16, batch_size=16, held_out=0.25, eval_every=20, checkpoint_every=20
    )
    out = tmp_path_factory.mktemp("spirl") / "prior"
    with data_path_kept():
        train_prior("spirl", slide_data[1], out, data_path=slide_data[0], config=config)
    return out


@pytest.fixture
def prior_dirs(parrot_dir, spirl_dir):
    return {"parrot": parrot_dir, "spirl": spirl_dir}


# ---- datasets ------------------------------------------------------------------------------------
def test_the_dataset_reader_pairs_states_with_actions(slide_data):
    with data_path_kept():
        ds = load_dataset(DATASET, slide_data[0])
    assert ds.suite == "kitchen" and ds.state_dim == 42 and ds.action_dim == 7 and len(ds.episodes) == 8
    for e in ds.episodes:
        assert len(e.states) == len(e.actions) + 1 and e.states.dtype == np.float32
        assert e.successful == bool(e.completed)  # the reward rule agrees with the recorded subtasks


def test_a_primitive_layout_dataset_is_refused_naming_its_raw_twin(slide_data):
    with data_path_kept(), pytest.raises(ValueError, match="raw twin is 'tests/slide-raw-v0'"):
        load_dataset("tests/slide-primitives-v0", slide_data[0])
    with data_path_kept(), pytest.raises(ValueError, match="not found; local datasets"):
        load_dataset("tests/nothing-raw-v0", slide_data[0])


def test_the_held_out_split_is_seeded_and_by_episode():
    train, held = split_episodes(20, 0.25, seed=3)
    assert len(held) == 5 and not set(train) & set(held) and sorted([*train, *held]) == list(range(20))
    again, _ = split_episodes(20, 0.25, seed=3)
    other, _ = split_episodes(20, 0.25, seed=4)
    assert np.array_equal(train, again) and not np.array_equal(train, other)
    assert len(split_episodes(2, 0.01, 0)[1]) == 1  # at least one each side
    with pytest.raises(ValueError, match="at least 2 episodes"):
        split_episodes(1, 0.5, 0)


def test_the_normaliser_floors_constant_entries():
    states = np.c_[np.random.default_rng(0).normal(3.0, 2.0, 500), np.full(500, 7.0)]
    n = Normaliser.fit(states)
    assert n.std[1] == np.float32(MIN_STD) and abs(n.mean[0] - 3.0) < 0.3
    out = n(np.array([[3.0, 7.5]]))
    assert out[0, 1] == 10.0  # 50 std away: clipped


# ---- training: no overwrite, exact resume --------------------------------------------------------
def test_a_prior_directory_is_never_overwritten(slide_data, tmp_path):
    out = tmp_path / "prior"
    out.mkdir()
    (out / "mine.txt").write_text("a user's file")
    with data_path_kept(), pytest.raises(ValueError, match="never written over: give --resume"):
        train_prior("parrot", DATASET, out, data_path=slide_data[0], config=tiny_parrot())
    assert (out / "mine.txt").read_text() == "a user's file"
    with pytest.raises(ValueError, match="holds no prior.json"):
        train_prior("parrot", DATASET, tmp_path / "empty", resume=True)


def test_resume_equals_an_uninterrupted_run(slide_data, tmp_path):
    root = slide_data[0]
    with data_path_kept():
        whole = train_prior("parrot", DATASET, tmp_path / "whole", data_path=root, config=tiny_parrot())
        half = tiny_parrot(steps=20, checkpoint_every=20)
        train_prior("parrot", DATASET, tmp_path / "split", data_path=root, config=half)
        with pytest.raises(ValueError, match="trained on 'tests/slide-raw-v0', not 'other-v0'"):
            train_prior("parrot", "other-v0", tmp_path / "split", resume=True)
        resumed = train_prior(
            "parrot", None, tmp_path / "split", steps=40, resume=True
        )  # its saved data path
    assert resumed.steps_done == whole.steps_done == 40
    a = torch.load(tmp_path / "whole" / "model.pt")
    b = torch.load(tmp_path / "split" / "model.pt")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert resumed.held_out == whole.held_out
    record = json.loads((tmp_path / "split" / "prior.json").read_text())
    assert record["steps_done"] == 40 and record["config"]["steps"] == 40
    # The weights' hash says "the same prior" across trainings, unlike prior.json's own (its timings).
    whole_record = json.loads((tmp_path / "whole" / "prior.json").read_text())
    assert record["weights_sha256"] == whole_record["weights_sha256"] == weights_sha256(b)
    assert weights_sha256({**b, "x": torch.zeros(1)}) != record["weights_sha256"]
    assert (tmp_path / "split" / "checkpoints" / "step_40.pt").is_file()
    assert any((tmp_path / "split" / "tb").iterdir())  # TensorBoard events


def test_a_resume_stopped_midway_leaves_no_prior_that_loads(slide_data, tmp_path, monkeypatch):
    """A finished prior resumed for more steps and killed before the end: its prior.json says so and
    nothing loads it (not the earlier model.pt beside it, nor SPiRL's provisional latent bound)."""
    import raps.priors.training as training

    out = tmp_path / "prior"
    config = METHODS["spirl"].Config(
        steps=20, hidden=16, batch_size=16, held_out=0.25, eval_every=20, checkpoint_every=20
    )
    with data_path_kept():
        train_prior("spirl", DATASET, out, data_path=slide_data[0], config=config)
    finished = read_info(out)
    assert finished.latent_bound > 0 and "in_progress" not in finished.record

    real = training._checkpoint

    def killed_at_40(out_dir, model, optimizer, generator, step, cpu, wall):
        if step == 40:
            raise KeyboardInterrupt  # as a SIGINT there: the run ends before its last writes
        real(out_dir, model, optimizer, generator, step, cpu, wall)

    monkeypatch.setattr(training, "_checkpoint", killed_at_40)
    with data_path_kept(), pytest.raises(KeyboardInterrupt):
        train_prior("spirl", None, out, steps=40, resume=True)
    monkeypatch.setattr(training, "_checkpoint", real)
    assert (out / "model.pt").is_file()  # the first training's, still there
    with pytest.raises(ValueError, match=r"still in training \(step 20 of 40.*--resume"):
        load_prior(out)
    with pytest.raises(ValueError, match="still in training"):
        raps.make(TASK, control="spirl", prior=out)
    assert read_info(out, finished=False).record["in_progress"] is True  # what raps prior info shows

    # Another resume finishes it: the bound is measured again and the mark is gone.
    with data_path_kept():
        train_prior("spirl", None, out, steps=40, resume=True)
    done = read_info(out)
    assert done.steps_done == 40 and done.latent_bound > 0 and "in_progress" not in done.record
    assert load_prior(out).latent_bound == done.latent_bound

    # A dataset collected again under the same id is not silently continued on.
    record = json.loads((out / "prior.json").read_text())
    record["dataset"]["episodes"] += 1
    (out / "prior.json").write_text(json.dumps(record))
    with data_path_kept(), pytest.raises(ValueError, match="is not the one the prior .* episodes changed"):
        train_prior("spirl", None, out, steps=60, resume=True)


# ---- the controls --------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["parrot", "spirl"])
def test_prior_controls_pass_check_env_and_keep_the_info_contract(prior_dirs, method):
    info_ = read_info(prior_dirs[method])
    env = raps.make(TASK, control=method, prior=str(prior_dirs[method]), obs="state", seed=0)
    u = env.unwrapped
    assert env.action_space.shape == (info_.latent_dim,) and env.action_space.dtype == np.float32
    assert u.horizon == 280 // info_.steps_per_decision == env.spec.max_episode_steps
    assert raps.suites.info(TASK).horizon(method) == u.horizon  # the static fact agrees
    check_env(u, skip_render_check=True)
    env.reset(seed=0)
    for action in (env.action_space.low, env.action_space.high, np.zeros(info_.latent_dim, np.float32)):
        obs, reward, terminated, truncated, info = env.step(action)
        assert set(info) == INFO_KEYS | {"sim_unstable"}
        assert info["primitive"] == method and info["primitive_index"] == -1
        assert info["low_level_steps"] == 40 * info_.steps_per_decision
        assert info["args"].shape == (info_.latent_dim,) and info["args"].dtype == np.float64
        assert info["num_args"] == info_.latent_dim and np.array_equal(info["args"], action)
        assert u.task.skill.last_actions.shape == (info_.steps_per_decision, 7)
        assert np.all(np.abs(u.task.skill.last_actions) <= 1.0)
    env.close()


@pytest.mark.parametrize("method", ["parrot", "spirl"])
def test_prior_controls_are_deterministic_for_a_seed(prior_dirs, method):
    def run():
        env = raps.make(TASK, control=method, prior=str(prior_dirs[method]), obs="state", seed=1)
        obs, _ = env.reset(seed=1)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(3):
            obs, reward, _, _, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
            out += [obs, reward, info["args"], info["success"]]
        env.close()
        return out

    a, b = run(), run()
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_the_state_drives_the_prior_under_pixel_observations(parrot_dir):
    envs = {
        o: raps.make(TASK, control="parrot", prior=str(parrot_dir), obs=o, seed=0)
        for o in ("state", "pixels")
    }
    z = np.full(7, 0.3, np.float32)
    for env in envs.values():
        env.reset(seed=0)
        env.step(z)
    pixels, _, _, _, _ = envs["pixels"].step(z)
    envs["state"].step(z)
    assert pixels.shape == (64, 64, 3)
    assert np.array_equal(
        envs["state"].unwrapped.task.skill.last_actions, envs["pixels"].unwrapped.task.skill.last_actions
    )
    for env in envs.values():
        env.close()


def test_a_multi_task_env_reports_its_subtasks_under_a_prior(parrot_dir):
    env = raps.make("kitchen-multitask-2", control="parrot", prior=str(parrot_dir), obs="state")
    env.reset(seed=0)
    *_, info = env.step(np.zeros(7, np.float32))
    assert isinstance(info["completed_tasks"], list) and env.unwrapped.horizon == 280
    env.close()


# ---- errors --------------------------------------------------------------------------------------
def _edited_copy(parrot_dir, tmp_path, **fields):
    out = tmp_path / "edited"
    shutil.copytree(parrot_dir, out)
    record = json.loads((out / "prior.json").read_text())
    record.update(fields)
    (out / "prior.json").write_text(json.dumps(record))
    return str(out)


def test_missing_and_mismatched_priors_are_refused(parrot_dir, tmp_path):
    with pytest.raises(ValueError, match=r"control='parrot' runs a learned behaviour prior: give prior=PATH"):
        raps.make(TASK, control="parrot", obs="state")
    with pytest.raises(ValueError, match="prior= applies to control in"):
        raps.make(TASK, control="raw", prior=str(parrot_dir), obs="state")
    with pytest.raises(ValueError, match="it is a 'parrot' prior, control='spirl' needs a 'spirl' one"):
        raps.make(TASK, control="spirl", prior=str(parrot_dir), obs="state")
    with pytest.raises(
        ValueError, match="trained on the 'kitchen' suite, metaworld-reach is a 'metaworld' task"
    ):
        raps.make("metaworld-reach", control="parrot", prior=str(parrot_dir), obs="state")
    with pytest.raises(ValueError, match="its state size is 41, the task's 42"):
        raps.make(
            TASK, control="parrot", prior=_edited_copy(parrot_dir, tmp_path / "s", state_dim=41), obs="state"
        )
    with pytest.raises(ValueError, match="its raw action size is 4, the task's 7"):
        raps.make(
            TASK, control="parrot", prior=_edited_copy(parrot_dir, tmp_path / "a", action_dim=4), obs="state"
        )
    with pytest.raises(ValueError, match="is not a directory"):
        raps.make(TASK, control="parrot", prior=str(tmp_path / "nowhere"), obs="state")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="has no prior.json"):
        raps.make(TASK, control="parrot", prior=str(tmp_path / "empty"), obs="state")
    unfinished = _edited_copy(parrot_dir, tmp_path / "u")
    (tmp_path / "u" / "edited" / "model.pt").unlink()
    with pytest.raises(ValueError, match="has no model.pt"):
        load_prior(unfinished)


def test_train_config_prior_is_required_and_checked(parrot_dir):
    from raps.train import TrainConfig, derive, validate

    with pytest.raises(ValueError, match="give --prior DIR"):
        validate(TrainConfig(task=TASK, control="parrot"))
    with pytest.raises(ValueError, match="prior is for control in"):
        validate(TrainConfig(task=TASK, control="primitives", prior=str(parrot_dir)))
    with pytest.raises(ValueError, match="control='spirl' on kitchen-slide-cabinet needs a 'spirl' prior"):
        validate(TrainConfig(task=TASK, control="spirl", prior=str(parrot_dir)))
    with pytest.raises(ValueError, match="prior must be a prior directory"):
        validate(TrainConfig(task=TASK, control="parrot", prior=""))
    with pytest.raises(ValueError, match="PriorSAC.*needs obs='state'"):  # before anything is built
        validate(TrainConfig(task=TASK, control="spirl", algo="sac", obs="pixels", prior=str(parrot_dir)))
    cfg = TrainConfig(task=TASK, control="parrot", prior=str(parrot_dir))
    validate(cfg)
    assert derive(cfg).horizon == 280


def test_an_experiment_file_can_set_the_prior(parrot_dir):
    from raps.sweep.fields import build_config, parse_argv, to_argv

    overrides = {"task": TASK, "control": "parrot", "prior": str(parrot_dir)}
    assert parse_argv(to_argv(overrides)).prior == str(parrot_dir)
    assert build_config(overrides).prior == str(parrot_dir)


# ---- end to end ----------------------------------------------------------------------------------
@pytest.mark.train_smoke
def test_raps_prior_train_then_sac_over_parrot(slide_data, tmp_path, capsys):
    from raps.cli import main

    prior = tmp_path / "prior"
    argv = ["prior", "train", "--method", "parrot", "--dataset", DATASET, "--data-path", str(slide_data[0])]
    with data_path_kept():
        assert main([*argv, "--out", str(prior), "--steps", "30"]) == 0
        out = capsys.readouterr().out
        assert (
            "30 steps" in out
            and "CPU s" in out
            and "log_likelihood" in out
            and "gaussian_log_likelihood" in out
        )
        kernels = read_info(prior).record["kernels"]  # pinned as raps train's: threads 1, AVX2 kernels
        assert kernels["threads"] == 1 and kernels["deterministic"] and kernels["cpu_capability"] == "AVX2"
        assert main([*argv, "--out", str(prior), "--steps", "30"]) == 2  # never written over
        assert "never written over" in capsys.readouterr().err

    from tiny_run import tiny

    from raps.train import train

    cfg = dataclasses.replace(tiny(tmp_path / "run", "sac", "parrot", total=200, task=TASK), prior=str(prior))
    run = train(cfg)
    with open(run / "metrics.csv") as f:
        last = list(csv.DictReader(f))[-1]
    assert int(last["env_steps"]) >= 200 and int(last["low_level_steps"]) == 40 * int(last["env_steps"])
    saved = json.loads((run / "config.json").read_text())
    assert saved["config"]["prior"] == str(prior)
    assert saved["prior"]["prior_json_sha256"] == read_info(prior).sha256


@pytest.mark.train_smoke
@pytest.mark.parametrize("algo", ["ppo", "dreamer"])
@pytest.mark.parametrize("method", ["parrot", "spirl"])
def test_ppo_and_dreamer_train_over_a_prior_control(prior_dirs, method, algo, tmp_path):
    """Outside SAC a prior control is a plain action space (no KL term): the agent acts in z, the env
    decodes it, and the run records its prior like SAC's."""
    from tiny_run import tiny

    from raps.train import train

    info_ = read_info(prior_dirs[method])
    horizon = 280 // info_.steps_per_decision
    cfg = tiny(tmp_path / "run", algo, method, total=40, task=TASK, horizon=min(horizon, 10))
    run = train(dataclasses.replace(cfg, prior=str(prior_dirs[method])))
    with open(run / "metrics.csv") as f:
        last = list(csv.DictReader(f))[-1]
    assert int(last["env_steps"]) >= 40
    assert int(last["low_level_steps"]) == 40 * info_.steps_per_decision * int(last["env_steps"])
    saved = json.loads((run / "config.json").read_text())
    assert saved["prior"]["prior_json_sha256"] == info_.sha256


@pytest.mark.train_smoke
def test_a_resumed_run_refuses_a_prior_whose_weights_changed_and_takes_a_retrained_identical_one(
    parrot_dir, tmp_path
):
    from tiny_run import tiny

    from raps.train import train

    prior = tmp_path / "prior"
    shutil.copytree(parrot_dir, prior)
    cfg = dataclasses.replace(tiny(tmp_path / "run", "sac", "parrot", total=20, task=TASK), prior=str(prior))
    run = train(cfg)
    saved = json.loads((run / "config.json").read_text())["prior"]
    assert saved["weights_sha256"] == read_info(prior).record["weights_sha256"]
    # The same weights trained again elsewhere: other timings in prior.json, the same prior.
    record = json.loads((prior / "prior.json").read_text())
    (prior / "prior.json").write_text(
        json.dumps({**record, "cost": {"cpu_seconds": 1.0, "wall_seconds": 2.0}})
    )
    train(dataclasses.replace(cfg, total_steps=30, resume=True))
    # Other weights: refused, naming them.
    (prior / "prior.json").write_text(json.dumps({**record, "weights_sha256": "0" * 64}))
    with pytest.raises(ValueError, match=r"changed since the run started \(the sha256 of its weights"):
        train(dataclasses.replace(cfg, total_steps=40, resume=True))
