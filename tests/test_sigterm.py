"""SIGTERM (a SLURM job's end, a preempted node, `docker stop`) stops `raps train` at its next boundary with
a checkpoint and exit status 143; `--resume` then writes the metrics an uninterrupted run writes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from tiny_run import rows, tiny, without_wall_clock

from raps.runs import latest_checkpoint, stop

pytestmark = pytest.mark.train_smoke

# Loaded by the interrupted `raps train` (the hook directory on PYTHONPATH): at env step RAPS_TEST_HOLD_AT
# the run marks RAPS_TEST_HELD and waits for SIGTERM before that boundary, so the signal certainly
# arrives mid-run, however fast the machine is. Resumed launches never hold.
HOOK = """
import os, sys
if os.environ.get("RAPS_TEST_HOLD_AT") and "--resume" not in sys.argv:
    import time
    from pathlib import Path

    from raps.runs import recorder, stop

    hold = int(os.environ["RAPS_TEST_HOLD_AT"])
    _boundary = recorder.RunRecorder.boundary

    def boundary(self, step, since, final=False):
        if step == hold:
            Path(os.environ["RAPS_TEST_HELD"]).touch()
            deadline = time.monotonic() + 300
            while not stop.requested() and time.monotonic() < deadline:
                time.sleep(0.02)
        _boundary(self, step, since, final)

    recorder.RunRecorder.boundary = boundary
"""


def train_argv(algo: str, **changes) -> list[str]:
    """`raps train` flags of the tests' tiny config (`tiny_run.tiny`)."""
    from raps.sweep import fields

    cfg, defaults = tiny(None, algo, "primitives", total=60, **changes), fields.build_config({})
    out = {}
    for name in fields.train_fields():
        value, base = cfg, defaults
        for part in name.split("."):
            value, base = getattr(value, part), getattr(base, part)
        if value != base and name not in ("run_dir", "resume", "force"):
            out[name] = value
    return [sys.executable, "-m", "raps.cli", "train", *fields.to_argv(out)]


def run_env(**extra) -> dict:
    return {**os.environ, "MUJOCO_GL": "egl", **extra}


# Dreamer's stop is slow (test-slow): its resume is exact in tests/test_resume.py, and the SIGTERM path is
# the same for every algorithm.
@pytest.mark.parametrize("algo,hold", [("sac", 25), pytest.param("dreamer", 30, marks=pytest.mark.slow)])
def test_sigterm_checkpoints_and_a_resume_equals_the_uninterrupted_run(tmp_path, algo, hold):
    """SAC stops at step 25, between metrics rows (every 10) and checkpoints (every 20): the resumed
    row at 30 still averages the (dense) return of the episode before the stop. Dreamer stops at 30, a
    row that is no checkpoint."""
    argv = train_argv(algo, reward="dense" if algo == "sac" else "sparse")
    full, part = tmp_path / "full", tmp_path / "part"
    done = subprocess.run([*argv, "--run-dir", str(full)], env=run_env(), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]

    hook, held = tmp_path / "hook", tmp_path / "held"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(textwrap.dedent(HOOK))
    path = os.pathsep.join(filter(None, [str(hook), os.environ.get("PYTHONPATH")]))
    env = run_env(PYTHONPATH=path, RAPS_TEST_HOLD_AT=str(hold), RAPS_TEST_HELD=str(held))
    proc = subprocess.Popen(
        [*argv, "--run-dir", str(part)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 300
    while not held.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before the test could stop it: " + proc.stderr.read()[-3000:]
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == stop.EXIT_CODE == 143, err[-3000:]
    assert f"stopped by SIGTERM at env step {hold}" in err and "continue with --resume" in err
    assert latest_checkpoint(part).name == f"step_{hold}"
    assert int(rows(part)[-1]["env_steps"]) <= hold

    resumed = subprocess.run(
        [*argv, "--run-dir", str(part), "--resume"], env=run_env(), capture_output=True, text=True
    )
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert f"resuming {part} from step_{hold}" in resumed.stdout
    assert without_wall_clock(rows(part)) == without_wall_clock(rows(full))


def test_a_sigterm_outside_a_run_keeps_its_default_handling():
    before = signal.getsignal(signal.SIGTERM)
    with stop.on_sigterm():
        assert signal.getsignal(signal.SIGTERM) is not before
        assert not stop.requested()
        os.kill(os.getpid(), signal.SIGTERM)  # recorded, not fatal
        time.sleep(0.05)
        assert stop.requested()
    assert signal.getsignal(signal.SIGTERM) is before


def test_terminated_is_an_exit_with_status_143(tmp_path):
    error = stop.Terminated(Path(tmp_path), 25)
    assert isinstance(error, SystemExit) and error.code == 143
    assert str(error).startswith("stopped by SIGTERM at env step 25")
