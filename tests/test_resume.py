"""Run directories and resume: an existing run is never overwritten, a resumed run equals the
uninterrupted one (SAC, PPO, Dreamer; with primitive exploration and exploring starts), budgets grow."""

import json
import shutil

import numpy as np
import pytest
from tiny_run import rows, tiny, without_wall_clock

from raps.cli import main
from raps.train import train

pytestmark = pytest.mark.train_smoke  # every test here trains


@pytest.mark.parametrize("algo", ["sac", "ppo", "dreamer"])
def test_resume_equals_uninterrupted(tmp_path, algo):
    full = train(tiny(tmp_path / "full", algo, "primitives", total=80))
    part = train(tiny(tmp_path / "part", algo, "primitives", total=40))
    train(tiny(tmp_path / "part", algo, "primitives", total=80, resume=True))
    assert without_wall_clock(rows(full)) == without_wall_clock(rows(part))
    import torch

    if algo == "dreamer":
        a = torch.load(full / "checkpoints" / "step_80" / "agent.pt", weights_only=False)["params"]
        b = torch.load(part / "checkpoints" / "step_80" / "agent.pt", weights_only=False)["params"]
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    else:
        from raps.agents.sb3.models import algo_class

        cls = algo_class(algo)
        a = cls.load(full / "checkpoints" / "step_80" / "model.zip", device="cpu")
        b = cls.load(part / "checkpoints" / "step_80" / "model.zip", device="cpu")
        for (ka, va), (kb, vb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items()):
            assert ka == kb and torch.equal(va, vb), ka

    # Every checkpoint keeps its policy; only the latest keeps the replay that a resume reads.
    policy, replay = {"sac": ("model.zip", "replay_buffer.pkl"), "dreamer": ("agent.pt", "replay.pkl")}.get(
        algo, ("model.zip", None)
    )
    ckpts = [full / "checkpoints" / f"step_{n}" for n in (20, 40, 60, 80)]
    assert sorted((full / "checkpoints").iterdir()) == sorted(ckpts)
    assert all((c / policy).exists() for c in ckpts)
    if replay is not None:
        assert [(c / replay).exists() for c in ckpts] == [False, False, False, True]
        # Without the latest checkpoint an exact resume is impossible, and says so.
        shutil.rmtree(ckpts[-1])
        with pytest.raises(FileNotFoundError, match="only a run's latest checkpoint keeps"):
            train(tiny(tmp_path / "full", algo, "primitives", total=80, resume=True))


def test_existing_run_is_never_overwritten(tmp_path):
    run = train(tiny(tmp_path / "r", "sac", "primitives", total=20))
    before = (run / "metrics.csv").read_text()
    with pytest.raises(ValueError, match="already exists.*--resume.*--force"):
        train(tiny(tmp_path / "r", "sac", "primitives", total=20))
    assert (run / "metrics.csv").read_text() == before
    train(tiny(tmp_path / "r", "sac", "primitives", total=20, force=True))
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("r.old-")]
    assert len(aside) == 1 and (aside[0] / "metrics.csv").read_text() == before


def test_resume_can_extend_the_time_budget(tmp_path):
    # A run stopped by its wall-clock budget continues when the resume grants more time.
    run = train(tiny(tmp_path / "t", "sac", "primitives", total=40, max_minutes=1e-6))
    stopped = int(rows(run)[-1]["env_steps"])
    assert stopped < 40
    train(tiny(tmp_path / "t", "sac", "primitives", total=40, max_minutes=10.0, resume=True))
    assert int(rows(run)[-1]["env_steps"]) == 40
    assert json.loads((run / "config.json").read_text())["config"]["max_minutes"] == 10.0


@pytest.mark.parametrize("algo", ["sac", "dreamer"])
def test_a_run_stopped_by_its_time_budget_is_reproduced_by_its_step_count(tmp_path, algo):
    # What a sweep's report gives to reproduce a wall-clock-budgeted trial: the same command with the
    # env steps it reached as total_steps and no time budget.
    budget = 0.02 if algo == "sac" else 0.05  # minutes: stops mid-run on any machine this side of 10x
    timed = train(tiny(tmp_path / "timed", algo, "primitives", total=10_000, max_minutes=budget))
    reached = int(rows(timed)[-1]["env_steps"])
    assert 0 < reached < 10_000
    again = train(tiny(tmp_path / "again", algo, "primitives", total=reached))
    assert without_wall_clock(rows(again)) == without_wall_clock(rows(timed))


def test_cli_resume_without_total_steps_keeps_the_saved_target(tmp_path):
    run = train(tiny(tmp_path / "t", "sac", "primitives", total=40, max_minutes=1e-6))
    assert int(rows(run)[-1]["env_steps"]) < 40
    assert main(["train", "--run-dir", str(run), "--resume", "--max-minutes", "0.5", "--no-progress"]) == 0
    assert int(rows(run)[-1]["env_steps"]) == 40  # not the CLI's default 20,000
    assert json.loads((run / "config.json").read_text())["config"]["total_steps"] == 40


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


