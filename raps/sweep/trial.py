"""One trial inside Ray Tune: an ordinary `raps train` run directory, written by a `raps train`
subprocess, whose metrics.csv rows are reported to Tune as they appear.

The run directory `<sweep>/runs/<id>/` holds exactly what `raps train` writes. The sweep's own files
for the trial are in `<sweep>/trials/<id>/`: `trial.json` (its parameters, command and every launch:
time, node, the checkpoint it resumed from), `done.json` (written once training and the trial's
evaluations finished: the marker that a resumed sweep skips), `failures.json` (each failed attempt
and its error) and `train.log` (the output of every launch).

A trial whose directory holds a complete checkpoint continues with `raps train --resume`, which is
exact on CPU, so an interrupted trial (a killed driver, a lost node, a retried failure) ends with the
same metrics as an uninterrupted one."""

from __future__ import annotations

import csv
import ctypes
import datetime as _dt
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

DONE = "done.json"
FAILURES = "failures.json"
TRIAL = "trial.json"
LOG = "train.log"
LOCK = "lock.json"
#: `<sweep>/stop.json`: written by a driver that got SIGTERM (`raps.sweep.runner`); every trial, on any
#: node (the storage is shared), passes the SIGTERM on to its `raps train`, which checkpoints and exits.
STOP = "stop.json"
#: How long a new attempt waits for an earlier `raps train` of the same trial on this host to exit.
LOCK_WAIT_S = 30.0


class TrialError(RuntimeError):
    """`raps train` (or a trial's evaluation) failed; the message ends with its log's last lines."""


@dataclass(frozen=True)
class Evaluation:
    """A `raps eval` run on a trial's final policy, e.g. zero-shot on another arm."""

    name: str
    episodes: int = 20
    task: str | None = None
    robot: str | None = None
    seed: int | None = None
    checkpoint: str = "latest"

    def argv(self, run: Path) -> list[str]:
        out = ["--run", str(run), "--episodes", str(self.episodes), "--checkpoint", self.checkpoint]
        for flag, value in (("--task", self.task), ("--robot", self.robot), ("--seed", self.seed)):
            if value is not None:
                out += [flag, str(value)]
        return out

    def output(self, run: Path, trained_task: str) -> Path:
        """The file `raps eval` writes for these settings (its naming, raps/evaluate.py)."""
        suffix = (f"_{self.robot}" if self.robot else "") + (
            f"_seed{self.seed}" if self.seed is not None else ""
        )
        suffix += "_best" if self.checkpoint == "best" else ""
        return run / f"eval_{self.task or trained_task}{suffix}.json"


def _now() -> str:
    return _dt.datetime.now().isoformat(timespec="seconds")


def read_json(path: Path, default=None):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return default


def write_json(path: Path, data) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    tmp.replace(path)  # atomic: a reader never sees half a file


def read_rows(path: Path) -> list[dict]:
    """Complete rows of a metrics.csv (a line still being written is left for the next read)."""
    try:
        text = path.read_text()
    except OSError:
        return []
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    return list(csv.DictReader(text.splitlines()))


def as_metrics(row: dict) -> dict:
    """A metrics.csv row as numbers for Tune (blank cells left out)."""
    out = {}
    for key, value in row.items():
        if value in ("", None):
            continue
        try:
            out[key] = float(value)
        except ValueError:
            out[key] = value
    return out


def _die_with_parent() -> None:
    # Linux: the child gets SIGKILL when the thread that started it dies, so a killed Ray worker (or a
    # killed driver, whose local Ray takes its workers down) never leaves a `raps train` behind that
    # would write into the run directory beside the resumed one.
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _boot_id() -> str | None:
    """This boot of the machine (Linux), so that a lock left by a killed driver is known to be stale
    after a restart, whatever process has its pid now."""
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return None


