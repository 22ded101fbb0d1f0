"""`raps sweep`: an experiment's trials as Ray Tune trials, on a local Ray or on a cluster.

A sweep directory `<storage>/<name>-<scale>/` holds `experiment.yaml` (the file as run),
`sweep.json` (the trials, their commands, every invocation with its cluster), `runs/<trial id>/`
(ordinary `raps train` run directories), `trials/<trial id>/` (the sweep's record of each trial: its
launches, failures, log and done marker), `tune/` (Ray Tune's own experiment: progress, TensorBoard,
its state for `Tuner.restore`), and, once the sweep returns, `results.csv` and `summary.csv`.

On a cluster every node writes its trials' run directories, so the storage must be a path that all
nodes mount at the same place (NFS, a cluster file system); the sweep checks this on every node before
the first trial starts.

Resume (`--resume`): the experiment must be unchanged (same trials); Tune's `Tuner.restore` continues
the unfinished and errored trials, each trial skips itself if its run directory says it is done, and an
interrupted run continues from its last checkpoint. A resume that finds no Tune state to restore (the
driver died before Tune saved any), or one given `--max-concurrent` (Tune's restore would keep the old
limit), runs the grid again with a new Tune state, with the same effect; the old state is kept aside.
Trials run from the directory the sweep was started in; a resume from another one is refused where the
file names a relative path (a prior) and the first directory is still there."""

from __future__ import annotations

import datetime as _dt
import os
import re
import shutil
import signal
import socket
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from raps.sweep import trial as trial_files
from raps.sweep.experiment import Experiment, Trial

#: Ray (local start or joining a cluster) must answer within this many seconds.
CONNECT_TIMEOUT_S = 45.0
#: A driver stopped by SIGTERM waits at most this long for its trials' raps train to checkpoint and exit.
STOP_WAIT_S = 300.0
#: Exit status of a sweep stopped by SIGTERM (128 + 15, as `raps train`'s).
STOPPED_EXIT_CODE = 128 + signal.SIGTERM


class SweepError(ValueError):
    """A sweep that cannot start (Ray, storage, a resume that does not match); nothing was run."""


@dataclass
class SweepOptions:
    storage: Path = Path("sweeps")
    """Directory that holds sweeps (`<storage>/<name>-<scale>`); on a cluster, one all nodes share."""
    address: str | None = None
    """None: start a local Ray; `auto`, `HOST:PORT` or `ray://HOST:PORT`: join that cluster."""
    max_concurrent: int | None = None
    """Trials running at once (None: as many as the resources allow)."""
    resume: bool = False
    replace: bool = False
    """Move an existing sweep directory aside (`<dir>.old-<time>`) and start over (benchmarks)."""
    num_cpus: int | None = None
    """Local Ray only: CPUs it may hand out (default: all of this machine's)."""
    poll_seconds: float = 0.5
    """How often a trial looks for new metrics rows to report."""
    verbose: int = 1
    """Ray Tune's console output: 0 silent, 1 status table, 2 every result."""
    command: str = ""
    """The command line that started the sweep (recorded in sweep.json and the report)."""
    reuse: tuple[Path, ...] = ()
    """Sweep directories or archives whose finished trials stand in for this sweep's trials with the
    same train config (`raps.sweep.archive.reuse_finished`)."""


@dataclass
class SweepOutcome:
    directory: Path
    done: list[str]
    failed: dict[str, str]
    """trial id -> its last error."""
    unfinished: list[str]
    stopped: bool = False
    """SIGTERM stopped the sweep (its trials checkpointed; `--resume` continues them)."""


def sweep_directory(exp: Experiment, storage: Path) -> Path:
    return Path(storage).expanduser().resolve() / f"{exp.name}-{exp.scale}"


#: A URI's scheme (`s3://`, `gs://`, `file://`, ...), also once `Path` has collapsed its `//` to `/`.
_URI = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]+:/")


def check_storage(storage: str | Path) -> None:
    """A sweep's storage must be a file system path: SweepError for a URI (`s3://bucket/x`), which
    `Path` would otherwise turn into the relative directory `s3:/bucket/x`."""
    text = str(storage)
    if _URI.match(text):
        raise SweepError(
            f"--storage {text}: run directories are written by raps train on the node that runs each "
            "trial, so the storage must be a file system path (shared by every node on a cluster, e.g. "
            "/shared/sweeps); URIs such as s3://, gs:// or file:// are not supported"
        )


