"""One evaluation protocol per comparison and CPU-time budgets (issue 26, items 3 and 4): `eval_count`
evaluations at the same fractions of every run's budget (env steps or CPU time), seeded evaluation
starts shared by every run, `max_cpu_minutes` (it stops a run; resume after it is exact) and the
cpu_time / cpu_share columns of metrics.csv."""

import dataclasses
import json

import numpy as np
import pytest
from tiny_run import rows, tiny

from raps.agents.common import eval_start_offsets
from raps.runs import RunRecorder, Schedule, read_counters
from raps.runs import recorder as recorder_module
from raps.train import TrainConfig, train, validate


def evaluated(metrics: list[dict]) -> list[dict]:
    return [r for r in metrics if r["eval_success"] != ""]


# ---- the grid on its own ---------------------------------------------------------------------------


def test_schedule_puts_n_evaluations_on_the_budget_grid():
    steps = Schedule(10, 20, 20, unit=5, eval_count=3, eval_clock="env_steps", eval_budget=50)
    due = [s for s in range(5, 55, 5) if steps.eval_due(s, s - 5)]
    assert due == [20, 35, 50]  # the first boundary at or past 50/3, 100/3 and 50 env steps

    time = Schedule(10, 20, 20, unit=5, eval_count=4, eval_clock="cpu_time", eval_budget=4.0)
    clocks = [0.4, 0.9, 1.2, 2.1, 2.2, 3.5, 4.0, 4.5]
    due = [c for before, c in zip([0.0, *clocks], clocks) if time.eval_due(0, 0, c, before)]
    assert due == [1.2, 2.1, 3.5, 4.0]  # every 1 s of the 4 s budget, eval_every ignored
    # Two points passed between boundaries give one evaluation, not two.
    assert time.eval_due(0, 0, 2.5, 0.5) and not time.eval_due(0, 0, 2.9, 2.5)

    plain = Schedule(10, 20, 20, unit=5)  # no eval_count: every eval_every env steps, as before
    assert [s for s in range(5, 55, 5) if plain.eval_due(s, s - 5)] == [20, 40]


class Learner:
    def __init__(self):
        self.evaluations = 0

    def evaluate(self):
        self.evaluations += 1
        return {"return_mean": 0.0, "success": 0.0, "usage": {}, "unique_per_episode": 1.0}

    def updates(self):
        return 0

    def save_checkpoint(self, path):
        (path / "weights").write_text("w")
        return {}

    def save_policy(self, path):
        pass


class Scalars:
    def record(self, key, value):
        pass

    def dump(self, step):
        pass


def test_cpu_grid_budget_and_resume_on_a_fake_cpu_clock(tmp_path, monkeypatch):
    # The process's CPU seconds are a counter the test advances: 2 CPUs held, so 1 s of process CPU is
    # 0.5 s of CPU time. Budget 4 s (per CPU held), 4 evaluations: at 1, 2, 3 and 4 s.
    cpu = {"s": 100.0}
    monkeypatch.setattr(recorder_module, "process_cpu_seconds", lambda: cpu["s"])
    schedule = Schedule(5, 10**6, 15, unit=5, eval_count=4, eval_clock="cpu_time", eval_budget=4.0)

    def recorder(counters=None):
        learner = Learner()
        rec = RunRecorder(
            tmp_path,
            ["grasp"],
            schedule,
            learner,
            Scalars(),
            counters=counters,
            max_cpu_minutes=4 / 60,
            cpus=2,
        )
        return rec, learner

    rec, learner = recorder()
    evaluations = []
    for step in range(5, 20, 5):  # process CPU 101.5, 103, 104.5: CPU time 0.75, 1.5, 2.25
        cpu["s"] += 1.5
        rec.boundary(step, since=step - 5)
        evaluations.append(learner.evaluations)
    assert evaluations == [0, 1, 2] and not rec.out_of_time()
    assert rec.cpu_time() == pytest.approx(2.25)
    counters = read_counters(tmp_path / "checkpoints" / "step_15")
    assert counters["cpu_time"] == pytest.approx(2.25) and counters["cpus"] == 2

    # Resumed in a new process (another CPU count): CPU time and the grid go on from the checkpoint.
    cpu["s"] = 7.0
    again, learner = recorder(counters)
    assert again.cpu_time() == pytest.approx(2.25)
    cpu["s"] += 1.0  # 2.75: no point of the grid passed since the checkpoint
    again.boundary(20, since=15)
    cpu["s"] += 1.0  # 3.25: past 3 s
    again.boundary(25, since=20)
    assert learner.evaluations == 1 and not again.out_of_time()
    cpu["s"] += 2.0  # 4.25: past the budget
    assert again.out_of_time()
    shares = [float(r["cpu_share"]) for r in rows(tmp_path) if r["cpu_share"] != ""]
    assert all(s > 0 for s in shares)


