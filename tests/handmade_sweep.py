"""A sweep directory written by hand for the stage scripts' tests (scripts/more_seeds.py,
scripts/demos_arm.py): every trial of an experiment with two evaluations, the second after the first
update, at the success `success_of(params)` gives."""

from __future__ import annotations

import csv
import json
from pathlib import Path


def write_sweep(directory: Path, exp, success_of, unfinished: tuple = ()) -> Path:
    """Write `directory` as a sweep of `exp` (parsed): its trials done but those whose (task, control)
    is in `unfinished` (launched, not finished). Returns `directory`."""
    trials = {}
    for t in exp.trials():
        trials[t.id] = {"params": t.params, "argv": t.argv}
        run, state = directory / "runs" / t.id, directory / "trials" / t.id
        run.mkdir(parents=True)
        state.mkdir(parents=True)
        success, last = success_of(t.params), t.overrides["total_steps"]
        with open(run / "metrics.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=["env_steps", "updates", "eval_success", "eval_return"])
            writer.writeheader()
            writer.writerow({"env_steps": last // 2, "updates": 0, "eval_success": 0.0, "eval_return": 0.0})
            writer.writerow(
                {"env_steps": last, "updates": 5, "eval_success": success, "eval_return": success}
            )
        (state / "trial.json").write_text(json.dumps({"launches": [{"node_id": "n"}]}))
        if (t.params["task"], t.params["control"]) not in unfinished:
            (state / "done.json").write_text(json.dumps({"evaluations": {}}))
    sweep = {"name": exp.name, "scale": exp.scale, "axes": exp.axes, "fingerprint": exp.fingerprint()}
    (directory / "sweep.json").write_text(json.dumps({**sweep, "replicates": ["seed"], "trials": trials}))
    return directory
