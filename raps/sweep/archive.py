"""A sweep's portable record: its finished trials without checkpoints, small enough to keep with a report.

A sweep longer than one machine's life (a session that ends, a node that is given back) keeps its
storage only as long as that machine. The archive (`raps report SWEEP_DIR --out DIR --archive`, written
to `DIR/sweep/`) holds what the results need and what a resume needs to skip a finished trial:

    sweep.json, experiment.yaml, results.csv, summary.csv
    trials/<id>/trial.json, done.json          (the launches and the done marker)
    runs/<id>/config.json, metrics.csv, eval_*.json

Checkpoints, TensorBoard files, logs and Tune's state stay behind, and so do unfinished and failed
trials (they run again when the sweep continues). `raps report` reads an archive like any sweep
directory. To continue the sweep elsewhere, copy the archive to `<storage>/<name>-<scale>` and run
`raps sweep FILE --storage <storage> --resume`: the archived trials are skipped.

Archiving into an existing archive of the same experiment merges: a trial archived before and not
finished in this sweep directory is kept, so no finished result is ever dropped. An archive of another
experiment is replaced only by a sweep that took over every one of its finished trials with `--reuse`
(an experiment extended with another arm or more seeds): its records are kept in
`superseded/<name>-<scale>/`; any other experiment's archive is refused. The storage directory
is written as `sweeps` (the default storage; `sweeps/<name>-<scale>/...` below it), so that an archive
names no machine's paths."""

from __future__ import annotations

import json
import re
import shlex
import shutil
import time
from pathlib import Path

from raps.sweep import trial as trial_files

ARCHIVE = "sweep"
#: Where an archive keeps the records (sweep.json, experiment.yaml) of the archives it replaced.
SUPERSEDED = "superseded"
_TOP = ("experiment.yaml",)
_TRIAL_FILES = (trial_files.TRIAL, trial_files.DONE)
_RUN_FILES = ("config.json", "metrics.csv")


def _portable(text: str, directory: Path) -> str:
    # The storage directory (in commands such as `--storage /data/sweeps`) and every path under it.
    return re.sub(re.escape(str(directory.parent)) + r"(?![\w.-])", "sweeps", text)


def _portable_file(command: str) -> str:
    """`raps sweep FILE ...` with an absolute FILE (a checkout's path on the machine) written from its
    `experiments/` folder on (the repository's layout), or as its bare name outside one."""
    words = shlex.split(command)
    if len(words) > 2 and words[:2] == ["raps", "sweep"] and Path(words[2]).is_absolute():
        parts = Path(words[2]).parts
        last = max((i for i, part in enumerate(parts) if part == "experiments"), default=len(parts) - 1)
        words[2] = str(Path(*parts[last:]))
    return shlex.join(words)


def _same_experiment(earlier: dict | None, sweep: dict) -> bool:
    """Whether an archive's record and a sweep's are of one experiment: the same fingerprint, or (one
    recorded before fingerprints ignored the trials' order) the same name, scale and trial ids, which
    hash every setting of a trial."""
    if not isinstance(earlier, dict):
        return False
    if earlier.get("fingerprint") == sweep.get("fingerprint"):
        return True
    keys = ("name", "scale")
    trials = [r.get("trials") for r in (earlier, sweep)]
    return (
        all(isinstance(t, dict) for t in trials)
        and set(trials[0]) == set(trials[1])
        and all(earlier.get(k) == sweep.get(k) for k in keys)
    )