def _start_time(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (Linux), which tells a reused pid apart."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]  # field 22; the name in parentheses may hold spaces


def _lock_record(pid: int) -> dict:
    return {"host": socket.gethostname(), "pid": pid, "boot_id": _boot_id(), "start_time": _start_time(pid)}


def _holder_alive(lock: dict) -> bool:
    """Whether the process a lock names still runs: the same boot, the same pid, started at the same
    time (a lock written before these were recorded: the pid alone)."""
    pid = int(lock["pid"])
    if lock.get("boot_id") and _boot_id() and lock["boot_id"] != _boot_id():
        return False
    if not _alive(pid):
        return False
    return not (lock.get("start_time") and _start_time(pid) and lock["start_time"] != _start_time(pid))


def _wait_for_earlier_attempt(state: Path) -> None:
    lock = read_json(state / LOCK)
    if not lock or lock.get("host") != socket.gethostname():
        return
    if not _holder_alive(lock):
        return  # gone, or a stale lock of a killed driver (after a restart its pid may be another's)
    deadline = time.monotonic() + LOCK_WAIT_S
    while _holder_alive(lock) and time.monotonic() < deadline:
        time.sleep(0.2)
    if _holder_alive(lock):
        raise _fail(
            state,
            f"{state}: an earlier raps train of this trial (pid {lock['pid']}) still runs; stop it first",
        )


def latest_checkpoint_step(run: Path) -> int | None:
    """The step of the run's last complete checkpoint (the one `raps train --resume` continues from):
    `checkpoints/step_<n>/` with its `counters.json`, which is written last. The rule of
    `raps.train.latest_checkpoint`, restated so that a trial's Ray actor never imports torch."""
    steps = [
        int(c.name.split("_")[1])
        for c in (run / "checkpoints").glob("step_*")
        if c.name.split("_")[1].isdigit() and (c / "counters.json").exists()
    ]
    return max(steps) if steps else None


def _keep_rows_upto(metrics: Path, step: int) -> None:
    """Drop metrics rows after the checkpoint a resume starts from (as `raps train --resume` does) before
    the new process starts, so that rows of the interrupted attempt are never reported as new."""
    if not metrics.exists():
        return
    lines = metrics.read_text().splitlines(keepends=True)
    if not lines:
        return
    rows = read_rows(metrics)
    keep = [r for r in rows if int(float(r["env_steps"])) <= step]
    if len(keep) == len(rows) and lines[-1].endswith("\n"):
        return
    shutil.copy(metrics, metrics.with_name(f"metrics.before-resume-{int(time.time())}.csv"))
    with open(metrics.with_name("metrics.csv.tmp"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0].keys()) if rows else lines[0].strip().split(","))
        writer.writeheader()
        writer.writerows(keep)
    metrics.with_name("metrics.csv.tmp").replace(metrics)


def _node() -> dict:
    try:
        import ray

        ctx = ray.get_runtime_context()
        return {"node_id": ctx.get_node_id(), "node_ip": ray.util.get_node_ip_address()}
    except Exception:  # outside Ray (tests, `raps bench`): the host is all there is
        return {"node_id": "", "node_ip": ""}


def _log_tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def assigned_gpus() -> list[int]:
    """The GPUs Ray assigned to the trial running in this process (the ids it puts in the process's
    CUDA_VISIBLE_DEVICES); [] outside Ray or for a trial that holds no GPU. Ray is not imported here:
    a process that has not imported it is not a Ray worker."""
    ray = sys.modules.get("ray")
    if ray is None or not ray.is_initialized():
        return []
    return [int(i) for i in ray.get_gpu_ids() if str(i).isdigit()]  # (a UUID is no EGL device index)


def gpu_render_env() -> dict[str, str]:
    """For a trial that holds a GPU: render on it. MuJoCo's EGL backend picks its device by
    MUJOCO_EGL_DEVICE_ID, not by CUDA_VISIBLE_DEVICES (which only torch follows), so without this every
    trial of a several-GPU node would render on the first GPU. A trial holding several renders on its
    first; {} for a trial without a GPU."""
    gpus = assigned_gpus()
    return {"MUJOCO_EGL_DEVICE_ID": str(gpus[0])} if gpus else {}


