"""The run layer: what a training run keeps on disk and how it is recorded, for every algorithm.

- `directory`: the run directory (create, resume, move aside) and the config's JSON round trip
- `checkpoints`: checkpoint directories, the latest-complete-checkpoint rule, counters, RNG state,
  replay buffers kept in the latest checkpoint only
- `metrics`: metrics.csv and its column names
- `recorder`: `RunRecorder`, the bookkeeping both trainers share (metrics rows, TensorBoard scalars,
  progress output, counters, when to evaluate and checkpoint)

It imports nothing from `raps.agents` or `raps.train` (imports run runs -> agents -> train) and no torch
at import time.
"""

from raps.runs.checkpoints import (
    checkpoint_step,
    drop_superseded,
    latest_checkpoint,
    read_counters,
    resume_file,
    rng_state,
    set_rng_state,
    write_checkpoint,
)
from raps.runs.directory import config_from_json, config_to_json, prepare_run_dir
from raps.runs.metrics import MetricsLog, eval_usage_row, eval_usage_tag
from raps.runs.recorder import RunRecorder, Schedule, TensorBoardScalars

__all__ = [
    "MetricsLog",
    "RunRecorder",
    "Schedule",
    "TensorBoardScalars",
    "checkpoint_step",
    "config_from_json",
    "config_to_json",
    "drop_superseded",
    "eval_usage_row",
    "eval_usage_tag",
    "latest_checkpoint",
    "prepare_run_dir",
    "read_counters",
    "resume_file",
    "rng_state",
    "set_rng_state",
    "write_checkpoint",
]