def _check_directory(directory: Path, exp: Experiment, options: SweepOptions) -> None:
    """Before anything is written: a new sweep needs a free directory, a resume the same experiment."""
    exists = directory.exists() and any(directory.iterdir())
    if options.resume:
        if not (directory / "sweep.json").exists():
            raise SweepError(f"--resume: {directory} holds no sweep to continue")
        saved = trial_files.read_json(directory / "sweep.json", {})
        saved = saved if isinstance(saved, dict) else {}
        if not exp.matches(saved):
            listed = saved.get("trials") if isinstance(saved.get("trials"), dict) else {}
            changed = sorted(set(listed) ^ {t.id for t in exp.trials()})
            raise SweepError(
                f"--resume: the experiment changed since {directory} started (trials added or removed: "
                f"{changed[:10]}); restore the file (a copy is in {directory / 'experiment.yaml'}) or "
                "start a new sweep with another --storage"
            )
        _check_launch_directory(directory, saved, exp)
    elif exists and not options.replace:
        raise SweepError(
            f"sweep directory {directory} already exists; pass --resume to continue it or use another "
            "--storage"
        )


# Trial fields that name files: relative ones resolve in the directory the trials run from.
PATH_FIELDS = ("prior", "sac.demo_plans")


def _check_launch_directory(directory: Path, saved: dict, exp: Experiment) -> None:
    """A resume runs its trials where the sweep was started: from another directory a relative prior
    path could name another prior, and the trials not finished yet would train on it."""
    relative = sorted(
        {
            str(t.overrides[name])
            for t in exp.trials()
            if not (directory / "trials" / t.id / trial_files.DONE).exists()
            for name in PATH_FIELDS
            if t.overrides.get(name) is not None and not Path(str(t.overrides[name])).is_absolute()
        }
    )
    listed = saved.get("trials") if isinstance(saved.get("trials"), dict) else {}
    started = {s.get("cwd") for s in listed.values() if isinstance(s, dict) and isinstance(s.get("cwd"), str)}
    here = Path.cwd().resolve()
    elsewhere = sorted(d for d in started if d and Path(d).is_dir() and Path(d).resolve() != here)
    if relative and elsewhere:
        raise SweepError(
            f"--resume: {directory} was started from {elsewhere[0]} and the experiment names paths "
            f"relative to it ({', '.join(relative[:3])}); run the resume from that directory so that "
            "they name the same files"
        )


def _check_address(address: str) -> None:
    if address == "auto":
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise SweepError(f"--address {address!r}: expected auto, HOST:PORT or ray://HOST:PORT")
    try:
        with socket.create_connection((host, int(port)), timeout=10.0):
            pass
    except OSError as e:
        raise SweepError(
            f"--address {address}: nothing answers at {host}:{port} ({e}); is the cluster up?"
        ) from None


def _join_within(timeout: float, **kwargs) -> None:
    """ray.init(address=...) with a deadline: an address that is not a Ray head can keep it waiting for
    minutes. (A local start runs on the main thread instead: Ray ties the processes it starts to the
    thread that started them, and they would die with a helper thread.)"""
    import ray

    outcome: dict = {}

    def target():
        try:
            ray.init(**kwargs)
            outcome["ok"] = True
        except Exception as e:  # reported below with the address
            outcome["error"] = e

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(timeout)
    if thread.is_alive():
        raise SweepError(f"the Ray cluster at {kwargs['address']} did not answer within {timeout:.0f} s")
    if "error" in outcome:
        raise SweepError(
            f"could not join the Ray cluster at {kwargs['address']}: {outcome['error']}"
        ) from None


