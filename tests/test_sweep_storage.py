"""`raps sweep --storage` takes file system paths only: a URI is refused before anything runs."""

import shutil
from pathlib import Path

import pytest

from raps.cli import main
from raps.sweep.runner import SweepError, check_storage

URIS = ["s3://bucket/x", "gs://bucket/sweeps", "file:///tmp/sweeps", "hdfs://namenode/x"]


@pytest.mark.parametrize("uri", URIS)
def test_a_uri_storage_is_refused_before_the_dry_run(uri, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["sweep", str(_experiment()), "--storage", uri, "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert f"--storage {uri}" in err and "file system path" in err and "not supported" in err
    assert not any(tmp_path.iterdir())  # no s3:/bucket/x directory either


@pytest.mark.parametrize("uri", URIS)
def test_the_runner_refuses_a_uri_also_after_path_collapsed_it(uri):
    for storage in (uri, Path(uri)):  # Path("s3://b/x") is "s3:/b/x"
        with pytest.raises(SweepError, match="not supported"):
            check_storage(storage)


@pytest.mark.parametrize("path", ["sweeps", "/shared/sweeps", "./runs:2026/x", "C:/sweeps", "a/b://c"])
def test_file_system_paths_pass(path):
    check_storage(path)


def _experiment() -> Path:
    return Path(__file__).resolve().parents[1] / "experiments" / "metaworld-six.yaml"


# A SPiRL experiment whose prior is named relative to where the sweep starts.
RELATIVE_PRIOR = """
name: relative-prior
base: {algo: sac, obs: state, control: spirl, total_steps: 20, video: false, device: cpu}
grid:
  task: [kitchen-slide-cabinet]
  prior: [priors/p]
  seed: [0]
scales: {cpu: {}, full: {}}
"""


def _prior(directory: Path) -> None:
    """A prior.json like `raps prior train --method spirl` writes (the checks before a sweep read only it)."""
    import json

    from raps.priors.base import FORMAT, PRIOR_FILE

    directory.mkdir(parents=True)
    record = {
        "format": FORMAT,
        "method": "spirl",
        "dataset": {"id": "kitchen-mixed-v0", "metadata": {"suite": "kitchen", "task": "kitchen-mixed"}},
        "state_dim": 60,
        "action_dim": 9,
        "latent_dim": 10,
        "latent_bound": 2.0,
        "steps_per_decision": 10,
    }
    (directory / PRIOR_FILE).write_text(json.dumps(record))


def test_a_resume_from_another_directory_is_refused_where_the_file_names_relative_paths(
    tmp_path, monkeypatch, capsys
):
    import json

    import yaml

    from raps.sweep.experiment import parse
    from raps.sweep.runner import SweepOptions, _check_directory

    started, elsewhere = tmp_path / "started", tmp_path / "elsewhere"
    for where in (started, elsewhere):  # both hold a priors/p: only one is the sweep's
        _prior(where / "priors" / "p")
    file = tmp_path / "relative-prior.yaml"
    file.write_text(RELATIVE_PRIOR)
    monkeypatch.chdir(started)
    exp = parse(yaml.safe_load(RELATIVE_PRIOR), "cpu")
    storage = tmp_path / "store"
    directory = storage / "relative-prior-cpu"
    directory.mkdir(parents=True)
    saved = {"fingerprint": exp.fingerprint(), "trials": {t.id: {"cwd": str(started)} for t in exp.trials()}}
    (directory / "sweep.json").write_text(json.dumps(saved))
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))

    monkeypatch.chdir(elsewhere)
    assert main(["sweep", str(file), "--storage", str(storage), "--resume"]) == 2
    err = capsys.readouterr().err
    assert f"was started from {started}" in err and "priors/p" in err and "run the resume from" in err
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing written

    options = SweepOptions(storage=storage, resume=True)
    monkeypatch.chdir(started)  # from where it started
    _check_directory(directory, exp, options)
    monkeypatch.chdir(elsewhere)
    (directory / "sweep.json").write_text(json.dumps({**saved, "trials": {}}))  # no trial records a place
    _check_directory(directory, exp, options)
    absolute = parse(yaml.safe_load(RELATIVE_PRIOR.replace("priors/p", str(started / "priors" / "p"))), "cpu")
    saved["fingerprint"] = absolute.fingerprint()
    (directory / "sweep.json").write_text(json.dumps(saved))
    _check_directory(directory, absolute, options)  # an absolute path means the same file from anywhere
    shutil.rmtree(started)
    (directory / "sweep.json").write_text(json.dumps({**saved, "fingerprint": exp.fingerprint()}))
    _check_directory(directory, exp, options)  # started on another machine: its directory is not here
