"""`raps sweep` end to end on Ray Tune (tiny budgets, state observations, Meta-World): the tables equal the
trials' own metrics.csv, a two-node cluster runs trials on both nodes, a driver killed with SIGKILL
resumes to the same results without rerunning a finished trial, a failing trial is reported with its
error while the others finish, and bad input fails before anything is written."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from raps.bench.common import machine

pytestmark = pytest.mark.xdist_group("ray")  # one worker runs every Ray test, one after another

pytest.importorskip("ray")
pytest.importorskip("yaml")

from raps.sweep.results import VOLATILE_COLUMNS  # noqa: E402

# A metrics row, an evaluation and a checkpoint every 10 env steps: raw trials (horizon 10) end at 20,
# primitive ones at 40.
TINY_BASE = """
base:
  algo: sac
  obs: state
  total_steps: 20
  log_every: 10
  eval_every: 10
  eval_episodes: 1
  checkpoint_every: 10
  video: false
  device: cpu
  sac.learning_starts: 5
  sac.batch_size: 8
  sac.buffer_size: 200
  sac.net_arch: [16, 16]
"""
TINY = f"""
name: tiny
{TINY_BASE}
grid:
  task: [metaworld-reach]
  control: [primitives, raw]
  seed: [0, 1]
when:
  - if: {{control: raw}}
    set: {{horizon: 10}}
  - if: {{control: primitives}}
    set: {{total_steps: 40}}
claims:
  - claim: primitives beat raw actions in final success
    left: {{control: primitives}}
    op: ">"
    right: {{control: raw}}
scales:
  cpu: {{}}
  full: {{}}
"""
FAILING = f"""
name: failing
{TINY_BASE}
grid:
  task: [metaworld-drawer-close]
  seed: [0, 1, 2]
max_failures: 1
scales:
  cpu: {{}}
  full: {{}}
"""
# Loaded by every Python started with the hook directory on PYTHONPATH: `raps train --seed 2` raises
# after its first metrics row (mid-run, after a checkpoint), on every attempt.
HOOK = """
import os, sys
if sys.argv[:2] == ["-m", "train"] and "--seed" in sys.argv:
    if sys.argv[sys.argv.index("--seed") + 1] == os.environ.get("RAPS_TEST_FAIL_SEED"):
        import raps.train

        _append = raps.train.MetricsLog.append

        def append(self, row):
            if int(row["env_steps"]) > 10:
                raise RuntimeError("injected failure for the sweep test")
            _append(self, row)

        raps.train.MetricsLog.append = append
"""


# Holds the first launch of the metaworld-reach primitives seed-0 trial before it logs env step 30 (its
# checkpoint at 20 is complete by then) and marks it in RAPS_TEST_HOLD_DIR, so that the test kills the
# driver while the trial is certainly mid-run, however fast this machine is. Resumed launches never hold.
HOLD_HOOK = """
import os, sys
from pathlib import Path
argv = sys.argv
if argv[:2] == ["-m", "train"] and "--resume" not in argv and "--run-dir" in argv:
    run = Path(argv[argv.index("--run-dir") + 1])
    if run.name.startswith("metaworld-reach_primitives_s0_"):
        import time
        import raps.train

        _append = raps.train.MetricsLog.append

        def append(self, row):
            if int(row["env_steps"]) >= 30:
                (Path(os.environ["RAPS_TEST_HOLD_DIR"]) / run.name).touch()
                time.sleep(600)
            _append(self, row)

        raps.train.MetricsLog.append = append
