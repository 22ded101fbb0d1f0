"""Every committed planner solution (docs/results/metaworld-50/plans/*.json, written by `raps plan
--save`) replays to success from a fresh reset under the sparse reward (5 primitives or fewer each,
10 where the name says -h10), at the placement its name gives (-t<task seed>)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from raps.plan import load, replay

PLANS = sorted((Path(__file__).resolve().parents[1] / "docs/results/metaworld-50/plans").glob("*.json"))


def test_there_are_committed_solutions():
    assert PLANS, "no plan files under docs/results/metaworld-50/plans"


@pytest.mark.parametrize("path", PLANS, ids=[p.stem for p in PLANS])
def test_committed_solution_replays_to_success(path):
    data = load(path)
    named = re.search(r"-t(\d+)(?:-h(\d+))?(?:-p\d+)?$", path.stem)
    assert named, f"{path.name}: not named <task>-t<task seed>[-h<horizon>][-p<planner seed>]"
    assert data["success"] and data["task_seed"] == int(named.group(1))
    assert (data["env"]["horizon"] or 5) == int(named.group(2) or 5)
    result = replay(data)
    assert result.success, f"{path.name}: {[s['primitive'] for s in result.steps]} did not succeed"
    assert [s["primitive"] for s in result.steps] == [s["primitive"] for s in data["steps"]]
