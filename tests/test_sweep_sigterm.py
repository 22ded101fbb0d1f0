"""SIGTERM to a `raps sweep` driver (a SLURM job's end, a preempted node, `docker stop`), on a local Ray
and with --address on a cluster: every running trial's raps train checkpoints and exits, results.csv is
written, the driver exits 143 and says how to go on; `--resume` then continues the trials from those
checkpoints to the metrics of an uninterrupted sweep. A second SIGTERM ends the driver at once."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import textwrap
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.xdist_group("ray"), pytest.mark.train_smoke]  # with the other Ray tests

pytest.importorskip("ray")
pytest.importorskip("yaml")

from test_sweep import _alive, _env, _rows, _sweep_cmd, _trial  # noqa: E402

from raps.sweep.results import VOLATILE_COLUMNS  # noqa: E402
from raps.sweep.runner import STOPPED_EXIT_CODE  # noqa: E402

# Two trials at once; episodes of 10 decisions, metrics rows every 10 env steps, scheduled checkpoints at
# 20 and 40: a checkpoint at step 10 is the SIGTERM's.
EXPERIMENT = """
name: stop
base:
  algo: sac
  obs: state
  task: metaworld-reach
  horizon: 10
  total_steps: 40
  log_every: 10
  eval_every: 20
  eval_episodes: 1
  checkpoint_every: 20
  video: false
  device: cpu
  sac.learning_starts: 5
  sac.batch_size: 8
  sac.buffer_size: 200
  sac.net_arch: [16, 16]
grid:
  seed: [0, 1]
scales:
  cpu: {}
  full: {}
"""
# Loaded by every Python started with the hook directory on PYTHONPATH (the trials' raps train inherit
# it from the driver or from the cluster's nodes): a first launch marks RAPS_TEST_HELD/<trial> at its
# step-10 boundary and waits there until its SIGTERM arrives, so that the driver is certainly stopped
# mid-trial, however fast the machine is. The seed RAPS_TEST_DEAF_SEED keeps waiting after it (a
# trial that would take long to checkpoint). Resumed launches never wait.
HOOK = """
import os, sys
if sys.argv[:2] == ["-m", "train"] and "--resume" not in sys.argv and os.environ.get("RAPS_TEST_HELD"):
    import time
    from pathlib import Path

    from raps.runs import recorder, stop

    run = Path(sys.argv[sys.argv.index("--run-dir") + 1])
    deaf = sys.argv[sys.argv.index("--seed") + 1] == os.environ.get("RAPS_TEST_DEAF_SEED")
    _boundary = recorder.RunRecorder.boundary

    def boundary(self, step, since, final=False):
        if step == 10:
            (Path(os.environ["RAPS_TEST_HELD"]) / run.name).touch()
            deadline = time.monotonic() + 300
            while (deaf or not stop.requested()) and time.monotonic() < deadline:
                time.sleep(0.02)
        _boundary(self, step, since, final)

    recorder.RunRecorder.boundary = boundary
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    """The experiment file and the hook directory."""
    root = tmp_path_factory.mktemp("stop")
    (root / "stop.yaml").write_text(EXPERIMENT)
    (root / "hook").mkdir()
    (root / "hook" / "sitecustomize.py").write_text(textwrap.dedent(HOOK))
    return root