"""


def _sweep_cmd(file: Path, storage: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "raps.cli", "sweep", str(file), "--storage", str(storage), *extra]


def _env(**extra) -> dict:
    return {**os.environ, "MUJOCO_GL": "egl", **extra}


@pytest.fixture(scope="module")
def tiny_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("exp") / "tiny.yaml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def uninterrupted(tiny_file, tmp_path_factory) -> Path:
    storage = tmp_path_factory.mktemp("uninterrupted")
    proc = subprocess.run(
        _sweep_cmd(tiny_file, storage, "--max-concurrent", "2"),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=400,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return storage / "tiny-cpu"


def _rows(path: Path, drop=()) -> list[dict]:
    with open(path) as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


def _trial(directory: Path, tid: str) -> dict:
    return json.loads((directory / "trials" / tid / "trial.json").read_text())


def test_sweep_tables_and_report_equal_the_trials_own_metrics(uninterrupted):
    sweep = json.loads((uninterrupted / "sweep.json").read_text())
    assert len(sweep["trials"]) == 4
    results = _rows(uninterrupted / "results.csv")
    assert {r["status"] for r in results} == {"done"}
    for tid, spec in sweep["trials"].items():
        own = _rows(uninterrupted / "runs" / tid / "metrics.csv")
        mine = [r for r in results if r["trial_id"] == tid]
        steps = 40 if spec["params"]["control"] == "primitives" else 20
        assert [int(r["env_steps"]) for r in own] == list(range(10, steps + 1, 10))
        assert [{k: r[k] for k in own[0]} for r in mine] == own  # every metric, wall-clock included
        assert all(r[axis] == str(spec["params"][axis]) for r in mine for axis in ("task", "control", "seed"))
        # Reported to Tune as logged: its own per-trial results hold the same rows.
        tune_rows = [json.loads(line) for line in (uninterrupted / "tune" / tid / "result.json").open()]
        assert [r["env_steps"] for r in tune_rows] == [float(r["env_steps"]) for r in own]
        assert tune_rows[-1]["eval_success"] == float(own[-1]["eval_success"])
        launches = _trial(uninterrupted, tid)["launches"]
        assert len(launches) == 1 and launches[0]["threads"] == 1 and launches[0]["node_id"]
        assert launches[0]["machine"] == machine()  # the CPU an exact rerun needs
    summary = _rows(uninterrupted / "summary.csv")
    assert len(summary) == 2 and {r["trials"] for r in summary} == {"2"}
    for cell in summary:
        members = {
            r["trial_id"] for r in results if (r["task"], r["control"]) == (cell["task"], cell["control"])
        }
        finals = [
            float(_rows(uninterrupted / "runs" / t / "metrics.csv")[-1]["eval_success"]) for t in members
        ]
        assert float(cell["final_success_mean"]) == pytest.approx(sum(finals) / len(finals))
    proc = subprocess.run(
        [sys.executable, "-m", "raps.cli", "report", str(uninterrupted)],
        env=_env(),
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    report = (uninterrupted / "report" / "REPORT.md").read_text()
    assert "| primitives beat raw actions in final success |" in report
    assert "raps sweep" in report and "--run-dir" in report and "Ray 2." in report
    for name in (
        "curves_env_steps",
        "curves_wall_time",
        "curves_updates",
        "final_success",
        "unique_primitives",
    ):
        assert (uninterrupted / "report" / f"{name}.png").stat().st_size > 1000


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}").exists() and "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()


# With tests/test_sweep_sigterm.py's two stopped sweeps, `make test-slow` (~1-2 min on 2 cores; CI keeps the
# resume of a sweep from its archive, and `raps train`'s own resume and SIGTERM tests).
@pytest.mark.slow
def test_driver_killed_mid_sweep_resumes_to_the_same_results(tiny_file, uninterrupted, tmp_path):
    directory = tmp_path / "tiny-cpu"
    hook, held = tmp_path / "hook", tmp_path / "held"
    hook.mkdir()
    held.mkdir()
    (hook / "sitecustomize.py").write_text(textwrap.dedent(HOLD_HOOK))
    path = os.pathsep.join(filter(None, [str(hook), os.environ.get("PYTHONPATH")]))
    driver = subprocess.Popen(
        _sweep_cmd(tiny_file, tmp_path, "--max-concurrent", "2"),
        env=_env(PYTHONPATH=path, RAPS_TEST_HOLD_DIR=str(held)),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )

    def state():
        done = {p.parent.name for p in directory.glob("trials/*/done.json")}
        latest = {}
        for p in directory.glob("runs/*/checkpoints/step_*/counters.json"):
            tid, step = p.parents[2].name, int(p.parent.name.split("_")[1])
            latest[tid] = max(step, latest.get(tid, 0))
        return done, {t: s for t, s in latest.items() if t not in done}

    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and driver.poll() is None:
        done, running = state()
        if len(done) >= 2 and any(held.iterdir()):
            break
        time.sleep(0.05)
    assert driver.poll() is None, "the sweep ended before the test could interrupt it"
    driver.send_signal(signal.SIGKILL)
    driver.wait()
    # The trials' raps train processes go with the driver (its local Ray takes its workers down).
    pids = [json.loads(p.read_text())["pid"] for p in directory.glob("trials/*/lock.json")]
    deadline = time.monotonic() + 60
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(p) for p in pids)
    done, interrupted = state()  # the last complete checkpoint of each interrupted trial
    assert done and any(step < 40 for step in interrupted.values()), interrupted
    proc = subprocess.run(
        _sweep_cmd(tiny_file, tmp_path, "--max-concurrent", "2", "--resume"),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=400,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert _rows(directory / "results.csv", VOLATILE_COLUMNS) == _rows(
        uninterrupted / "results.csv", VOLATILE_COLUMNS
    )
    for tid in done:  # finished before the kill: never launched again
        assert len(_trial(directory, tid)["launches"]) == 1
    for tid, step in interrupted.items():  # continued from its last checkpoint
        launches = _trial(directory, tid)["launches"]
        assert len(launches) == 2 and launches[1]["resume_from_step"] == step


@pytest.fixture(scope="module")
def cluster_sweep(tmp_path_factory):
    """A two-node Ray cluster (one CPU each) started here; a three-seed sweep on it, seed 2 failing."""
    from ray.cluster_utils import Cluster

    root = tmp_path_factory.mktemp("cluster")
    hook = root / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(textwrap.dedent(HOOK))
    (root / "failing.yaml").write_text(FAILING)
    saved = {k: os.environ.get(k) for k in ("PYTHONPATH", "RAPS_TEST_FAIL_SEED", "MUJOCO_GL")}
    # The nodes' workers inherit this environment (and with it the failure hook).
    os.environ.update(
        {
            "PYTHONPATH": os.pathsep.join(filter(None, [str(hook), saved["PYTHONPATH"]])),
            "RAPS_TEST_FAIL_SEED": "2",
        }
    )
    os.environ["MUJOCO_GL"] = "egl"
    cluster = Cluster(
        initialize_head=True,
        connect=False,
        head_node_args={"num_cpus": 1, "include_dashboard": False},
        enable_token_auth=False,
    )
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        nodes = {n.node_id for n in cluster.list_all_nodes()}
        proc = subprocess.run(
            _sweep_cmd(root / "failing.yaml", root / "store", "--address", cluster.address),
            env={k: v for k, v in os.environ.items() if k != "RAPS_TEST_FAIL_SEED"},
            capture_output=True,
            text=True,
            timeout=400,
        )
    finally:
        cluster.shutdown()
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    return proc, root / "store" / "failing-cpu", nodes


def test_sweep_on_a_two_node_cluster_runs_trials_on_both_nodes(cluster_sweep):
    proc, directory, nodes = cluster_sweep
    rows = [r for r in _rows(directory / "results.csv") if r["status"] == "done"]
    assert {r["seed"] for r in rows} == {"0", "1"}, proc.stdout[-3000:] + proc.stderr[-3000:]
    by_seed = {r["seed"]: r["node_id"] for r in rows}
    assert by_seed["0"] != by_seed["1"] and set(by_seed.values()) <= nodes
    invocation = json.loads((directory / "sweep.json").read_text())["invocations"][-1]
    assert len(invocation["cluster"]["nodes"]) == 2 and invocation["address"]


def test_a_failing_trial_is_reported_with_its_error_and_the_others_finish(cluster_sweep):
    proc, directory, _ = cluster_sweep
    assert proc.returncode == 1 and "injected failure for the sweep test" in proc.stderr
    rows = _rows(directory / "results.csv")
    failed = [r for r in rows if r["seed"] == "2"]
    assert failed and {r["status"] for r in failed} == {"failed"}
    assert "injected failure for the sweep test" in failed[0]["error"]
    assert [r["env_steps"] for r in failed] == ["10"]  # its metrics up to the failure are kept
    failures = json.loads((directory / "trials" / failed[0]["trial_id"] / "failures.json").read_text())
    assert len(failures) == 2  # the first attempt and one retry (max_failures: 1), resumed from step 10
    assert _trial(directory, failed[0]["trial_id"])["launches"][1]["resume_from_step"] == 10
    (cell,) = _rows(directory / "summary.csv")
    assert (cell["trials"], cell["failures"]) == ("3", "1")
    assert failed[0]["trial_id"] in cell["errors"] and "injected failure" in cell["errors"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_address_that_does_not_answer_fails_fast_and_writes_nothing(tiny_file, tmp_path):
    t0 = time.monotonic()
    proc = subprocess.run(
        _sweep_cmd(tiny_file, tmp_path / "store", "--address", f"127.0.0.1:{_free_port()}"),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "nothing answers at 127.0.0.1" in proc.stderr
    assert time.monotonic() - t0 < 60 and not (tmp_path / "store").exists()


def test_a_ray_that_cannot_start_fails_clearly_and_writes_nothing(tiny_file, tmp_path, monkeypatch):
    import ray

    from raps.sweep.experiment import load
    from raps.sweep.runner import SweepError, SweepOptions, run_sweep

    def broken(**_):
        raise RuntimeError("no shared memory")

    monkeypatch.setattr(ray, "init", broken)
    with pytest.raises(SweepError, match="could not start a local Ray: RuntimeError: no shared memory"):
        run_sweep(load(tiny_file, "cpu"), SweepOptions(storage=tmp_path / "store"))
    assert not (tmp_path / "store").exists()


def test_a_bad_experiment_file_is_rejected_before_any_trial_starts(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TINY.replace("sac.batch_size: 8", "sac.batch_sise: 8"))
    proc = subprocess.run(_sweep_cmd(bad, tmp_path / "store"), env=_env(), capture_output=True, text=True)
    assert proc.returncode == 2 and "unknown field 'sac.batch_sise'" in proc.stderr
    assert "'sac.batch_size'" in proc.stderr and not (tmp_path / "store").exists()


def test_resume_refuses_a_changed_experiment(tiny_file, uninterrupted, tmp_path):
    changed = tmp_path / "tiny.yaml"
    changed.write_text(TINY.replace("total_steps: 20", "total_steps: 30"))
    proc = subprocess.run(
        _sweep_cmd(changed, uninterrupted.parent, "--resume"), env=_env(), capture_output=True, text=True
    )
    assert proc.returncode == 2 and "the experiment changed since" in proc.stderr
    again = subprocess.run(
        _sweep_cmd(tiny_file, uninterrupted.parent), env=_env(), capture_output=True, text=True
    )
    assert again.returncode == 2 and "already exists; pass --resume" in again.stderr


def test_an_archive_holds_the_finished_trials_and_a_sweep_continued_from_it_reruns_none(
    tiny_file, uninterrupted, tmp_path
):
    out = tmp_path / "docs"
    proc = subprocess.run(
        [sys.executable, "-m", "raps.cli", "report", str(uninterrupted), "--out", str(out), "--archive"],
        env=_env(),
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    archive = out / "sweep"
    files = [p for p in archive.rglob("*") if p.is_file()]
    assert not any("checkpoints" in p.parts or p.suffix in (".pt", ".zip") for p in files)
    assert not any(str(uninterrupted.parent) in p.read_text() for p in files)  # no machine's paths
    launched = json.loads((uninterrupted / "sweep.json").read_text())["trials"]
    assert all(spec["cwd"] and Path(spec["cwd"]).is_dir() for spec in launched.values())
    archived = json.loads((archive / "sweep.json").read_text())["trials"]
    assert set(archived) == set(launched) and not any("cwd" in spec for spec in archived.values())
    assert _rows(archive / "results.csv") == _rows(uninterrupted / "results.csv")
    assert (out / "REPORT.md").exists() and str(uninterrupted.parent) not in (out / "REPORT.md").read_text()
    # Continued on "another machine": the archive copied into a new storage; nothing runs again.
    storage = tmp_path / "elsewhere"
    shutil.copytree(archive, storage / "tiny-cpu")
    proc = subprocess.run(
        _sweep_cmd(tiny_file, storage, "--resume"), env=_env(), capture_output=True, text=True, timeout=400
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    for tid in json.loads((storage / "tiny-cpu" / "sweep.json").read_text())["trials"]:
        assert len(_trial(storage / "tiny-cpu", tid)["launches"]) == 1
    assert _rows(storage / "tiny-cpu" / "results.csv") == _rows(uninterrupted / "results.csv")


def test_an_archive_keeps_a_runs_prior_as_given_without_the_machines_absolute_path(uninterrupted, tmp_path):
    from raps.sweep.archive import archive_sweep

    sweep = tmp_path / "sweeps" / uninterrupted.name
    shutil.copytree(uninterrupted, sweep)
    config_file = sorted((sweep / "runs").glob("*/config.json"))[0]
    config = json.loads(config_file.read_text())
    where = "/machine/only/launch/priors/parrot-kitchen-mixed"
    given = {"path": "priors/parrot-kitchen-mixed", "prior_json_sha256": "ab" * 32}
    config["prior"] = {**given, "absolute": where}
    config_file.write_text(json.dumps(config, indent=2))
    archive = archive_sweep(sweep, tmp_path / "docs")
    archived = json.loads((archive / "runs" / config_file.parent.name / "config.json").read_text())
    assert archived["prior"] == given
    assert archived["config"] == config["config"]
    assert not any(where in p.read_text() for p in archive.rglob("*") if p.is_file())


def test_an_archive_writes_an_absolute_experiment_file_from_its_experiments_folder(uninterrupted, tmp_path):
    # A sweep started as `raps sweep /checkout/experiments/x.yaml` (from another directory, as the
    # skill-priors sweep must be, where its priors are) kept the checkout's path in its archive.
    from raps.sweep.archive import archive_sweep

    sweep = tmp_path / "sweeps" / uninterrupted.name
    shutil.copytree(uninterrupted, sweep)
    record = json.loads((sweep / "sweep.json").read_text())
    where = "/machine/only/checkout/experiments/tiny.yaml"
    first = record["invocations"][0]["command"].split()
    record["invocations"][0]["command"] = " ".join([*first[:2], where, *first[3:]])
    record["invocations"].append({**record["invocations"][0], "command": "raps sweep /elsewhere/mine.yaml"})
    (sweep / "sweep.json").write_text(json.dumps(record))
    archive = archive_sweep(sweep, tmp_path / "docs")
    commands = [i["command"] for i in json.loads((archive / "sweep.json").read_text())["invocations"]]
    assert commands[0].split()[:3] == ["raps", "sweep", "experiments/tiny.yaml"]
    assert commands[0].split()[3:] == first[3:] and commands[1] == "raps sweep mine.yaml"
    assert not any("/machine/only" in p.read_text() for p in archive.rglob("*") if p.is_file())


def test_archiving_merges_into_an_earlier_archive_and_refuses_another_experiment(uninterrupted, tmp_path):
    from raps.sweep.archive import archive_sweep

    out = tmp_path / "docs"
    archive_sweep(uninterrupted, out)
    # A later sweep directory of the same experiment that lacks one finished trial (say it was laid anew
    # and has not rerun it yet): archiving it keeps the archived trial.
    partial = tmp_path / "partial" / "tiny-cpu"
    shutil.copytree(uninterrupted, partial, ignore=shutil.ignore_patterns("checkpoints", "tune"))
    dropped = sorted(p.parent.name for p in partial.glob("trials/*/done.json"))[0]
    (partial / "trials" / dropped / "done.json").unlink()
    archive_sweep(partial, out)
    assert (out / "sweep" / "trials" / dropped / "done.json").exists()
    assert _rows(out / "sweep" / "results.csv") == _rows(uninterrupted / "results.csv")
    other = tmp_path / "other" / "tiny-cpu"
    shutil.copytree(partial, other)
    sweep = json.loads((other / "sweep.json").read_text())
    sweep["fingerprint"] = "something else"
    sweep["trials"].pop(dropped)  # another grid (trial ids hash every setting)
    (other / "sweep.json").write_text(json.dumps(sweep))
    with pytest.raises(ValueError, match="is not an archive of this experiment"):
        archive_sweep(other, out)
    assert (out / "sweep" / "trials" / dropped / "done.json").exists()  # untouched


def test_trials_run_where_the_sweep_was_started(tmp_path):
    """Relative paths in an experiment file (a prior's directory) mean the same in a trial's raps train
    as where the sweep validated them: its processes run in the sweep's launch directory."""
    from raps.sweep.trial import launch_dir

    assert launch_dir({"cwd": str(tmp_path)}) == str(tmp_path)
    assert launch_dir({"cwd": str(tmp_path / "not-on-this-node")}) is None  # then Ray's working dir
    assert launch_dir({}) is None  # a sweep started before the launch directory was recorded
