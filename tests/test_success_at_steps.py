"""scripts/success_at_steps.py: runs of unequal length compared at one env-step count."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "success_at_steps.py"
spec = importlib.util.spec_from_file_location("success_at_steps", SCRIPT)
success_at_steps = importlib.util.module_from_spec(spec)
spec.loader.exec_module(success_at_steps)


def _sweep(directory: Path, runs: dict[str, tuple[dict, list[tuple[int, str]]]]) -> None:
    """A sweep directory with a sweep.json and each run's metrics.csv."""
    trials = {}
    for tid, (params, rows) in runs.items():
        trials[tid] = {"params": params}
        (directory / "runs" / tid).mkdir(parents=True)
        lines = ["env_steps,eval_success"] + [f"{steps},{success}" for steps, success in rows]
        (directory / "runs" / tid / "metrics.csv").write_text("\n".join(lines) + "\n")
    (directory / "sweep.json").write_text(json.dumps({"name": "unit", "scale": "cpu", "trials": trials}))


def test_the_last_evaluation_at_or_before_the_step_count_is_taken(tmp_path, capsys):
    rows = [(500, ""), (1000, "0.0"), (2000, "1.0"), (3000, "0.0")]
    kettle = {"task": "kitchen-kettle", "dummy": "none"}
    _sweep(
        tmp_path,
        {
            "s0_a": ({"seed": 0, **kettle}, rows),
            "s1_b": ({"seed": 1, **kettle}, [(1000, "1.0"), (1500, "")]),  # ended before 2,500
        },
    )
    assert success_at_steps.main([str(tmp_path), "2500"]) == 0
    assert capsys.readouterr().out.split() == ["kitchen-kettle_none", "s0:", "1.0", "s1:", "-"]
    parsed = [{"env_steps": str(s), "eval_success": v} for s, v in rows]
    assert success_at_steps.success_at(parsed, 3000) == 0.0
    assert success_at_steps.success_at(parsed, 999) is None  # no evaluation that early


def test_bad_arguments_and_a_directory_without_a_sweep_are_errors(tmp_path, capsys):
    assert success_at_steps.main([str(tmp_path)]) == 2
    assert success_at_steps.main([str(tmp_path), "many"]) == 2
    assert success_at_steps.main([str(tmp_path), "100"]) == 1
    assert "no sweep.json" in capsys.readouterr().err