def _copy_text(src: Path, dst: Path, directory: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(_portable(src.read_text(), directory))


def _copy_sweep_record(directory: Path, building: Path) -> None:
    """sweep.json without the machine's launch directory of each trial (where its processes ran)."""
    sweep = json.loads(_portable((directory / "sweep.json").read_text(), directory))
    for spec in (sweep.get("trials") or {}).values():
        if isinstance(spec, dict):
            spec.pop("cwd", None)
    for invocation in sweep.get("invocations") or []:
        if isinstance(invocation, dict) and isinstance(invocation.get("command"), str):
            invocation["command"] = _portable_file(invocation["command"])
    trial_files.write_json(building / "sweep.json", sweep)


def _copy_run_config(src: Path, dst: Path, directory: Path) -> None:
    """config.json without the machine's absolute path of the run's prior (the path as given, relative to
    where the sweep started, and the prior.json hash that a resume checks stay)."""
    config = json.loads(_portable(src.read_text(), directory))
    if isinstance(config.get("prior"), dict):
        config["prior"].pop("absolute", None)
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(json.dumps(config, indent=2))


def _done_trials(directory: Path, sweep: dict) -> list[str]:
    return [t for t in sweep["trials"] if (directory / "trials" / t / trial_files.DONE).exists()]


def _copy_trial(src_dir: Path, dst_dir: Path, tid: str, directory: Path, dst_id: str | None = None) -> None:
    dst_id = dst_id or tid
    for name in _TRIAL_FILES:
        _copy_text(src_dir / "trials" / tid / name, dst_dir / "trials" / dst_id / name, directory)
    run = src_dir / "runs" / tid
    for path in [run / n for n in _RUN_FILES] + sorted(run.glob("eval_*.json")):
        if path.name == "config.json" and path.exists():
            _copy_run_config(path, dst_dir / "runs" / dst_id / path.name, directory)
        elif path.exists():
            _copy_text(path, dst_dir / "runs" / dst_id / path.name, directory)


def archive_sweep(directory: Path, out: Path) -> Path:
    """Write (or merge into) the archive `out/sweep` of the sweep in `directory`; returns its path."""
    from raps.sweep.results import write_results

    directory, out = Path(directory).resolve(), Path(out)
    sweep = trial_files.read_json(directory / "sweep.json")
    if sweep is None:
        raise ValueError(f"{directory} is not a sweep directory (no sweep.json)")
    target = out / ARCHIVE
    if target.resolve() == directory:
        raise ValueError(f"{directory} is already an archive; pass a sweep's storage directory")
    earlier = trial_files.read_json(target / "sweep.json") if target.exists() else None
    superseded = _superseded(target, earlier, directory, sweep) if target.exists() else None
    building = out / f".{ARCHIVE}.partial-{int(time.time())}"
    building.mkdir(parents=True)
    try:
        done = _done_trials(directory, sweep)
        for records in sorted((directory / SUPERSEDED).glob("*")):  # resumed from a copy of an archive
            if records.is_dir():
                shutil.copytree(records, building / SUPERSEDED / records.name, dirs_exist_ok=True)
        kept = (
            _keep_earlier(target, earlier, building, superseded, done, directory) if target.exists() else None
        )
        for tid in done:
            _copy_trial(directory, building, tid, directory)
        for name in _TOP:
            if (directory / name).exists():
                _copy_text(directory / name, building / name, directory)
        _copy_sweep_record(directory, building)
        (building / "runs").mkdir(exist_ok=True)
        write_results(building)
    except BaseException:
        shutil.rmtree(building, ignore_errors=True)
        raise
    if target.exists():
        old = out / f".{ARCHIVE}.replaced-{int(time.time())}"
        target.rename(old)
        building.rename(target)
        shutil.rmtree(old)
    else:
        building.rename(target)
    if kept is not None:
        kept = target / SUPERSEDED / kept.name
        print(
            f"{target} was the archive of {superseded}: this sweep took over every finished trial of it, "
            f"so it replaces it (its sweep.json and experiment.yaml are kept in {kept})"
        )
    return target


def _superseded(target: Path, earlier: dict | None, directory: Path, sweep: dict) -> str | None:
    """None where the archive `target` is this experiment's (a merge); the name of the experiment it
    is of where this sweep took over all its finished trials (a replacement); else a ValueError."""
    if _same_experiment(earlier, sweep):
        return None
    left = _not_taken_over(target, earlier, directory, sweep)
    if left is None or left or not _done_trials(target, earlier):  # an empty archive: nothing taken over
        why = f" ({len(left)} of its finished trials are not this sweep's, e.g. {left[0]})" if left else ""
        raise ValueError(
            f"{target} exists and is not an archive of this experiment ({sweep['name']}, "
            f"{sweep['scale']} scale, the same trials){why}; archive into another --out, or run this "
            "experiment with --reuse of it so that its finished trials are taken over"
        )
    return sweep_label(target)


def _keep_earlier(
    target: Path, earlier: dict, building: Path, superseded: str | None, done: list[str], directory: Path
) -> Path | None:
    """Into the archive being built: the records of the archives `target` replaced before, then
    `target`'s own records where this archive replaces it (`superseded`), else (a merge) its finished
    trials that are not finished in this sweep. Returns where `target`'s records went, if it is replaced."""
    for records in sorted((target / SUPERSEDED).glob("*")):
        if records.is_dir():
            shutil.copytree(records, building / SUPERSEDED / records.name, dirs_exist_ok=True)
    if superseded is not None:
        place, n = building / SUPERSEDED / superseded, 1
        while place.exists():  # the same name and scale replaced before (its fingerprint differed)
            n += 1
            place = building / SUPERSEDED / f"{superseded}.{n}"
        place.mkdir(parents=True)
        for name in ("sweep.json", *_TOP):
            if (target / name).exists():
                shutil.copy2(target / name, place / name)
        return place
    for tid in _done_trials(target, earlier):
        if tid not in done:
            _copy_trial(target, building, tid, directory)
    return None


def _not_taken_over(target: Path, earlier: dict | None, directory: Path, sweep: dict) -> list[str] | None:
    """The finished trials of the archive `target` (another experiment's) that the sweep in
    `directory` did not take over as they are (a done trial whose trial.json says it was reused from
    that archive's sweep and trial, with the same metrics.csv); None if `target` is no archive."""
    if not isinstance(earlier, dict) or not isinstance(earlier.get("trials"), dict):
        return None
    label = sweep_label(target)
    takers: dict[str, list[str]] = {}
    for tid in _done_trials(directory, sweep):
        info = trial_files.read_json(directory / "trials" / tid / trial_files.TRIAL, {}) or {}
        origin = info.get("reused_from") if isinstance(info, dict) else None
        if isinstance(origin, dict) and origin.get("sweep") == label:
            takers.setdefault(origin.get("trial"), []).append(tid)

    def same_metrics(old: str, new: str) -> bool:
        paths = (target / "runs" / old / "metrics.csv", directory / "runs" / new / "metrics.csv")
        # As text: an archive's copy has plain newlines where the csv module wrote \r\n.
        return all(p.exists() for p in paths) and paths[0].read_text() == paths[1].read_text()

    return [
        t for t in _done_trials(target, earlier) if not any(same_metrics(t, new) for new in takers.get(t, []))
    ]


def _source_configs(source: Path) -> dict[str, tuple]:
    """Finished trials of a sweep directory or archive: trial id -> (train config, evaluations, the
    run's own config.json as raps train wrote it, or {})."""
    from raps.sweep import fields

    sweep = trial_files.read_json(source / "sweep.json")
    if sweep is None:
        raise ValueError(f"--reuse {source}: not a sweep directory or archive (no sweep.json)")
    out = {}
    for tid in _done_trials(source, sweep):
        spec = sweep["trials"][tid]
        saved = trial_files.read_json(source / "runs" / tid / "config.json", {}) or {}
        out[tid] = (fields.parse_argv(spec["argv"]), spec.get("evaluations", []), saved)
    return out


#: A run's config fields that say where and how it ran, not what it trained.
_RUN_FIELDS = ("run_dir", "resume", "progress")


def _ran_as(saved: dict, config) -> bool:
    """Whether the run's recorded config (config.json) is `config`: its argv read today could mean
    something else after a default changed. Fields the run did not record (added since) pass; a prior
    must be the same weights (its directory may have been trained again under the same path)."""
    import dataclasses

    from raps.sweep import fields

    if not saved:
        return True  # no config.json (an old archive): the argv is all there is
    want = json.loads(json.dumps(dataclasses.asdict(config), default=fields.plain))
    have = saved.get("config", {})
    if not _agrees(have, {k: v for k, v in want.items() if k not in _RUN_FIELDS}):
        return False
    prior, recorded = getattr(config, "prior", None), (saved.get("prior") or {}).get("weights_sha256")
    if prior and recorded:
        from raps.priors.base import read_info

        try:
            now = read_info(prior, finished=False).record.get("weights_sha256")
        except ValueError:
            return False
        return now is None or now == recorded
    return True


def _agrees(have: dict, want: dict) -> bool:
    for key, value in want.items():
        if key not in have:
            continue
        if isinstance(value, dict) and isinstance(have[key], dict):
            if not _agrees(have[key], value):
                return False
        elif have[key] != value:
            return False
    return True


def reusable_trials(
    trials: list, sources: list[Path], done: set[str] = frozenset()
) -> dict[str, tuple[Path, str]]:
    """Which of `trials` (those not in `done`) a finished trial of `sources` already ran: the same
    train config and the same evaluations. The first source that has one wins. Reads only; returns
    {trial id: (source directory, source trial id)}."""
    import dataclasses

    from raps.sweep import fields

    # Every source is read first, so a bad one is an error even when nothing is left to take.
    finished_by_source = {Path(s).resolve(): _source_configs(Path(s)) for s in sources}
    pending = [t for t in trials if t.id not in done]
    found: dict[str, tuple[Path, str]] = {}
    for source, finished in finished_by_source.items():
        for trial in list(pending):
            config = fields.build_config(trial.overrides)
            wanted = [dataclasses.asdict(e) for e in trial.evaluations]
            match = next(
                (
                    t
                    for t, (c, e, saved) in finished.items()
                    if c == config and e == wanted and _ran_as(saved, config)
                ),
                None,
            )
            if match is not None:
                found[trial.id] = (source, match)
                pending.remove(trial)
    return found


def sweep_label(source: Path) -> str:
    """A sweep's name as its live directory has it (<name>-<scale>), for its archive too."""
    sweep = trial_files.read_json(Path(source) / "sweep.json", {}) or {}
    return f"{sweep['name']}-{sweep['scale']}" if "name" in sweep and "scale" in sweep else Path(source).name


def done_trial_ids(directory: Path, trials: list) -> set[str]:
    """The trials of `trials` that are done in the sweep directory (none when it does not exist)."""
    return {t.id for t in trials if (Path(directory) / "trials" / t.id / trial_files.DONE).exists()}


def reuse_finished(directory: Path, trials: list, sources: list[Path]) -> dict[str, str]:
    """Copy in, as done, each trial of this sweep that is not done yet and whose train config and
    evaluations equal a finished trial's in one of `sources` (sweep directories or archives), so that
    the same run is never trained twice across experiments (e.g. an ablation's default arm, which is
    the single-task sweep's primitive cell). Only the records and metrics are copied, not checkpoints.
    Returns {trial id: "<source sweep>/<source trial id>"}."""
    directory = Path(directory)
    reused: dict[str, str] = {}
    for tid, (source, match) in reusable_trials(trials, sources, done_trial_ids(directory, trials)).items():
        state, run = directory / "trials" / tid, directory / "runs" / tid
        for path in (state, run):  # an earlier attempt of this sweep: set aside, never deleted
            if path.exists():
                path.rename(path.with_name(f"{path.name}.before-reuse-{int(time.time())}"))
        _copy_trial(source, directory, match, source, dst_id=tid)
        info = trial_files.read_json(state / trial_files.TRIAL, {}) or {}
        label = sweep_label(source)
        info.update({"id": tid, "reused_from": {"sweep": label, "trial": match}})
        trial_files.write_json(state / trial_files.TRIAL, info)
        reused[tid] = f"{label}/{match}"
    return reused