# ---- evaluation starts -----------------------------------------------------------------------------


def test_eval_start_offsets_are_shared_by_every_run_and_differ_across_episodes():
    a = TrainConfig(eval_starts="offsets")
    b = TrainConfig(eval_starts="offsets", seed=3, algo="dreamer", control="raw", task="kitchen-microwave")
    starts = eval_start_offsets(a, 5)
    np.testing.assert_array_equal(np.stack(starts), np.stack(eval_start_offsets(b, 5)))
    assert len({tuple(o) for o in starts}) == 5  # every episode its own start
    assert all(o.shape == (3,) and np.all(np.abs(o) <= a.eval_start_radius) for o in starts)
    # Episode i's offset does not depend on how many episodes an evaluation has.
    np.testing.assert_array_equal(np.stack(eval_start_offsets(a, 2)), np.stack(starts[:2]))
    wider = eval_start_offsets(dataclasses.replace(a, eval_start_radius=0.06), 5)
    np.testing.assert_allclose(np.stack(wider), 2 * np.stack(starts))
    assert eval_start_offsets(TrainConfig(), 5) is None  # eval_starts="reset": the paper's protocol


class FirstObservations:
    """A stand-in SB3 model: records the observation each episode starts from, acts with zeros."""

    def __init__(self, action_dim):
        self.action_dim, self.starts, self.fresh = action_dim, [], True

    def predict(self, obs, deterministic):
        if self.fresh:
            self.starts.append(np.array(obs[0]))
        self.fresh = False
        return np.zeros((1, self.action_dim), np.float32), None


def test_evaluation_episodes_start_from_the_offsets(tmp_path):
    from raps.agents.sb3 import trainer
    from raps.train import derive

    cfg = dataclasses.replace(
        tiny(tmp_path / "r", "sac", "primitives", eval_starts="offsets"), eval_episodes=3
    )
    venv = trainer.make_vec_env(cfg, derive(cfg), 1, cfg.seed)
    model = FirstObservations(venv.action_space.shape[0])
    starts = eval_start_offsets(cfg, 3)

    def first_observations(offsets):
        model.starts = []
        for i in range(3):  # one episode at a time, to note where each starts
            model.fresh = True
            trainer.evaluate(model, venv, 1, starts=None if offsets is None else offsets[i : i + 1])
        return np.stack(model.starts)

    moved, again, plain = first_observations(starts), first_observations(starts), first_observations(None)
    venv.close()
    np.testing.assert_array_equal(moved, again)  # every evaluation starts its episodes alike
    hands = moved[:, :3]  # Meta-World's state starts with the hand position
    assert len({tuple(h) for h in np.round(hands, 6)}) == 3
    assert np.all(np.abs(hands - plain[:, :3]) > 0) and np.all(np.abs(hands - plain[:, :3]) < 0.05)
    np.testing.assert_array_equal(plain[0], plain[1])  # the task's own reset: one start


# ---- validation ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [
        ("eval_count", 0, "a positive integer"),
        ("eval_count", 2.5, "a positive integer"),
        ("eval_starts", "random", r"\['reset', 'offsets'\]"),
        ("eval_start_radius", 0.0, r"\(0, 0.5\]"),
        ("max_cpu_minutes", -1.0, "positive number of CPU minutes"),
        ("max_cpu_minutes", float("inf"), "positive number of CPU minutes"),
    ],
)
def test_protocol_fields_are_validated(field, value, allowed):
    with pytest.raises(ValueError, match=f"{field}.*{value!r}.*{allowed}|{field}.*{allowed}.*{value!r}"):
        validate(TrainConfig(**{field: value}))


# ---- training runs ---------------------------------------------------------------------------------


