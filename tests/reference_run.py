"""The committed reference runs: short runs with gradient updates, one thread, the reproducible mode on,
whose metrics.csv and final weights' hash CI reruns and compares exactly (`tests/test_reference_run.py`).
`SAC` (tests/data/reference_run/) and a tiny `DREAMER` (tests/data/reference_run_dreamer/). Imported as
`reference_run` (pytest puts tests/ on sys.path).

Regenerate (only on purpose: a change that alters what SAC or Dreamer computes):
`.venv/bin/python tests/reference_run.py --write [sac|dreamer]` (about 25 s and 15 s of CPU; both when
none is named); commit the directory's files.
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
from dataclasses import dataclass
from pathlib import Path

from raps.machine import hash_tensors

DATA_ROOT = Path(__file__).parent / "data"
#: metrics.csv columns that measure the machine's speed and load, not what the run computed.
TIMING_COLUMNS = ("wall_time", "cpu_time", "cpu_share")


@dataclass(frozen=True)
class Reference:
    """One reference run: its `raps train` flags (all but --run-dir), the step of its final checkpoint,
    and the directory its committed files live in."""

    name: str
    data: Path
    args: tuple[str, ...]
    final_step: int

    def command(self, run_dir: Path, *extra: str) -> list[str]:
        return [sys.executable, "-m", "raps.cli", "train", *self.args, "--run-dir", str(run_dir), *extra]

    def run(self, run_dir: Path, *extra: str, pinned_by_parent: bool = False) -> Path:
        """`raps train` of the reference config into `run_dir`, in a fresh process. Unless
        `pinned_by_parent`, the mode's variables are removed from its environment first, so that
        `raps train` has to put them in place itself before torch loads."""
        from raps.machine import PINNED

        env = dict(os.environ)
        if not pinned_by_parent:
            for key in PINNED:
                env.pop(key, None)
        subprocess.run(self.command(run_dir, *extra), check=True, env=env, stdout=subprocess.DEVNULL)
        return run_dir

    def weights_hash(self, run_dir: Path, step: int | None = None) -> str:
        """`weights_hash` of the run's checkpoint at `step` (default: the final one)."""
        return weights_hash(run_dir, self.final_step if step is None else step)

    def reference(self) -> dict:
        """The committed reference.json."""
        return json.loads((self.data / "reference.json").read_text())

    def write(self) -> None:
        """Run the reference config and write its commit-ready files into `data`: metrics.csv and
        reference.json (command, weights hash, final step, the machine and the mode's status)."""
        import shutil
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            out = self.run(Path(tmp) / "run")
            record = launch(out)
            if not record["reproducible"]["in_effect"]:
                reason = record["reproducible"]["reason"]
                raise SystemExit(f"the reproducible mode is not in effect: {reason}")
            self.data.mkdir(parents=True, exist_ok=True)
            shutil.copy(out / "metrics.csv", self.data / "metrics.csv")
            reference = {
                "command": ["raps", "train", *self.args, "--run-dir", "RUN_DIR"],
                "weights_sha256": self.weights_hash(out),
                "final_step": self.final_step,
                "machine": {k: record[k] for k in ("description", "cpu", "python", "numpy", "torch")},
                "reproducible": record["reproducible"],
            }
            (self.data / "reference.json").write_text(json.dumps(reference, indent=2) + "\n")
        print(f"wrote {self.data}/metrics.csv and reference.json ({reference['weights_sha256'][:12]})")


#: 2,000 env steps of raw control with dense reward (returns that move with every weight), 1,500 SAC
#: updates of 128x128 networks on batches of 128: the MKL GEMMs and ATen kernels the mode pins.
SAC = Reference(
    "sac",
    DATA_ROOT / "reference_run",
    (
        "--task", "metaworld-drawer-close", "--algo", "sac", "--control", "raw", "--obs", "state",
        "--reward", "dense", "--total-steps", "2000", "--seed", "0", "--device", "cpu",
        "--log-every", "250", "--eval-every", "1000", "--eval-episodes", "1", "--checkpoint-every", "2000",
        "--no-video", "--no-progress", "--sac.learning-starts", "500", "--sac.batch-size", "128",
        "--sac.net-arch", "128", "128",
    ),
    2000,
)  # fmt: skip