def connect(options: SweepOptions) -> dict:
    """Start a local Ray or join a cluster; returns its nodes. SweepError within a minute otherwise."""
    import ray

    if options.address is None:
        try:
            ray.init(
                # A new local instance, also where `ray start` or another process left a cluster
                # running (Ray would join it, and refuse num_cpus there); --address joins one.
                address="local",
                num_cpus=options.num_cpus or os.cpu_count(),
                include_dashboard=False,
                object_store_memory=128 * 2**20,  # trials pass nothing through the object store
                logging_level="warning",
            )
        except Exception as e:
            raise SweepError(f"could not start a local Ray: {type(e).__name__}: {e}") from None
    else:
        _check_address(options.address)
        # Workers on other machines do not inherit this shell's environment: pass what rendering needs.
        env = {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        _join_within(
            CONNECT_TIMEOUT_S, address=options.address, logging_level="warning", runtime_env={"env_vars": env}
        )
    return cluster_info()


def cluster_info() -> dict:
    import ray

    nodes = [
        {
            "node_id": n["NodeID"],
            "host": n.get("NodeManagerHostname", ""),
            "ip": n.get("NodeManagerAddress", ""),
            "cpus": n.get("Resources", {}).get("CPU", 0),
            "gpus": n.get("Resources", {}).get("GPU", 0),
        }
        for n in ray.nodes()
        if n.get("Alive")
    ]
    return {"nodes": nodes, "ray": ray.__version__}


def _visible_on_every_node(directory: Path, nodes: list[dict]) -> None:
    """Each node must see the sweep directory the driver created (a shared path on a cluster)."""
    import ray
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    @ray.remote(num_cpus=0)
    def sees(path: str) -> bool:
        return os.path.isfile(path)

    marker = str(directory / "sweep.json")
    refs = {
        n["node_id"]: sees.options(
            scheduling_strategy=NodeAffinitySchedulingStrategy(n["node_id"], soft=False)
        ).remote(marker)
        for n in nodes
    }
    try:
        seen = dict(zip(refs, ray.get(list(refs.values()), timeout=CONNECT_TIMEOUT_S)))
    except ray.exceptions.GetTimeoutError:
        raise SweepError(
            f"not every node answered the storage check within {CONNECT_TIMEOUT_S:.0f} s"
        ) from None
    blind = [n["host"] or n["ip"] for n in nodes if not seen[n["node_id"]]]
    if blind:
        raise SweepError(
            f"--storage: node(s) {blind} do not see {directory}; on a cluster use a path every node shares"
        )


def _trial_spec(trial: Trial, runs: Path) -> dict:
    return {
        "id": trial.id,
        "params": {k: _plain(v) for k, v in trial.params.items()},
        "argv": trial.argv,
        "command": trial.command(runs / trial.id),
        "cpus": trial.cpus,
        "task": trial.overrides.get("task", "metaworld-drawer-close"),
        "evaluations": [asdict(e) for e in trial.evaluations],
        # Relative paths in the file (a prior's directory) resolve where the sweep was started.
        "cwd": str(Path.cwd()),
    }


def _plain(value):
    from raps.sweep.fields import plain

    return plain(value)


def _write_sweep_files(directory: Path, exp: Experiment, trials: list[Trial], cluster: dict, options) -> None:
    from raps.machine import describe as machine

    runs = directory / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    (directory / "experiment.yaml").write_text(exp.source)
    saved = trial_files.read_json(directory / "sweep.json", {}) or {}
    invocation = {
        "time": _dt.datetime.now().isoformat(timespec="seconds"),
        "command": options.command,
        "address": options.address,
        "resume": options.resume,
        "driver": {"host": socket.gethostname(), "machine": machine()},
        "cluster": cluster,
    }
    data = {
        "name": exp.name,
        "scale": exp.scale,
        "fingerprint": exp.fingerprint(),
        "axes": exp.axes,
        "replicates": list(exp.replicates),
        "resources": {"cpus": exp.cpus, "gpus": exp.gpus},
        "max_failures": exp.max_failures,
        "trials": {t.id: _trial_spec(t, runs) for t in trials},
        "invocations": saved.get("invocations", []) + [invocation],
    }
    trial_files.write_json(directory / "sweep.json", data)


def _dirname(trial) -> str:
    return trial.config["trial"]


def _settings_changed(directory: Path, exp: Experiment) -> list[str]:
    """What of the trials' resources and retry limit differs from the sweep's saved record (a resume of
    a file whose `resources` or `max_failures` changed): Tune's restore would keep the old ones."""
    saved = trial_files.read_json(directory / "sweep.json", {}) or {}
    changed = []
    if "resources" in saved and saved["resources"] != {"cpus": exp.cpus, "gpus": exp.gpus}:
        changed.append(f"resources {saved['resources']} -> {{'cpus': {exp.cpus}, 'gpus': {exp.gpus}}}")
    if "max_failures" in saved and saved["max_failures"] != exp.max_failures:
        changed.append(f"max_failures {saved['max_failures']} -> {exp.max_failures}")
    return changed


def _fit(
    directory: Path, exp: Experiment, trials: list[Trial], options: SweepOptions, changed: list[str] = ()
) -> None:
    from ray import tune

    specs = {t.id: _trial_spec(t, directory / "runs") for t in trials}
    trainable = tune.with_resources(
        tune.with_parameters(
            trial_files.tune_trainable,
            specs=specs,
            sweep_dir=str(directory),
            poll_seconds=options.poll_seconds,
        ),
        {"cpu": exp.cpus, "gpu": exp.gpus},
    )
    tune_path = directory / "tune"
    # Tune's restore keeps the limit its state was saved with, so a resume given --max-concurrent starts
    # Tune's side over at the new limit instead: the trials' own records carry the sweep (done ones skip
    # themselves, interrupted ones continue from their checkpoints), and the old state is kept aside.
    # So does a resume whose resources or max_failures changed (`changed`): a restore keeps the old.
    restore = options.resume and options.max_concurrent is None and not changed
    if restore and tune.Tuner.can_restore(str(tune_path)):
        tuner = tune.Tuner.restore(str(tune_path), trainable, resume_unfinished=True, resume_errored=True)
    else:
        if tune_path.exists():  # a resume without Tune state to restore (or a new limit): start over
            aside = directory / f"tune.old-{time.strftime('%Y%m%d-%H%M%S')}"
            while aside.exists():  # two resumes within a second: never move onto a kept state
                aside = aside.with_name(aside.name + "-")
            shutil.move(str(tune_path), str(aside))
            if options.resume and changed:
                print(f"Tune's saved state moved to {aside.name}; the trials run with {', '.join(changed)}")
            elif options.resume:
                print(
                    f"Tune's saved state moved to {aside.name}; trials run at most "
                    f"{options.max_concurrent} at a time"
                )
        tuner = tune.Tuner(
            trainable,
            param_space={"trial": tune.grid_search([t.id for t in trials])},
            tune_config=tune.TuneConfig(
                max_concurrent_trials=options.max_concurrent,
                reuse_actors=True,  # a trial's actor only waits on its raps train: no state to carry over
                trial_dirname_creator=_dirname,
                trial_name_creator=_dirname,
            ),
            run_config=tune.RunConfig(
                name="tune",
                storage_path=str(directory),
                failure_config=tune.FailureConfig(max_failures=exp.max_failures),
                verbose=options.verbose,
            ),
        )
    tuner.fit()


def _outcome(directory: Path, trials: list[Trial]) -> SweepOutcome:
    done, failed, unfinished = [], {}, []
    for t in trials:
        state = directory / "trials" / t.id
        if (state / trial_files.DONE).exists():
            done.append(t.id)
        elif trial_files.read_json(state / trial_files.FAILURES):
            failed[t.id] = trial_files.read_json(state / trial_files.FAILURES)[-1]["error"]
        else:
            unfinished.append(t.id)
    return SweepOutcome(directory, done, failed, unfinished)


class _SigtermStop:
    """While the trials run: SIGTERM passes the stop on to every trial (`trial.request_stop`, seen on
    every node through the shared storage), writes results.csv at once (the grace before a SIGKILL can
    be short), waits for the trials' raps train to checkpoint and exit, then ends Tune's experiment as
    Ctrl+C does (SIGINT: Tune saves its state, the stopped trials stay unfinished). A second SIGTERM
    ends the driver at once (results.csv is written on the way out; each trial continues from its last
    complete checkpoint). The handler stays in place until `restore`, after Ray is shut down, so that
    a SIGTERM on the way out changes nothing but the exit status."""

    def __init__(self, directory: Path):
        self.directory, self.requested, self.forced, self._previous = directory, False, False, None
        self._fitting, self._stale = False, {}
        self._lock = threading.Lock()  # `_fitting` against the stop's SIGINT
        self.writing = threading.Lock()  # one results.csv writer at a time (they share a temporary file)

    def __enter__(self) -> _SigtermStop:
        # Lock files a trial of an earlier driver left (killed with it): no raps train of this one.
        self._stale = {p: self._stamp(p) for p in self._locks()}
        if self._previous is None and threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGTERM, self._handler)
        self._fitting = True
        return self

    def __exit__(self, *exc) -> None:
        with self._lock:
            self._fitting = False

    def restore(self) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)
            self._previous = None

    def _locks(self) -> list[Path]:
        return list((self.directory / "trials").glob(f"*/{trial_files.LOCK}"))

    @staticmethod
    def _stamp(path: Path):
        try:
            stat = path.stat()
        except OSError:
            return None
        return stat.st_ino, stat.st_mtime_ns  # a new launch replaces the file (a new inode)

    def _running(self) -> list[Path]:
        """The lock files of this driver's trials whose raps train may still run: not left by an earlier
        driver, and not of a process on this host that has exited (its trial's actor died with it)."""
        here = socket.gethostname()
        out = []
        for p in self._locks():
            lock = trial_files.read_json(p) if self._stale.get(p, -1) != self._stamp(p) else None
            if not isinstance(lock, dict):
                continue  # an earlier driver's, or gone since
            pid = lock.get("pid")
            if lock.get("host") == here and isinstance(pid, int) and pid > 0 and not trial_files._alive(pid):
                continue
            out.append(p)
        return out

    def _handler(self, signum, frame) -> None:
        if not self._fitting:  # Tune has returned: results.csv and the shutdown follow at once
            self.requested = True
            return
        if not self.requested:
            self.requested = True
            os.write(2, b"raps sweep: SIGTERM: stopping the trials at their next checkpoint\n")
            threading.Thread(target=self._stop, name="raps-sweep-stop", daemon=True).start()
        elif not self.forced:
            self.forced = True
            os.write(2, b"raps sweep: second SIGTERM: stopping now, without waiting for the trials\n")
            # Not SystemExit: raised inside a Ray wait, Ray turns it into SystemExit(1).
            raise KeyboardInterrupt

    def _stop(self) -> None:
        from raps.sweep.results import write_results

        trial_files.request_stop(self.directory)
        try:
            with self.writing:
                write_results(self.directory)
        except Exception as e:  # the final write still comes; the stop must go on
            print(f"raps sweep: results.csv not written yet: {type(e).__name__}: {e}")
        deadline = time.monotonic() + STOP_WAIT_S
        while self._running() and time.monotonic() < deadline:
            time.sleep(0.2)
        with self._lock:
            if self._fitting and not self.forced:
                os.kill(os.getpid(), signal.SIGINT)