@pytest.mark.train_smoke
@pytest.mark.parametrize(
    ("algo", "expected"),
    # Points at 50/3, 100/3, 50 env steps; boundaries every 5 (SAC), 20 (PPO: 2 envs x 10-step rollouts,
    # its 50 steps rounded up to 60) and 10 (Dreamer: an episode in each of 2 envs).
    [("sac", [20, 35, 50]), ("ppo", [20, 40, 60]), ("dreamer", [20, 40, 50])],
)
def test_eval_count_on_a_step_budget(tmp_path, algo, expected):
    run = train(tiny(tmp_path / algo, algo, "primitives", total=50, eval_count=3, eval_starts="offsets"))
    metrics = rows(run)
    assert [int(r["env_steps"]) for r in evaluated(metrics)] == expected
    config = json.loads((run / "config.json").read_text())["config"]
    assert (config["eval_count"], config["eval_starts"], config["eval_start_radius"]) == (3, "offsets", 0.03)
    # CPU time: cumulative, per CPU held; CPU share: per logging interval, at most the CPUs held.
    cpu = [float(r["cpu_time"]) for r in metrics]
    assert cpu[0] > 0 and cpu == sorted(cpu)
    assert all(0 < float(r["cpu_share"]) <= 1.25 for r in metrics)
    counters = read_counters(sorted((run / "checkpoints").iterdir())[-1])
    assert counters["cpus"] >= 1 and counters["cpu_time"] >= cpu[-1] - 1e-3


@pytest.mark.train_smoke
def test_eval_count_on_a_cpu_budget(tmp_path):
    budget = 2.4  # CPU seconds per CPU held: 3 evaluations, at 0.8, 1.6 and 2.4 s
    cfg = tiny(
        tmp_path / "cpu", "sac", "primitives", total=100_000, eval_count=3, max_cpu_minutes=budget / 60
    )
    run = train(dataclasses.replace(cfg, log_every=5))  # a row at every boundary
    metrics = rows(run)
    cpu = [float(r["cpu_time"]) for r in metrics]
    evals = [i for i, r in enumerate(metrics) if r["eval_success"] != ""]
    assert len(evals) == 3 and evals[-1] == len(metrics) - 1  # the last one is the final evaluation
    slack = 0.05  # a row's CPU time is read after its evaluation and write, its boundary's before them
    for k, i in enumerate(evals[:2], start=1):
        assert cpu[i] >= k * budget / 3 > cpu[i - 1] - slack
    assert cpu[-1] > budget > cpu[-2] - slack and int(metrics[-1]["env_steps"]) < 100_000


@pytest.mark.train_smoke
def test_max_cpu_minutes_stops_a_run_and_resume_after_it_is_exact(tmp_path):
    full = train(tiny(tmp_path / "full", "sac", "primitives", total=40))
    part = train(tiny(tmp_path / "part", "sac", "primitives", total=40, max_cpu_minutes=1e-6))
    assert [int(r["env_steps"]) for r in rows(part)] == [5]  # stopped at the first episode boundary
    stopped = read_counters(part / "checkpoints" / "step_5")
    assert stopped["cpu_time"] > 0
    train(tiny(tmp_path / "part", "sac", "primitives", total=40, max_cpu_minutes=10.0, resume=True))
    assert json.loads((part / "config.json").read_text())["config"]["max_cpu_minutes"] == 10.0
    resumed = rows(part)
    assert float(resumed[1]["cpu_time"]) > stopped["cpu_time"]  # the budget goes on from the checkpoint
    # Everything but the clocks and the training window that the stop cut (its row at step 5) matches.
    keep = [c for c in rows(full)[0] if c in ("env_steps", "updates", "low_level_steps") or "eval" in c]
    keep += [c for c in rows(full)[0] if c.startswith("usage_")]
    assert [[r[c] for c in keep] for r in rows(full)] == [[r[c] for c in keep] for r in resumed[1:]]
    import torch

    from raps.agents.sb3.models import algo_class

    a = algo_class("sac").load(full / "checkpoints" / "step_40" / "model.zip", device="cpu")
    b = algo_class("sac").load(part / "checkpoints" / "step_40" / "model.zip", device="cpu")
    for (ka, va), (kb, vb) in zip(a.policy.state_dict().items(), b.policy.state_dict().items()):
        assert ka == kb and torch.equal(va, vb), ka