#: Dreamer from state over primitives, tiny: 300 primitive steps in two envs (100 of random prefill),
#: an update every 2 steps after it (about 100 world-model and behaviour updates of 32-unit networks on
#: batches of 8 whole episodes), dense reward; two evaluations of one episode. The RSSM's sampling, the
#: imagined rollouts and the hybrid actor's REINFORCE gradients all go through the pinned kernels.
DREAMER = Reference(
    "dreamer",
    DATA_ROOT / "reference_run_dreamer",
    (
        "--task", "metaworld-drawer-close", "--algo", "dreamer", "--control", "primitives",
        "--obs", "state", "--reward", "dense", "--total-steps", "300", "--seed", "0", "--device", "cpu",
        "--log-every", "50", "--eval-every", "150", "--eval-episodes", "1", "--checkpoint-every", "300",
        "--no-video", "--no-progress", "--dreamer.prefill", "100", "--dreamer.n-envs", "2",
        "--dreamer.train-every", "2", "--dreamer.batch-size", "8", "--dreamer.model-hidden", "32",
        "--dreamer.deter", "32", "--dreamer.stoch", "8", "--dreamer.rssm-hidden", "32",
    ),
    300,
)  # fmt: skip

REFERENCES = {r.name: r for r in (SAC, DREAMER)}

# The SAC reference's names as they were before the Dreamer one (kept for callers of this module).
DATA, ARGS, FINAL_STEP = SAC.data, list(SAC.args), SAC.final_step


def command(run_dir: Path, *extra: str) -> list[str]:
    return SAC.command(run_dir, *extra)


def run(run_dir: Path, *extra: str, pinned_by_parent: bool = False) -> Path:
    return SAC.run(run_dir, *extra, pinned_by_parent=pinned_by_parent)


def rows(metrics: Path) -> list[dict]:
    """metrics.csv's rows without the timing columns."""
    with open(metrics) as f:
        return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in csv.DictReader(f)]


def _state_dicts(checkpoint: Path) -> list[tuple[str, dict]]:
    """(label, state dict) of everything a checkpoint trains: SAC/PPO's model.zip (the networks and the
    entropy coefficient), Dreamer's agent.pt (its parameters, the target value network included)."""
    import torch

    if (checkpoint / "model.zip").exists():
        with zipfile.ZipFile(checkpoint / "model.zip") as z:
            return [
                (m, torch.load(io.BytesIO(z.read(m)), map_location="cpu", weights_only=True))
                for m in ("policy.pth", "pytorch_variables.pth")
            ]
    agent = torch.load(checkpoint / "agent.pt", map_location="cpu", weights_only=False)
    return [("agent.pt:params", agent["params"])]


def weights_hash(run_dir: Path, step: int = FINAL_STEP) -> str:
    """sha256 over the checkpoint's trained tensors (`_state_dicts`): every tensor's name, dtype, shape
    and bytes, in name order (independent of the files' timestamps and pickling)."""
    digest = hashlib.sha256()
    for member, state in _state_dicts(run_dir / "checkpoints" / f"step_{step}"):
        hash_tensors(digest, state, prefix=f"{member}:")
    return digest.hexdigest()


def launch(run_dir: Path) -> dict:
    """The run's (last) launch record from its machine.json."""
    return json.loads((run_dir / "machine.json").read_text())["launches"][-1]


def write(data: Path = DATA) -> None:
    """The reference whose directory is `data` (default: SAC's) rerun and written (`Reference.write`)."""
    next(r for r in REFERENCES.values() if r.data == Path(data)).write()


if __name__ == "__main__":
    if not sys.argv[1:] or sys.argv[1] != "--write" or not set(sys.argv[2:]) <= set(REFERENCES):
        raise SystemExit(__doc__)
    for name in sys.argv[2:] or REFERENCES:
        REFERENCES[name].write()
