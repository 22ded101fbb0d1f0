"""scripts/kitchen_sweeps.sh, the resumable order of the Kitchen and skill-baseline sweeps, run with a
stand-in for `raps` that records its commands and leaves the sweep directories a sweep would."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FAKE_RAPS = """#!/usr/bin/env bash
echo "$*" >> "$LOG"
if [ "$1" = sweep ]; then
  name=$(basename "$2" .yaml)
  [ "$name" = experiment ] && name=$(basename "$(dirname "$2")" -cpu)
  while [ $# -gt 0 ]; do [ "$1" = --storage ] && storage=$2; shift; done
  mkdir -p "$storage/$name-cpu" && echo '{}' > "$storage/$name-cpu/sweep.json"
fi
"""


def _run(tmp_path: Path, *args: str) -> tuple[subprocess.CompletedProcess, list[str]]:
    fake = tmp_path / "raps"
    fake.write_text(FAKE_RAPS)
    fake.chmod(0o755)
    log = tmp_path / "log"
    log.write_text("")
    env = {**os.environ, "RAPS": str(fake), "RESULTS": str(tmp_path / "results"), "LOG": str(log)}
    proc = subprocess.run(
        ["bash", str(ROOT / "scripts" / "kitchen_sweeps.sh"), *args],
        env=env,
        capture_output=True,
        text=True,
    )
    return proc, log.read_text().splitlines()


def _archive(tmp_path: Path, where: str) -> Path:
    path = tmp_path / "results" / where / "sweep"
    path.mkdir(parents=True)
    (path / "sweep.json").write_text(json.dumps({"name": where}))
    return path


def test_sweeps_continue_from_archives_reuse_earlier_sweeps_and_are_archived(tmp_path):
    storage = tmp_path / "storage"
    pilot = _archive(tmp_path, "kitchen/kitchen-pilot")
    single = _archive(tmp_path, "kitchen/kitchen-single")
    proc, log = _run(tmp_path, str(storage), "kitchen-single", "ablation-no-dummy")
    assert proc.returncode == 0, proc.stderr
    sweeps = [line for line in log if line.startswith("sweep ")]
    # kitchen-single goes on from its archive (copied into the storage) and takes the pilot's trials.
    assert sweeps[0].startswith("sweep experiments/kitchen-single.yaml --scale cpu")
    assert "--resume" in sweeps[0] and sweeps[0].endswith(f"--reuse {pilot}")
    assert (storage / "kitchen-single-cpu" / "sweep.json").read_text() == "{}\n"  # the sweep's own now
    assert single.is_dir()  # the archive itself is only read
    # The ablation starts fresh and takes kitchen-single's trials from its live directory.
    assert "--resume" not in sweeps[1] and sweeps[1].endswith(f"--reuse {storage}/kitchen-single-cpu")
    reports = [line for line in log if line.startswith("report ")]
    assert (
        f"report {storage}/kitchen-single-cpu --out {tmp_path}/results/kitchen/kitchen-single --archive"
        in reports
    )
    assert reports[-1].endswith(f"--out {tmp_path}/results/kitchen")  # the combined Kitchen report


def test_a_sweep_goes_on_with_the_experiment_file_it_started_with(tmp_path):
    storage = tmp_path / "storage"
    archived = _archive(tmp_path, "kitchen/kitchen-single")
    (archived / "experiment.yaml").write_text("name: kitchen-single\n")
    proc, log = _run(tmp_path, str(storage), "kitchen-single")
    assert proc.returncode == 0, proc.stderr
    (sweep,) = [line for line in log if line.startswith("sweep ")]
    assert sweep.startswith(f"sweep {storage}/kitchen-single-cpu/experiment.yaml --scale cpu")
    assert "--resume" in sweep


def test_archive_mode_reports_without_running_and_a_wrong_name_is_refused(tmp_path):
    storage = tmp_path / "storage"
    (storage / "skill-baselines-cpu").mkdir(parents=True)
    (storage / "skill-baselines-cpu" / "sweep.json").write_text("{}")
    proc, log = _run(tmp_path, "--archive", str(storage))
    assert proc.returncode == 0, proc.stderr
    assert log == [f"report {storage}/skill-baselines-cpu --out {tmp_path}/results/skill-baselines --archive"]
    proc, log = _run(tmp_path, str(storage), "kitchen-everything")
    assert proc.returncode == 2 and "no experiments/kitchen-everything.yaml" in proc.stderr and log == []
