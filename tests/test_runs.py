"""The run layer (`raps.runs`) on its own: run directories, the config's JSON round trip, checkpoints,
metrics.csv and the run recorder both trainers share; and the one-way imports of the training layers."""

import ast
import csv
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest

from raps.runs import (
    RunRecorder,
    Schedule,
    config_from_json,
    config_to_json,
    drop_superseded,
    latest_checkpoint,
    prepare_run_dir,
    read_counters,
    write_checkpoint,
)
from raps.runs.directory import from_json, to_json

RAPS = Path(__file__).resolve().parents[1] / "raps"


def test_run_dir_is_created_kept_for_resume_and_moved_aside_for_force(tmp_path):
    run = prepare_run_dir(tmp_path / "r", resume=False, force=False)
    assert run.is_dir()
    (run / "metrics.csv").write_text("old")
    with pytest.raises(ValueError, match="already exists; pass --resume .* or --force"):
        prepare_run_dir(run, resume=False, force=False)
    assert (
        prepare_run_dir(run, resume=True, force=False) == run and (run / "metrics.csv").read_text() == "old"
    )
    prepare_run_dir(run, resume=False, force=True)
    assert run.is_dir() and not any(run.iterdir())
    (aside,) = tmp_path.glob("r.old-*")
    assert (aside / "metrics.csv").read_text() == "old"
    with pytest.raises(ValueError, match="has no run to continue"):
        prepare_run_dir(tmp_path / "missing", resume=True, force=False)


@dataclasses.dataclass
class Inner:
    net_arch: tuple[int, ...] = (8, 8)
    gamma: float | None = None
    added_later: str = "new"

    @classmethod
    def legacy_defaults(cls, saved: dict) -> dict:
        return {"added_later": "old:" + str(saved.get("gamma"))}


@dataclasses.dataclass
class Outer:
    run_dir: Path | None = None
    names: tuple[str, ...] | None = None
    pair: tuple[int, str] = (1, "a")
    inner: Inner = dataclasses.field(default_factory=Inner)
    plain_added_later: int = 3


def test_config_round_trip_rebuilds_nested_dataclasses_tuples_and_paths():
    cfg = Outer(run_dir=Path("runs/x"), names=("grasp", "lift"), pair=(2, "b"), inner=Inner((4,), 0.5, "set"))
    data = to_json(cfg)
    assert data == json.loads(json.dumps(data))  # plain JSON
    assert data["run_dir"] == "runs/x" and data["inner"]["net_arch"] == [4]
    assert from_json(Outer, data) == cfg
    assert from_json(Outer, to_json(Outer())) == Outer()