def child_env(cpus: float, reproducible: bool = False) -> dict:
    """The environment of a trial's `raps train` / `raps eval` process. torch (and numpy's BLAS) take
    their thread count from OMP/MKL_NUM_THREADS: one per CPU the trial holds; with `reproducible` (and a
    machine the mode covers) the reproducible mode's kernel pins (`raps.machine.PINNED`, one thread)
    instead, in place before the child imports torch."""
    from raps import machine

    threads = str(max(1, int(cpus)))
    env = {**os.environ, "OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads, "PYTHONUNBUFFERED": "1"}
    env.update(gpu_render_env())
    return machine.mode_environment(env) if reproducible and machine.unsupported() is None else env


def trial_reproducible(spec: dict, run: Path) -> bool:
    """Whether a trial's `raps train` runs in the reproducible mode: as its run started where it has
    one (`raps train --resume` keeps the saved run's mode; a run saved before the mode ran without
    it), else as its command says (`--no-reproducible` turns it off). Read without torch."""
    saved = read_json(run / "config.json")
    if isinstance(saved, dict) and isinstance(saved.get("config"), dict):
        return bool(saved["config"].get("reproducible", False))
    return "--no-reproducible" not in spec["argv"]


def launch_dir(spec: dict) -> str | None:
    """Where a trial's processes run: the directory `raps sweep` was started from, so that relative
    paths in the experiment file (a prior's directory) mean the same as where the sweep validated
    them; None (Ray's working directory) on a node that lacks it."""
    where = spec.get("cwd")
    return where if where and Path(where).is_dir() else None


def _start(spec: dict, run: Path, resume: bool, log_file) -> subprocess.Popen:
    argv = [sys.executable, "-m", "raps.cli", "train", *spec["argv"], "--run-dir", str(run), "--no-progress"]
    if resume:
        argv.append("--resume")
    log_file.write(f"\n=== {_now()} {' '.join(argv)}\n")
    log_file.flush()
    return subprocess.Popen(
        argv,
        stdout=log_file,
        stderr=subprocess.STDOUT,
        env=child_env(spec["cpus"], trial_reproducible(spec, run)),
        cwd=launch_dir(spec),
        preexec_fn=_die_with_parent,
    )


def _record_launch(state: Path, spec: dict, run: Path, resume_from: int | None) -> None:
    from raps import machine

    reproducible = trial_reproducible(spec, run) and machine.unsupported() is None
    info = read_json(state / TRIAL, {}) or {}
    info.update({"id": spec["id"], "params": spec["params"], "command": spec["command"]})
    info.setdefault("launches", []).append(
        {
            "time": _now(),
            "host": socket.gethostname(),
            **_node(),
            "resume_from_step": resume_from,
            "threads": 1 if reproducible else max(1, int(spec["cpus"])),
            # torch's floating-point results differ between CPU kinds: an exact rerun needs the same
            # kernel path (the reproducible mode pins it; the run's machine.json has what torch ran).
            "reproducible": reproducible,
            "machine": machine.describe(),
            "machine_record": machine.record(with_torch=False),
        }
    )
    write_json(state / TRIAL, info)


def _fail(state: Path, message: str) -> TrialError:
    failures = read_json(state / FAILURES, []) or []
    failures.append({"time": _now(), "host": socket.gethostname(), **_node(), "error": message})
    write_json(state / FAILURES, failures)
    return TrialError(message)


def _error(what: str, log: Path) -> str:
    tail = _log_tail(log)
    last = tail.strip().splitlines()[-1] if tail.strip() else ""
    return f"{what}: {last}\n{tail}"


def prepare_run_dir(run: Path) -> int | None:
    """Make `run` ready for a launch; returns the checkpoint step it resumes from (-1: a run that has
    no complete checkpoint yet, which `raps train --resume` starts over; None: a fresh run)."""
    if run.exists() and not (run / "config.json").exists():
        shutil.rmtree(run)  # killed before raps train wrote its config: nothing of the run to keep
    if not run.exists():
        return None
    step = latest_checkpoint_step(run)
    _keep_rows_upto(run / "metrics.csv", step if step is not None else -1)
    return step if step is not None else -1


def _run_evaluations(spec: dict, run: Path, state: Path, log_file) -> dict:
    results = {}
    for data in spec.get("evaluations", []):
        ev = Evaluation(**data)
        argv = [sys.executable, "-m", "raps.cli", "eval", *ev.argv(run)]
        log_file.write(f"\n=== {_now()} {' '.join(argv)}\n")
        log_file.flush()
        rc = subprocess.call(
            argv, stdout=log_file, stderr=subprocess.STDOUT,
            env=child_env(spec["cpus"], trial_reproducible(spec, run)), cwd=launch_dir(spec),
            preexec_fn=_die_with_parent,
        )  # fmt: skip
        out = ev.output(run, spec["task"])
        if rc != 0 or not out.exists():
            log_file.flush()
            raise _fail(state, _error(f"evaluation {ev.name} failed (exit code {rc})", state / LOG))
        results[ev.name] = read_json(out, {})
    return results


def request_stop(sweep_dir: Path) -> None:
    """Ask every trial of the sweep to stop (`STOP`): its raps train gets SIGTERM, none starts."""
    write_json(Path(sweep_dir) / STOP, {"time": _now(), "host": socket.gethostname(), "pid": os.getpid()})


def stop_requested(sweep_dir: Path) -> bool:
    return (Path(sweep_dir) / STOP).exists()


def _hold_until_stopped() -> None:
    """A trial the sweep stopped stays running for Tune until the driver ends the experiment, which
    saves it as unfinished (a trial that returned would count as finished, one that raised as failed)."""
    while True:
        time.sleep(1.0)


def _follow(
    proc: subprocess.Popen,
    metrics: Path,
    reported: int,
    report,
    poll_seconds: float,
    stop: Path | None = None,
) -> None:
    """Until the process exits: report every metrics row past env step `reported`, as it appears; once
    the file `stop` exists, send the process SIGTERM (once) and keep following it to its exit."""
    signalled = False
    while True:
        finished = proc.poll() is not None
        if not finished and not signalled and stop is not None and stop.exists():
            proc.send_signal(signal.SIGTERM)  # raps train checkpoints at its next boundary and exits
            signalled = True
        for row in read_rows(metrics):
            step = int(float(row["env_steps"]))
            if step > reported:
                reported = step
                if report is not None:
                    report(as_metrics(row))
        if finished:
            return
        time.sleep(poll_seconds)


def run_trial(spec: dict, sweep_dir: str, report=None, poll_seconds: float = 1.0) -> dict:
    """Run (or continue, or skip if done) one trial; `report(metrics)` gets each new metrics row.
    Returns the done marker's contents; raises TrialError when raps train or an evaluation fails. Any
    other error is recorded in the trial's failures.json too, so the report says why it stopped."""
    try:
        return _run_trial(spec, sweep_dir, report, poll_seconds)
    except (TrialError, KeyboardInterrupt, SystemExit):
        raise  # recorded where raised; a stop is not a failure
    except Exception as err:
        state = Path(sweep_dir) / "trials" / spec["id"]
        if state.is_dir():
            _fail(state, f"{type(err).__name__}: {err}")
        raise


def _run_trial(spec: dict, sweep_dir: str, report, poll_seconds: float) -> dict:
    run, state = Path(sweep_dir) / "runs" / spec["id"], Path(sweep_dir) / "trials" / spec["id"]
    done = read_json(state / DONE)
    if done is not None:
        rows = read_rows(run / "metrics.csv")
        if report is not None and rows:
            report(as_metrics(rows[-1]))  # Tune sees the finished trial's last row; nothing runs again
        return done
    if stop_requested(sweep_dir):
        _hold_until_stopped()  # the sweep is stopping: no new launch
    state.mkdir(parents=True, exist_ok=True)
    _wait_for_earlier_attempt(state)
    resume_from = prepare_run_dir(run)
    _record_launch(state, spec, run, resume_from)
    with open(state / LOG, "a") as log_file:
        proc = _start(spec, run, resume_from is not None, log_file)
        write_json(state / LOCK, _lock_record(proc.pid))
        try:
            _follow(
                proc,
                run / "metrics.csv",
                -1 if resume_from is None else resume_from,
                report,
                poll_seconds,
                Path(sweep_dir) / STOP,
            )
        finally:
            if proc.poll() is None:  # the follower failed (e.g. Tune stopped the trial): no orphan
                proc.kill()
                proc.wait()
            (state / LOCK).unlink(missing_ok=True)
        if stop_requested(sweep_dir) and proc.returncode != 0:
            log_file.write(f"\n=== {_now()} stopped with the sweep (exit code {proc.returncode})\n")
            log_file.flush()
            _hold_until_stopped()  # checkpointed (exit 143): a resumed sweep continues from there
        if proc.returncode != 0:
            log_file.flush()
            raise _fail(state, _error(f"raps train exited with code {proc.returncode}", state / LOG))
        evaluations = _run_evaluations(spec, run, state, log_file)
    rows = read_rows(run / "metrics.csv")
    done = {
        "time": _now(),
        "env_steps": int(float(rows[-1]["env_steps"])) if rows else 0,
        "evaluations": evaluations,
    }
    write_json(state / DONE, done)
    return done


def tune_trainable(config: dict, specs: dict | None = None, sweep_dir: str = "", poll_seconds: float = 1.0):
    """The Ray Tune function trainable: `config["trial"]` names the trial in `specs`."""
    from ray import tune

    run_trial(specs[config["trial"]], sweep_dir, report=tune.report, poll_seconds=poll_seconds)
