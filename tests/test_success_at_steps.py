"""scripts/success_at_steps.py: runs of unequal length compared at one env-step count."""

from __future__ import annotations

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "success_at_steps.py"
spec = importlib.util.spec_from_file_location("success_at_steps", SCRIPT)
success_at_steps = importlib.util.module_from_spec(spec)
spec.loader.exec_module(success_at_steps)


def _run(sweep: Path, tid: str, rows: list[tuple[int, str]]) -> None:
    (sweep / "runs" / tid).mkdir(parents=True)
    lines = ["env_steps,eval_success"] + [f"{steps},{success}" for steps, success in rows]
    (sweep / "runs" / tid / "metrics.csv").write_text("\n".join(lines) + "\n")


def test_the_last_evaluation_at_or_before_the_step_count_is_taken(tmp_path, capsys):
    rows = [(500, ""), (1000, "0.0"), (2000, "1.0"), (3000, "0.0")]
    _run(tmp_path, "s0_kitchen-kettle_none_0123abcd", rows)
    _run(tmp_path, "s1_kitchen-kettle_none_4567ef01", [(1000, "1.0"), (1500, "")])  # ended before 2,500
    assert success_at_steps.main([str(tmp_path), "2500"]) == 0
    assert capsys.readouterr().out.split() == ["kitchen-kettle_none", "s0:", "1.0", "s1:", "-"]
    metrics = tmp_path / "runs" / "s0_kitchen-kettle_none_0123abcd" / "metrics.csv"
    assert success_at_steps.success_at(metrics, 3000) == 0.0
    assert success_at_steps.success_at(metrics, 999) is None  # no evaluation that early


def test_bad_arguments_and_an_empty_sweep_are_errors(tmp_path, capsys):
    assert success_at_steps.main([str(tmp_path)]) == 2
    assert success_at_steps.main([str(tmp_path), "many"]) == 2
    assert success_at_steps.main([str(tmp_path), "100"]) == 1
    assert "no runs/" in capsys.readouterr().err