def test_fields_added_later_load_as_old_runs_had_them():
    old = {"run_dir": None, "names": None, "pair": [1, "a"], "inner": {"net_arch": [8], "gamma": 0.9}}
    loaded = from_json(Outer, old)
    assert loaded.inner.added_later == "old:0.9"  # the class's legacy value, not its default
    assert loaded.plain_added_later == 3  # no legacy value: the default
    assert from_json(Outer, {"inner": {"added_later": "kept"}}).inner.added_later == "kept"
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['typo'\]; its fields are \["):
        from_json(Outer, {"inner": {"typo": 1}})


def test_train_config_round_trip():
    from raps.agents.config import Derived, TrainConfig
    from raps.agents.sb3.config import SACConfig

    cfg = TrainConfig(
        run_dir=Path("runs/a"), primitive_set=("grasp", "lift"), sac=SACConfig(net_arch=(64,), her=True)
    )
    derived = Derived(horizon=5, gamma=0.8, image_size=64, n_envs=1, quantum=5, device="cpu")
    data = json.loads(json.dumps(config_to_json(cfg, derived)))
    assert data["derived"]["quantum"] == 5
    assert config_from_json(data, TrainConfig) == cfg


def test_latest_checkpoint_is_the_last_complete_one(tmp_path):
    order = []

    def files(path):
        order.append(("files", (path / "counters.json").exists()))
        (path / "model.bin").write_text("weights")
        return {"extra": 1}

    for step in (5, 20):
        write_checkpoint(tmp_path, step, files, {"step": step})
    assert order == [("files", False)] * 2  # the counters come after the algorithm's files
    (tmp_path / "checkpoints" / "step_100").mkdir()  # interrupted: no counters, not a resume point
    assert latest_checkpoint(tmp_path).name == "step_20"  # by step number, not by name
    assert read_counters(latest_checkpoint(tmp_path)) == {"step": 20, "extra": 1}
    assert latest_checkpoint(tmp_path / "nothing") is None


def test_schedule_rounds_periods_to_whole_units():
    # SB3: boundaries every quantum (10), periods rounded to quanta: due exactly at multiples of 30.
    sb3 = Schedule(log_every=25, eval_every=25, checkpoint_every=25, unit=10)
    assert [s for s in range(10, 100, 10) if sb3.due(25, s, s - 10)] == [30, 60, 90]
    # Dreamer: rounds of 10 steps, periods rounded to episodes (5): due when a round crossed 25, 50, 75.
    dreamer = Schedule(log_every=25, eval_every=25, checkpoint_every=25, unit=5)
    assert [s for s in range(10, 100, 10) if dreamer.due(25, s, s - 10)] == [30, 50, 80]
    assert dreamer.due(1, 10, 5)  # a period below one unit is one unit


class FakeLearner:
    def __init__(self, returns):
        self.returns, self.evaluations, self.saved = list(returns), 0, []

    def evaluate(self):
        self.evaluations += 1
        ret = self.returns.pop(0)
        return {
            "return_mean": ret,
            "success": float(ret > 1),
            "usage": {"grasp": 2},
            "unique_per_episode": 1.0,
        }

    def updates(self):
        return 7

    def save_checkpoint(self, path):
        (path / "weights").write_text("w")
        return {"mine": True}

    def save_policy(self, path):
        (path / "model.zip").write_text(f"policy after {self.evaluations} evaluations")
        self.saved.append(self.evaluations)


class Scalars:
    def __init__(self):
        self.dumped = []
        self.pending = {}

    def record(self, key, value):
        self.pending[key] = value

    def dump(self, step):
        self.dumped.append((step, self.pending))
        self.pending = {}


def _recorder(run, learner, counters=None, keep_best=True):
    schedule = Schedule(log_every=10, eval_every=20, checkpoint_every=20, unit=10)
    return RunRecorder(
        run, ["grasp", "lift"], schedule, learner, Scalars(), counters=counters, keep_best=keep_best
    )


def _rows(run):
    with open(run / "metrics.csv") as f:
        return list(csv.DictReader(f))


def test_recorder_writes_rows_evaluates_checkpoints_and_keeps_the_best(tmp_path):
    learner = FakeLearner([1.0, 3.0, 2.0])
    rec = _recorder(tmp_path, learner)
    for step in (10, 20, 30, 40):
        rec.add_steps(50, ["grasp"] * 5 + ["lift"] * 5)
        rec.end_episode(1.0, step == 20)
        rec.boundary(step, since=step - 10, final=False)
    rec.boundary(40, since=30, final=True)  # already handled: nothing happens twice
    rec.add_steps(50, ["lift"] * 10)
    rec.boundary(50, since=40, final=True)  # the last boundary: evaluation, row and checkpoint forced
    rows = _rows(tmp_path)
    assert [int(r["env_steps"]) for r in rows] == [10, 20, 30, 40, 50]
    assert [r["eval_return"] for r in rows] == ["", "1.0", "", "3.0", "2.0"]
    assert rows[1]["train_success"] == "1.0" and rows[2]["train_success"] == "0.0"
    assert rows[-1]["train_return"] == "" and rows[-1]["usage_lift"] == "30"  # no episode ended since
    assert rows[1]["eval_usage_grasp"] == "2" and rows[2]["eval_usage_grasp"] == ""
    assert {r["updates"] for r in rows} == {"7"} and rows[-1]["low_level_steps"] == "250"
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["step_20", "step_40", "step_50"]
    counters = read_counters(tmp_path / "checkpoints" / "step_40")
    assert counters["mine"] is True and counters["usage"] == {"grasp": 20, "lift": 20}
    assert counters["best"]["step"] == 40 and counters["episodes"] == 4
    assert learner.saved == [1, 2]  # the better evaluations only
    assert json.loads((tmp_path / "best" / "eval.json").read_text())["return_mean"] == 3.0
    steps, scalars = rec.scalars.dumped[-1]
    assert steps == 50 and scalars["charts/steps_per_second"] > 0 and scalars["charts/low_level_steps"] == 250
    assert "charts/eval_return" in scalars and "eval_usage/grasp" in scalars

    # A recorder resumed from step 20 keeps its counts, drops later rows and skips the boundary it starts at.
    resumed = _recorder(
        tmp_path, FakeLearner([0.5]), counters=read_counters(tmp_path / "checkpoints" / "step_20")
    )
    assert [r["env_steps"] for r in _rows(tmp_path)] == ["10", "20"]
    resumed.boundary(20, since=10)
    resumed.add_steps(50, ["grasp"] * 10)
    resumed.boundary(30, since=20)
    assert _rows(tmp_path)[-1]["usage_grasp"] == "20" and resumed.best["return_mean"] == 3.0


class BufferedLearner(FakeLearner):
    resume_files = ("buffer.pkl",)

    def save_checkpoint(self, path):
        (path / "buffer.pkl").write_text("transitions")
        return super().save_checkpoint(path)


def test_only_the_latest_checkpoint_keeps_the_replay_buffer(tmp_path):
    rec = _recorder(tmp_path, BufferedLearner([1.0, 2.0, 3.0]), keep_best=False)
    for step in (20, 40, 60):
        rec.add_steps(50, ["grasp"] * 10)
        rec.boundary(step, since=step - 20)
    ckpts = [tmp_path / "checkpoints" / f"step_{n}" for n in (20, 40, 60)]
    assert [(c / "buffer.pkl").exists() for c in ckpts] == [False, False, True]
    assert all((c / "weights").exists() and (c / "counters.json").exists() for c in ckpts)


def test_drop_superseded_leaves_incomplete_and_later_checkpoints_alone(tmp_path):
    def ckpt(step, complete=True):
        path = tmp_path / "checkpoints" / f"step_{step}"
        path.mkdir(parents=True)
        (path / "buffer.pkl").write_text("b")
        if complete:
            (path / "counters.json").write_text("{}")
        return path

    old, broken, latest, later = ckpt(10), ckpt(15, complete=False), ckpt(20), ckpt(30, complete=False)
    assert drop_superseded(tmp_path, later, ("buffer.pkl",)) == []  # an interrupted write deletes nothing
    assert drop_superseded(tmp_path, latest, ("buffer.pkl",)) == [old / "buffer.pkl"]
    assert [(c / "buffer.pkl").exists() for c in (old, broken, latest, later)] == [False, True, True, True]


def test_recorder_without_best_policy_and_its_time_budget(tmp_path):
    learner = FakeLearner([5.0])
    rec = _recorder(tmp_path, learner, keep_best=False)
    rec.boundary(20, since=10)
    assert learner.evaluations == 1 and learner.saved == [] and not (tmp_path / "best").exists()
    assert not rec.out_of_time()
    rec.max_minutes = 0.0
    assert rec.out_of_time()


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_imports_run_one_way():
    """runs -> agents -> train: the run layer imports no agent or trainer, the agents never raps.train."""
    for path in (RAPS / "runs").rglob("*.py"):
        bad = {m for m in _imports(path) if m.startswith(("raps.agents", "raps.train"))}
        assert not bad, f"{path} imports {bad}"
    for path in (RAPS / "agents").rglob("*.py"):
        bad = {m for m in _imports(path) if m == "raps.train" or m.startswith("raps.train.")}
        assert not bad, f"{path} imports {bad}"


def test_configs_import_without_torch():
    # Nor Meta-World's 50 env modules: `import raps` lists task names from data (see benchmarks: import time).
    code = (
        "import sys, raps.train, raps.agents.sb3, raps.agents.sb3.options, raps.runs\n"
        "cfg = raps.train.TrainConfig()\n"
        "heavy = ('torch', 'stable_baselines3', 'tensorboard', 'metaworld', 'robosuite', 'ray', 'scipy')\n"
        "print(sorted(m for m in heavy if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
