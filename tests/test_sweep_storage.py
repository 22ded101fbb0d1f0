"""`raps sweep --storage` takes file system paths only: a URI is refused before anything runs."""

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