@pytest.mark.parametrize("algo", ["sac", pytest.param("dreamer", marks=pytest.mark.slow)])  # CI: SAC only
def test_resume_equals_uninterrupted_where_every_reset_draws_a_new_placement(tmp_path, algo):
    # robosuite draws each episode's cube from one generator: a checkpoint must carry it, and a resumed
    # run must not re-seed it (SB3's load would), or the resumed episodes replay the first placements.
    pytest.importorskip("robosuite")
    kw = {"task": "robosuite-lift", "horizon": 10}
    full = train(tiny(tmp_path / "full", algo, "raw", total=40, **kw))
    part = train(tiny(tmp_path / "part", algo, "raw", total=20, **kw))
    train(tiny(tmp_path / "part", algo, "raw", total=40, resume=True, **kw))
    assert without_wall_clock(rows(full)) == without_wall_clock(rows(part))
    import torch

    if algo == "dreamer":
        a = torch.load(full / "checkpoints" / "step_40" / "agent.pt", weights_only=False)["params"]
        b = torch.load(part / "checkpoints" / "step_40" / "agent.pt", weights_only=False)["params"]
        assert all(torch.equal(a[k], b[k]) for k in a)
        import pickle

        with open(full / "checkpoints" / "step_40" / "replay.pkl", "rb") as f:
            episodes = pickle.load(f).episodes
        # Two collection envs, two rounds: each episode from a placement of its own (one stream per env).
        assert len(episodes) == 4 and len({e["obs"][0].tobytes() for e in episodes}) == 4
        return
    from raps.agents.sb3.models import algo_class

    a, b = (
        algo_class(algo).load(r / "checkpoints" / "step_40" / "model.zip", device="cpu") for r in (full, part)
    )
    assert all(
        torch.equal(x, y) for x, y in zip(a.policy.state_dict().values(), b.policy.state_dict().values())
    )
    # The replayed observations themselves: the cube's start differs between the episodes.
    a.load_replay_buffer(full / "checkpoints" / "step_40" / "replay_buffer.pkl")
    buffer = a.replay_buffer.observations[:40, 0]
    assert len({o.tobytes() for o in buffer[::10]}) == 4  # the four episodes' first observations


def test_a_resume_cannot_add_a_budget_the_run_never_had_nor_continue_a_directory_without_a_run(tmp_path):
    run = train(tiny(tmp_path / "r", "sac", "primitives", total=20))
    with pytest.raises(ValueError, match="--max-minutes 5.0: the run was started without that budget"):
        train(tiny(tmp_path / "r", "sac", "primitives", total=40, max_minutes=5.0, resume=True))
    with pytest.raises(ValueError, match="--max-cpu-minutes 5.0: the run was started without"):
        train(tiny(tmp_path / "r", "sac", "primitives", total=40, max_cpu_minutes=5.0, resume=True))
    assert int(rows(run)[-1]["env_steps"]) == 20  # nothing ran
    other = tmp_path / "notes"
    other.mkdir()
    (other / "mine.txt").write_text("a user's file")
    with pytest.raises(ValueError, match="holds no config.json"):
        train(tiny(other, "sac", "primitives", total=20, resume=True))
    assert [p.name for p in other.iterdir()] == ["mine.txt"]


def test_a_checkpoint_inside_an_episode_says_so_and_its_resume_warns(tmp_path, monkeypatch, capsys):
    """An episode cut short by a diverged simulation moves the later episode ends off the checkpoint
    steps: those checkpoints record it, and resuming from one warns that it is not exact."""
    from raps.env import RapsEnv
    from raps.runs.checkpoints import read_counters

    warnings = RapsEnv._qacc_warnings
    fired = []

    def diverge_once(self):  # the training env's 2nd step of its 2nd episode (env step 7) diverges
        if not fired and self._t == 2 and getattr(self, "_episodes_seen", 0) == 2:
            fired.append(self)
            return 10**6
        return warnings(self)

    reset = RapsEnv.reset

    def counting_reset(self, *args, **kwargs):
        self._episodes_seen = getattr(self, "_episodes_seen", 0) + 1
        return reset(self, *args, **kwargs)

    monkeypatch.setattr(RapsEnv, "_qacc_warnings", diverge_once)
    monkeypatch.setattr(RapsEnv, "reset", counting_reset)
    run = train(tiny(tmp_path / "run", "sac", "primitives", total=40))
    assert len(fired) == 1
    # Episodes now end at env steps 5, 7, 12, 17, 22, ...: both checkpoints fall inside one.
    assert [read_counters(run / "checkpoints" / f"step_{n}")["mid_episode"] for n in (20, 40)] == [True, True]
    monkeypatch.undo()
    capsys.readouterr()
    train(tiny(tmp_path / "run", "sac", "primitives", total=60, resume=True))
    assert "fell inside an episode" in capsys.readouterr().err
    clean = train(tiny(tmp_path / "clean", "sac", "primitives", total=20))
    assert read_counters(clean / "checkpoints" / "step_20")["mid_episode"] is False
