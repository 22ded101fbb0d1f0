"""scripts/compare_metrics.py, the before/after check of a refactor: it says "equal" only when there was
something to compare and all of it matched."""

from __future__ import annotations

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "compare_metrics.py"
spec = importlib.util.spec_from_file_location("compare_metrics", SCRIPT)
compare_metrics = importlib.util.module_from_spec(spec)
spec.loader.exec_module(compare_metrics)


def run(tmp_path: Path, name: str, text: str) -> Path:
    (tmp_path / name).mkdir()
    (tmp_path / name / "metrics.csv").write_text(text)
    return tmp_path / name


def test_equal_runs_pass_and_wall_clock_is_ignored(tmp_path):
    a = run(tmp_path, "a", "env_steps,wall_time,eval_success\n10,1.5,0.0\n20,3.0,1.0\n")
    b = run(tmp_path, "b", "env_steps,wall_time,eval_success,eval_usage_grasp\n10,9.9,0.0,1\n20,19.0,1.0,2\n")
    assert compare_metrics.main([str(a), str(b)]) == 0
    columns, only_b, problems = compare_metrics.compare(a, b)
    assert columns == ["env_steps", "eval_success"] and only_b == ["eval_usage_grasp"] and problems == []


def test_a_changed_value_or_row_count_fails(tmp_path):
    a = run(tmp_path, "a", "env_steps,eval_success\n10,0.0\n20,1.0\n")
    assert (
        compare_metrics.main([str(a), str(run(tmp_path, "b", "env_steps,eval_success\n10,0.0\n20,0.5\n"))])
        == 1
    )
    assert compare_metrics.main([str(a), str(run(tmp_path, "c", "env_steps,eval_success\n10,0.0\n"))]) == 1


def test_nothing_to_compare_is_not_equal(tmp_path):
    a = run(tmp_path, "a", "env_steps,eval_success\n10,0.0\n")
    header_only = run(tmp_path, "b", "env_steps,eval_success\n")
    disjoint = run(tmp_path, "c", "wall_time,other\n1.0,2\n")
    assert compare_metrics.main([str(a), str(header_only)]) == 1
    assert compare_metrics.main([str(a), str(disjoint)]) == 1
    assert compare_metrics.main([str(a)]) == 2