def _import_ray():
    try:
        import ray
        from ray import tune  # noqa: F401
    except ImportError:
        raise SweepError("raps sweep runs on Ray Tune: pip install 'raps-rl[sweep]'") from None
    return ray


def run_sweep(exp: Experiment, options: SweepOptions) -> SweepOutcome:
    """Run the experiment's trials (those not done yet) and write results.csv and summary.csv."""
    ray = _import_ray()

    from raps.sweep.results import write_results

    check_storage(options.storage)
    trials = exp.trials()  # validated before Ray starts
    directory = sweep_directory(exp, options.storage)
    _check_directory(directory, exp, options)
    for source in options.reuse:
        if not (Path(source) / "sweep.json").is_file():
            raise SweepError(f"--reuse {source}: not a sweep directory or archive (no sweep.json)")
    if options.reuse:  # every source read now, before this sweep writes anything
        from raps.sweep.archive import reusable_trials

        try:
            reusable_trials(trials, [Path(s) for s in options.reuse])
        except ValueError as err:
            raise SweepError(str(err)) from None
    changed = _settings_changed(directory, exp) if options.resume else []
    cluster = connect(options)
    stopper = _SigtermStop(directory)
    created = not directory.exists()
    try:
        if options.replace and directory.exists() and not options.resume:
            aside = directory.with_name(f"{directory.name}.old-{time.strftime('%Y%m%d-%H%M%S')}")
            shutil.move(str(directory), str(aside))
            created = True
        _write_sweep_files(directory, exp, trials, cluster, options)
        try:
            _visible_on_every_node(directory, cluster["nodes"])
        except SweepError:
            if created:
                shutil.rmtree(directory, ignore_errors=True)
            raise
        if options.reuse:
            from raps.sweep.archive import reuse_finished

            for tid, source in reuse_finished(directory, trials, list(options.reuse)).items():
                print(f"reused {source} as {tid}")
        (directory / trial_files.STOP).unlink(missing_ok=True)  # a resumed sweep's trials run again
        try:
            with stopper:
                _fit(directory, exp, trials, options, changed)
        except KeyboardInterrupt:  # the stop's SIGINT (where Tune left Ctrl+C to Python), a second SIGTERM
            if not stopper.requested:
                raise
        finally:
            with stopper.writing:
                write_results(directory)
    finally:
        ray.shutdown()
        stopper.restore()
    outcome = _outcome(directory, trials)
    outcome.stopped = stopper.requested
    return outcome