@pytest.fixture(scope="module")
def uninterrupted(files, tmp_path_factory) -> Path:
    storage = tmp_path_factory.mktemp("uninterrupted")
    proc = subprocess.run(
        _sweep_cmd(files / "stop.yaml", storage, "--max-concurrent", "2"),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return storage / "stop-cpu"


def _hook_env(files: Path, held: Path, **extra) -> dict:
    path = os.pathsep.join(filter(None, [str(files / "hook"), os.environ.get("PYTHONPATH")]))
    return {"PYTHONPATH": path, "RAPS_TEST_HELD": str(held), **extra}


def _start_held(cmd: list[str], held: Path, env: dict) -> subprocess.Popen:
    """The driver, once both trials wait mid-run at their step-10 boundary."""
    held.mkdir(exist_ok=True)
    driver = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while len(list(held.iterdir())) < 2 and driver.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert driver.poll() is None, "the sweep ended before the test could stop it: " + driver.stderr.read()
    return driver


def _check_stopped(driver: subprocess.Popen, directory: Path, resume: str) -> None:
    """After one SIGTERM: both trials checkpointed at step 10 and exited 143, results.csv says so."""
    out, err = driver.communicate(timeout=200)
    assert driver.returncode == STOPPED_EXIT_CODE == 143, out[-3000:] + err[-3000:]
    assert "raps sweep: SIGTERM: stopping the trials at their next checkpoint" in err
    assert "raps sweep: stopped by SIGTERM (exit status 143)" in err and resume in err
    assert "0 done, 0 failed, 2 unfinished" in out
    results = _rows(directory / "results.csv")
    assert {r["status"] for r in results} == {"unfinished"} and {r["env_steps"] for r in results} == {"10"}
    assert (directory / "stop.json").exists() and not list(directory.glob("trials/*/lock.json"))
    for trial in (directory / "trials").iterdir():
        _check_trial_stopped(directory, trial.name)


def _check_trial_stopped(directory: Path, tid: str) -> None:
    log = (directory / "trials" / tid / "train.log").read_text()
    assert "stopped by SIGTERM at env step 10" in log, log[-3000:]
    assert "stopped with the sweep (exit code 143)" in log
    assert (directory / "runs" / tid / "checkpoints" / "step_10" / "counters.json").exists()


def _check_resumed(cmd: list[str], directory: Path, uninterrupted: Path, steps: dict) -> None:
    """`--resume` continues each trial from the step in `steps` to the uninterrupted sweep's metrics."""
    proc = subprocess.run([*cmd, "--resume"], env=_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert not (directory / "stop.json").exists()
    assert _rows(directory / "results.csv", VOLATILE_COLUMNS) == _rows(
        uninterrupted / "results.csv", VOLATILE_COLUMNS
    )
    for tid, step in steps.items():
        own = _rows(directory / "runs" / tid / "metrics.csv", VOLATILE_COLUMNS)
        assert own == _rows(uninterrupted / "runs" / tid / "metrics.csv", VOLATILE_COLUMNS)
        assert [int(r["env_steps"]) for r in own] == [10, 20, 30, 40]
        launches = _trial(directory, tid)["launches"]
        assert [la["resume_from_step"] for la in launches] == [None, step]


def _trial_ids(directory: Path) -> list[str]:
    return sorted(json.loads((directory / "sweep.json").read_text())["trials"])


# Slow (~140 s on the Ray worker, on a 2-core AMD family 23 VM; with it the suite passed 20 minutes there):
# `make test-slow` runs it and the local-Ray test below. In CI, tests/test_sweep.py resumes a sweep whose
# driver was killed, tests/test_sigterm.py stops and resumes one raps train (as a stopped sweep stops each
# trial), and the unit test at the end covers which trials the driver waits for.
@pytest.mark.slow
def test_a_sweep_on_a_cluster_stopped_by_sigterm_resumes_to_the_uninterrupted_results(
    files, uninterrupted, tmp_path
):
    """--address: the driver joins a cluster (a head node with two CPUs started here, as `ray start
    --head` does); the trials run in the cluster's workers, which have the hook from its environment.
    (Before, such a driver died at once on SIGTERM: Ray sets no handler in a driver that joins from a
    helper thread, and results.csv was never written.)"""
    from ray.cluster_utils import Cluster

    held, hook = tmp_path / "held", _hook_env(files, tmp_path / "held", MUJOCO_GL="egl")
    saved = {k: os.environ.get(k) for k in hook}
    os.environ.update(hook)  # the node's processes inherit this
    try:
        cluster = Cluster(
            initialize_head=True,
            connect=False,
            head_node_args={"num_cpus": 2, "include_dashboard": False},
            enable_token_auth=False,  # (sets RAY_AUTH_MODE here for the cluster's lifetime: drivers need it)
        )
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    try:
        cmd = _sweep_cmd(files / "stop.yaml", tmp_path, "--address", cluster.address)
        directory = tmp_path / "stop-cpu"
        driver = _start_held(cmd, held, _env())
        driver.send_signal(signal.SIGTERM)
        _check_stopped(driver, directory, f"--resume --address {cluster.address}")
        _check_resumed(cmd, directory, uninterrupted, dict.fromkeys(_trial_ids(directory), 10))
    finally:
        cluster.shutdown()


# Slow (~60 s on the Ray worker): beside the cluster test above, a local Ray and the second SIGTERM.
@pytest.mark.slow
def test_a_local_sweep_stopped_by_sigterm_and_a_second_one_resumes_to_the_uninterrupted_results(
    files, uninterrupted, tmp_path
):
    """Local Ray. Seed 1's raps train does not stop on SIGTERM (a trial far from its next boundary): the
    driver would wait for it (up to STOP_WAIT_S) after seed 0 checkpointed; a second SIGTERM ends it at
    once, with results.csv written and no raps train left. The resume continues seed 0 from its
    checkpoint at step 10 and starts seed 1 over (it had none)."""
    cmd, directory = _sweep_cmd(files / "stop.yaml", tmp_path, "--max-concurrent", "2"), tmp_path / "stop-cpu"
    env = _env(**_hook_env(files, tmp_path / "held", RAPS_TEST_DEAF_SEED="1"))
    driver = _start_held(cmd, tmp_path / "held", env)
    first, deaf = _trial_ids(directory)
    pids = [json.loads(p.read_text())["pid"] for p in directory.glob("trials/*/lock.json")]
    driver.send_signal(signal.SIGTERM)
    log, deadline = directory / "trials" / first / "train.log", time.monotonic() + 60
    while "stopped with the sweep (exit code 143)" not in log.read_text():
        assert time.monotonic() < deadline and driver.poll() is None, log.read_text()[-3000:]
        time.sleep(0.1)
    _check_trial_stopped(directory, first)
    time.sleep(1.0)  # the driver still waits for seed 1
    assert driver.poll() is None
    start = time.monotonic()
    driver.send_signal(signal.SIGTERM)
    out, err = driver.communicate(timeout=60)
    assert time.monotonic() - start < 30, err[-3000:]  # not STOP_WAIT_S
    assert driver.returncode == 143, out[-3000:] + err[-3000:]
    assert "raps sweep: second SIGTERM: stopping now" in err and "raps sweep: stopped by SIGTERM" in err
    assert f"raps sweep {files / 'stop.yaml'} --scale cpu --storage {tmp_path} --resume" in err
    assert {r["status"] for r in _rows(directory / "results.csv")} == {"unfinished"}
    deadline = time.monotonic() + 30  # seed 1's raps train went with the driver's local Ray
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert len(pids) == 2 and not any(_alive(p) for p in pids)
    assert not list((directory / "runs" / deaf).glob("checkpoints/step_*/counters.json"))
    _check_resumed(cmd, directory, uninterrupted, {first: 10, deaf: -1})


def test_the_stop_waits_only_for_trials_of_this_driver_that_may_still_run(tmp_path):
    """Lock files that an earlier, killed driver's trials left, and those of a process on this host that
    has exited, keep the stop from waiting (else it would wait STOP_WAIT_S for them)."""
    from raps.sweep.runner import _SigtermStop
    from raps.sweep.trial import write_json

    exited = subprocess.Popen(["true"])
    exited.wait()
    here, locks = socket.gethostname(), {}
    for name in ("stale", "exited", "running", "elsewhere"):
        (tmp_path / "trials" / name).mkdir(parents=True)
        locks[name] = tmp_path / "trials" / name / "lock.json"
    write_json(locks["stale"], {"host": here, "pid": os.getpid()})
    stopper = _SigtermStop(tmp_path)
    try:
        with stopper:
            write_json(locks["exited"], {"host": here, "pid": exited.pid})
            write_json(locks["running"], {"host": here, "pid": os.getpid()})
            write_json(locks["elsewhere"], {"host": here + "-other-node", "pid": exited.pid})
            assert sorted(p.parent.name for p in stopper._running()) == ["elsewhere", "running"]
            write_json(locks["stale"], {"host": here, "pid": os.getpid()})  # relaunched by this driver
            assert sorted(p.parent.name for p in stopper._running()) == ["elsewhere", "running", "stale"]
    finally:
        stopper.restore()
