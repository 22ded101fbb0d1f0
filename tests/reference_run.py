"""The committed reference run (tests/data/reference_run/): a short SAC run with gradient updates, one
thread, the reproducible mode on, whose metrics.csv and final weights' hash CI reruns and compares exactly
(`tests/test_reference_run.py`). Imported as `reference_run` (pytest puts tests/ on sys.path).

Regenerate (only on purpose: a change that alters what SAC computes):
`.venv/bin/python tests/reference_run.py --write` (about 25 s of CPU); commit the directory's files.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

DATA = Path(__file__).parent / "data" / "reference_run"
#: metrics.csv columns that measure the machine's speed and load, not what the run computed.
TIMING_COLUMNS = ("wall_time", "cpu_time", "cpu_share")
#: 2,000 env steps of raw control with dense reward (returns that move with every weight), 1,500 SAC
#: updates of 128x128 networks on batches of 128: the MKL GEMMs and ATen kernels the mode pins.
ARGS = [
    "--task", "metaworld-drawer-close", "--algo", "sac", "--control", "raw", "--obs", "state",
    "--reward", "dense", "--total-steps", "2000", "--seed", "0", "--device", "cpu",
    "--log-every", "250", "--eval-every", "1000", "--eval-episodes", "1", "--checkpoint-every", "2000",
    "--no-video", "--no-progress", "--sac.learning-starts", "500", "--sac.batch-size", "128",
    "--sac.net-arch", "128", "128",
]  # fmt: skip
FINAL_STEP = 2000


def command(run_dir: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "raps.cli", "train", *ARGS, "--run-dir", str(run_dir), *extra]


def run(run_dir: Path, *extra: str, pinned_by_parent: bool = False) -> Path:
    """`raps train` of the reference config into `run_dir`, in a fresh process. Unless
    `pinned_by_parent`, the mode's variables are removed from its environment first, so that `raps train`
    has to put them in place itself before torch loads."""
    from raps.machine import PINNED

    env = dict(os.environ)
    if not pinned_by_parent:
        for key in PINNED:
            env.pop(key, None)
    subprocess.run(command(run_dir, *extra), check=True, env=env, stdout=subprocess.DEVNULL)
    return run_dir


def rows(metrics: Path) -> list[dict]:
    """metrics.csv's rows without the timing columns."""
    with open(metrics) as f:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]


def weights_hash(run_dir: Path, step: int = FINAL_STEP) -> str:
    """sha256 over the final checkpoint's networks and entropy coefficient: every tensor's name, dtype,
    shape and bytes, in name order (independent of the zip's timestamps and pickling)."""
    import torch

    digest = hashlib.sha256()
    with zipfile.ZipFile(run_dir / "checkpoints" / f"step_{step}" / "model.zip") as z:
        for member in ("policy.pth", "pytorch_variables.pth"):
            state = torch.load(io.BytesIO(z.read(member)), map_location="cpu", weights_only=True)
            for name in sorted(state):
                t = state[name].detach().contiguous().cpu()
                digest.update(f"{member}:{name}:{t.dtype}:{tuple(t.shape)}".encode())
                digest.update(t.numpy().tobytes())
    return digest.hexdigest()


def launch(run_dir: Path) -> dict:
    """The run's (last) launch record from its machine.json."""
    return json.loads((run_dir / "machine.json").read_text())["launches"][-1]


def write(run_dir: Path) -> None:
    """Run the reference config and commit-ready files into DATA: metrics.csv, reference.json."""
    import shutil
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = run(Path(tmp) / "run")
        record = launch(out)
        if not record["reproducible"]["in_effect"]:
            raise SystemExit(f"the reproducible mode is not in effect: {record['reproducible']['reason']}")
        DATA.mkdir(parents=True, exist_ok=True)
        shutil.copy(out / "metrics.csv", DATA / "metrics.csv")
        reference = {
            "command": ["raps", "train", *ARGS, "--run-dir", "RUN_DIR"],
            "weights_sha256": weights_hash(out),
            "final_step": FINAL_STEP,
            "machine": {k: record[k] for k in ("description", "cpu", "python", "numpy", "torch")},
            "reproducible": record["reproducible"],
        }
        (DATA / "reference.json").write_text(json.dumps(reference, indent=2) + "\n")
    print(f"wrote {DATA}/metrics.csv and reference.json ({reference['weights_sha256'][:12]})")


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        raise SystemExit(__doc__)
    write(DATA)
