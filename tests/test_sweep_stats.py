"""Verdicts with uncertainty (raps.sweep.stats, raps.sweep.claims) on synthetic trials with known
answers, and per-trial late-window statistics (raps.sweep.results)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("rliable")

from raps.sweep import stats  # noqa: E402
from raps.sweep.claims import evaluate_claims  # noqa: E402
from raps.sweep.results import TrialRecord, trial_metrics  # noqa: E402

TASKS = ("t1", "t2", "t3")
SEEDS = (0, 1, 2)
GRID = {"task": list(TASKS), "control": ["primitives", "raw"], "seed": list(SEEDS)}
BEAT = {"claim": "c", "left": {"control": "primitives"}, "op": ">", "right": {"control": "raw"}}


def _curve(successes, every=1000, budget=None) -> TrialRecord:
    """A trial evaluated every `every` env steps (the first evaluation before any update)."""
    rows = []
    for i, s in enumerate(successes):
        step = every * (i + 1)
        rows.append(
            {"env_steps": str(step), "wall_time": str(step / 100), "updates": str(max(0, step - every))}
        )
        rows[-1]["eval_success"] = str(s)
    config = {"config": {"total_steps": budget or every * len(successes), "max_minutes": None}}
    return TrialRecord("t", {}, "done", rows=rows, config=config)


def _records(success_of) -> list[TrialRecord]:
    """Trials of every task x control x seed whose evaluation curve is `success_of(task, control, seed)`."""
    out = []
    for task in TASKS:
        for control in ("primitives", "raw"):
            for seed in SEEDS:
                record = _curve(success_of(task, control, seed))
                record.id, record.params = (
                    f"{task}-{control}-{seed}",
                    {"task": task, "control": control, "seed": seed},
                )
                out.append(record)
    return out


def test_one_last_lucky_evaluation_on_one_seed_is_not_a_win():
    # Primitives succeed only at their very last evaluation, on seed 0 of one task; raw is at 0.
    def curve(task, control, seed):
        lucky = control == "primitives" and task == "t1" and seed == 0
        return [0.0] * 9 + [1.0 if lucky else 0.0]

    records = _records(curve)
    for metric in ("late_success", "final_success"):
        (result,) = evaluate_claims([{**BEAT, "metric": metric}], list(GRID), GRID, records)
        assert result.holds != "holds", result
    (on_t1,) = evaluate_claims(
        [
            {
                **BEAT,
                "over": None,
                "left": {"control": "primitives", "task": "t1"},
                "right": {"control": "raw", "task": "t1"},
            }
        ],
        list(GRID),
        GRID,
        records,
    )
    assert on_t1.holds == "inconclusive"


def test_certain_success_against_certain_failure_holds_with_an_interval_that_excludes_a_tie():
    records = _records(lambda task, control, seed: [1.0 if control == "primitives" else 0.0] * 10)
    (result,) = evaluate_claims([BEAT], list(GRID), GRID, records)
    assert result.holds == "holds" and "tasks: 3 hold" in result.statistic
    assert "overall P(>) 1.00 [1.00, 1.00]" in result.statistic
    assert all(d.endswith("holds") for d in result.details)
    # The mean difference's interval excludes 0.
    left = [np.ones(3)] * 3
    diff = stats.interval(left + [np.zeros(3)] * 3, stats.difference(3), seed=0)
    assert diff.low > 0 and diff.point == 1.0


def test_equal_arms_are_inconclusive():
    rng = np.random.default_rng(7)
    curves = {(t, s): list(rng.choice([0.0, 1.0], size=10)) for t in TASKS for s in SEEDS}
    # The same curves for both arms, seeds shuffled between them.
    records = _records(lambda task, control, seed: curves[task, seed if control == "raw" else (seed + 1) % 3])
    (result,) = evaluate_claims([BEAT], list(GRID), GRID, records)
    assert result.holds == "inconclusive", result
    # Both arms at 0 everywhere: not a win (a certain tie excludes a strict improvement), and no loss.
    zeros = _records(lambda task, control, seed: [0.0] * 10)
    (result,) = evaluate_claims([BEAT], list(GRID), GRID, zeros)
    assert result.holds == "does not hold"
    (at_least,) = evaluate_claims([{**BEAT, "op": ">="}], list(GRID), GRID, zeros)
    assert at_least.holds == "holds"


def test_steps_to_threshold_do_not_depend_on_the_evaluation_cadence():
    # One success curve (a step from 0 to 1 at 12,300 env steps), evaluated every 500 and every 5,000.
    def success(step):
        return 1.0 if step >= 12_300 else 0.0

    fast = _curve([success(500 * (i + 1)) for i in range(60)], every=500)
    slow = _curve([success(5000 * (i + 1)) for i in range(6)], every=5000)
    a, b = trial_metrics(fast)["env_steps_to_0.5"], trial_metrics(slow)["env_steps_to_0.5"]
    assert 12_300 <= a <= 12_300 + 500 and 12_300 <= b <= 12_300 + 5000
    assert abs(a - b) <= 5000  # within one evaluation period of the slower cadence


def test_the_untrained_policy_never_reaches_a_threshold():
    # Success at the first evaluations, all before the first gradient update, then failure.
    record = _curve([1.0] * 3 + [0.0] * 7)
    for row in record.rows[:3]:
        row["updates"] = "0"
    m = trial_metrics(record)
    assert m["env_steps_to_0.5"] == math.inf and m["untrained_success"] == 1.0


def test_late_success_and_held_use_the_last_fifth_of_the_budget():
    record = _curve([0.0] * 8 + [1.0, 0.0], every=1000)  # budget 10,000 steps: evaluations at 8k-10k
    m = trial_metrics(record)
    assert m["late_evaluations"] == 3 and m["late_success"] == pytest.approx(1 / 3)
    assert m["held"] == pytest.approx(1 / 3) and m["final_success"] == 0.0
    assert trial_metrics(record, late_fraction=0.5)["late_evaluations"] == 6
    # A wall-clock budget: the window is the last fifth of its seconds.
    record.config = {"config": {"max_minutes": 1.0, "total_steps": 10**7}}  # 60 s; rows at 10..100 s
    assert trial_metrics(record)["late_evaluations"] == 6  # from 48 s of the budget on: 50..100 s


def test_bootstrap_intervals_are_seeded_and_the_statistics_are_rliables():
    from rliable import metrics

    rng = np.random.default_rng(0)
    strata = [rng.random(3) for _ in range(4)]
    a, b = (stats.interval(strata, stats.improvement(2), seed=5) for _ in range(2))
    assert a == b and a.low <= a.point <= a.high
    assert stats.interval(strata, stats.improvement(2), seed=6) != a or a.low == a.high
    x, y = rng.integers(0, 3, (5, 1)).astype(float), rng.integers(0, 3, (4, 1)).astype(float)
    assert stats.improvement(1)(x, y) == pytest.approx(metrics.probability_of_improvement(x, y))
    # Equal shares that floating point computed apart (a late success of 0.2 from two runs' evaluations)
    # tie, and count half, not as a win; a real difference still wins.
    apart = np.array([sum([0.0, 0.2, 0.4]) / 3]), np.array([sum([0.0, 0.0, 0.6]) / 3])
    assert apart[0][0] != apart[1][0] and stats.improvement(1)(*apart) == 0.5
    assert stats.improvement(1)(np.array([0.2 + 1e-6]), np.array([0.2])) == 1.0
    z = rng.random(17)
    assert stats.iqm(z) == pytest.approx(metrics.aggregate_iqm(z.reshape(-1, 1)))
    # NumPy's global generator is left alone.
    state = np.random.get_state()[1].copy()
    stats.interval(strata, stats.mean, seed=1)
    assert (np.random.get_state()[1] == state).all()


def test_aggregates_weigh_every_task_the_same_when_tasks_have_different_run_counts():
    # A later stage's seeds on one task: that task must not count three times in the aggregate.
    stage = [np.array([1.0, 1.0, 1.0]), np.array([0.0]), np.array([0.0])]
    assert stats.mean(*stage) == pytest.approx(1 / 3)
    # Each task a third of the weight: the middle half (0.25-0.75) holds 5/12 at 0 and 1/12 at 1.
    assert stats.iqm(*stage) == pytest.approx((1 / 12) / 0.5)
    # Equal weights in another layout: 4 tasks of 1, 2, 1, 2 runs whose task means are 0, 1, 2, 3.
    uneven = [np.array([0.0]), np.array([0.5, 1.5]), np.array([2.0]), np.array([3.0, 3.0])]
    assert stats.mean(*uneven) == pytest.approx(1.5)
    # Weights 1/4 each task: the middle half holds half of task 1's mass at 0.5 and 1.5 (1/8 each) and
    # task 2's 2.0 (1/4): (0.5/8 + 1.5/8 + 2.0/4) / (1/2) = 1.5.
    assert stats.iqm(*uneven) == pytest.approx(1.5)
    # Balanced strata: exactly the pooled statistics (rliable's), as before.
    rng = np.random.default_rng(1)
    balanced = [rng.random(3) for _ in range(5)]
    pooled = np.concatenate(balanced)
    assert stats.mean(*balanced) == pytest.approx(pooled.mean())
    assert stats.iqm(*balanced) == pytest.approx(stats.iqm(pooled))


def test_late_fraction_is_checked():
    from raps.sweep.results import check_late_fraction

    assert check_late_fraction(None) == 0.2
    for bad in (0, -0.1, 1.5, "x", True):
        with pytest.raises(ValueError, match="late fraction must be a number in"):
            check_late_fraction(bad)


def test_a_summary_mixes_runs_with_and_without_cpu_time():
    # Runs from before the CPU-time column beside runs with it, both reaching 0.5: the summary averages
    # cpu_time_to_0.5 over the runs that log it, and still counts both as reached.
    from raps.sweep.results import summary_rows

    old = _curve([0.0, 1.0, 1.0, 1.0])
    new = _curve([0.0, 1.0, 1.0, 1.0])
    for row in new.rows:
        row["cpu_time"] = str(float(row["wall_time"]) / 2)
    old.id, old.params = "old", {"task": "t1", "seed": 0}
    new.id, new.params = "new", {"task": "t1", "seed": 1}
    _, (row,) = summary_rows({"axes": ["task", "seed"], "replicates": ["seed"]}, [old, new])
    assert row["reached_0.5"] == "2/2" and float(row["cpu_time_to_0.5_mean"]) == 15.0
    assert float(row["wall_time_to_0.5_mean"]) == 30.0


def test_one_run_per_cell_is_never_decided():
    # One seed per task: 1.0 against 0.0 everywhere, but the bootstrap has no spread to resample.
    records = [r for r in _records(lambda t, c, s: [0.0] + [1.0 if c == "primitives" else 0.0] * 9)]
    one_seed = [r for r in records if r.params["seed"] == 0]
    grid = {**GRID, "seed": [0]}
    (result,) = evaluate_claims([BEAT], list(grid), grid, one_seed)
    assert result.holds == "inconclusive", result
    assert all("fewer than 2 runs" in d for d in result.details), result.details
    (against_number,) = evaluate_claims(
        [{"claim": "c", "left": {"control": "raw"}, "op": "<", "right": 0.5}], list(grid), grid, one_seed
    )
    assert against_number.holds == "inconclusive"
    (three,) = evaluate_claims([BEAT], list(GRID), GRID, records)
    assert three.holds == "holds"


def _many_tasks(success_of, tasks, seeds=(0,)) -> list[TrialRecord]:
    out = []
    for task in tasks:
        for control in ("primitives", "raw"):
            for seed in seeds:
                record = _curve(success_of(task, control, seed))
                record.id = f"{task}-{control}-{seed}"
                record.params = {"task": task, "control": control, "seed": seed}
                record.config = {**record.config, "config": {**record.config["config"], "task": task}}
                out.append(record)
    return out


def test_progress_and_solved_count_only_trained_evaluations():
    # A success before the first update is the untrained policy's: no progress.
    assert trial_metrics(_curve([1.0] + [0.0] * 9))["progress"] == 0.0
    late_luck = trial_metrics(_curve([0.0] * 5 + [0.2] + [0.0] * 4))
    assert late_luck["progress"] == 1.0 and late_luck["trained_best_success"] == 0.2
    assert late_luck["solved"] == 0.0
    # The last fifth of 10,000 steps: the evaluations at 8,000, 9,000 and 10,000.
    assert trial_metrics(_curve([0.0] * 7 + [0.8] * 3))["solved"] == 1.0
    assert trial_metrics(_curve([0.0] * 7 + [0.8, 0.8, 0.6]))["solved"] == 0.0  # late mean 0.73
    # (0.4 + 1.0 + 1.0) / 3 is 0.7999999999999999 in floating point: 0.8, solved.
    edge = trial_metrics(_curve([0.0] * 7 + [0.4, 1.0, 1.0]))
    assert edge["late_success"] < 0.8 and edge["solved"] == 1.0


def test_an_axis_no_side_pins_is_compared_cell_by_cell_not_pooled_as_seeds():
    # One seed per algo: pooling sac's and ppo's runs would make two "runs" per cell and decide.
    grid = {"task": list(TASKS), "control": ["primitives", "raw"], "algo": ["sac", "ppo"], "seed": [0]}
    records = []
    for task in TASKS:
        for control in ("primitives", "raw"):
            for algo in ("sac", "ppo"):
                record = _curve([0.0] * 5 + [1.0 if control == "primitives" else 0.0] * 5)
                record.id = f"{task}-{control}-{algo}"
                record.params = {"task": task, "control": control, "algo": algo, "seed": 0}
                records.append(record)
    (split,) = evaluate_claims([BEAT], list(grid), grid, records)
    assert "per algo: compared cell by cell" in split.test
    assert split.holds == "inconclusive" and "fewer than 2 runs" in split.details[0], split
    pinned = {
        **BEAT,
        "left": {"control": "primitives", "algo": "sac"},
        "right": {"control": "raw", "algo": "sac"},
    }
    assert "cell by cell" not in evaluate_claims([pinned], list(grid), grid, records)[0].test
    # With two seeds per algo each cell has its spread and the claim is decided.
    seeds = [dataclasses.replace(r, id=r.id + "-1", params={**r.params, "seed": 1}) for r in records]
    grid2 = {**grid, "seed": [0, 1]}
    assert evaluate_claims([BEAT], list(grid2), grid2, records + seeds)[0].holds == "holds"


def test_a_claim_across_tasks_resamples_tasks_and_decides_from_one_seed_each():
    tasks = [f"t{i:02d}" for i in range(40)]

    # Primitives make progress on 30 of 40 tasks, raw on 2: one seed each.
    def curve(task, control, seed):
        on = int(task[1:]) < (30 if control == "primitives" else 2)
        return [0.0] * 5 + [0.4 if on else 0.0] * 5

    records = _many_tasks(curve, tasks)
    grid = {"task": tasks, "control": ["primitives", "raw"], "seed": [0]}
    more = {"claim": "more", "metric": "progress", "left": {"control": "primitives"}, "op": ">",
            "right": {"control": "raw"}, "across": "task"}  # fmt: skip
    most_not = {"claim": "raw", "metric": "progress", "left": {"control": "raw"}, "op": "<", "right": 0.5,
                "across": "task"}  # fmt: skip
    up_to = {"claim": "43", "metric": "progress", "left": {"control": "primitives"}, "op": ">=",
             "right": 0.95, "across": "task"}  # fmt: skip
    r_more, r_raw, r_up = evaluate_claims([more, most_not, up_to], list(grid), grid, records)
    assert r_more.holds == "holds" and "difference over 40 tasks 0.70" in r_more.statistic, r_more
    assert "30.0 of 40 tasks" in r_more.statistic and "2.0 of 40 tasks" in r_more.statistic
    assert r_raw.holds == "holds", r_raw
    assert r_up.holds == "does not hold", r_up  # 0.75 with an interval below 0.95
    assert r_more.runs == "40 vs 40 (40 tasks)" and len(r_more.details) == 40
    # Equal arms: inconclusive or not holding, never holding.
    same = _many_tasks(lambda t, c, s: [0.0] * 5 + [0.4 if int(t[1:]) % 2 else 0.0] * 5, tasks)
    (r_same,) = evaluate_claims([more], list(grid), grid, same)
    assert r_same.holds == "does not hold", r_same  # a certain tie: difference 0 [0, 0]
    # A close call is inconclusive: 12 vs 9 tasks of 40.
    close = _many_tasks(lambda t, c, s: [0.0] * 5 + [0.4 if int(t[1:]) < (12 if c == "primitives" else 9)
                                                      else 0.0] * 5, tasks)  # fmt: skip
    (r_close,) = evaluate_claims([more], list(grid), grid, close)
    assert r_close.holds == "inconclusive", r_close
    # Seeded: the same statistic twice.
    assert evaluate_claims([more], list(grid), grid, close)[0].statistic == r_close.statistic
    # A sweep in progress (its records hold every trial, those not run yet as pending): undecided
    # until every task of the grid has finished runs on both sides.
    import dataclasses

    def pending_where(keep) -> list:
        return [r if keep(r) else dataclasses.replace(r, status="pending", rows=[]) for r in records]

    (partial,) = evaluate_claims([more], list(grid), grid, pending_where(lambda r: r.params["task"] < "t30"))
    assert partial.holds == "inconclusive" and "10 of 40 tasks lack finished runs" in partial.statistic
    raw_only = pending_where(lambda r: r.params["control"] == "raw" or r.params["task"] != "t00")
    assert evaluate_claims([more], list(grid), grid, raw_only)[0].holds == "inconclusive"
    # An arm that the sweep runs on some tasks only is compared on those: 30 tasks, decided.
    (subset,) = evaluate_claims([more], list(grid), grid, [r for r in records if r.params["task"] < "t30"])
    assert subset.holds == "holds", subset
    assert "difference over 30 tasks (of the grid's 40: those with trials of every side)" in subset.statistic
    assert subset.runs == "30 vs 30 (30 tasks)"
    one_side = [r for r in records if r.params["control"] == "raw" or r.params["task"] != "t00"]
    assert "over 39 tasks" in evaluate_claims([more], list(grid), grid, one_side)[0].statistic
    # ... and not waited for where only the other side runs.
    raw_waits = one_side + [dataclasses.replace(records[1], id="raw-more", status="pending", rows=[])]
    assert records[1].params == {"task": "t00", "control": "raw", "seed": 0}
    assert evaluate_claims([more], list(grid), grid, raw_waits)[0].holds == "holds"

    # A second seed planned on every task, finished on some: waited for (it enters the mean over tasks).
    def seed_one(keep_done) -> list:
        return [
            dataclasses.replace(r, id=r.id + "-s1", params={**r.params, "seed": 1})
            if keep_done(r)
            else dataclasses.replace(
                r, id=r.id + "-s1", params={**r.params, "seed": 1}, status="pending", rows=[]
            )
            for r in records
        ]

    everywhere = records + seed_one(lambda r: r.params["task"] >= "t02")
    (waiting,) = evaluate_claims([more], list(grid), grid, everywhere)
    assert waiting.holds == "inconclusive" and "4 trials of its sides have not finished" in waiting.statistic
    failed = [dataclasses.replace(r, status="failed") if r.status == "pending" else r for r in everywhere]
    assert evaluate_claims([more], list(grid), grid, failed)[0].holds == "holds"  # failed: not waited for
    # A later stage (more seeds on some tasks only) still running: its seeds never enter the mean over
    # tasks (the seeds every task has), so the claim is decided without waiting for them.
    staged = records + [r for r in seed_one(lambda r: False) if r.params["task"] in ("t00", "t01")]
    (staged_waiting,) = evaluate_claims([more], list(grid), grid, staged)
    assert staged_waiting.holds == "holds", staged_waiting
    assert "4 trials of its sides still to run, outside the seeds every task has" in staged_waiting.statistic
    assert staged_waiting.statistic.startswith(r_more.statistic.split(";")[0])
    # A failed trial is retried by a resume: it still plans its seed, so the others of that seed are
    # waited for (were it dropped, seed 1 would look absent from t00 and the claim decided too early).
    one_failed = [
        dataclasses.replace(r, status="failed")
        if r.params == {"task": "t00", "control": "primitives", "seed": 1}
        else r
        for r in everywhere
    ]
    (retried,) = evaluate_claims([more], list(grid), grid, one_failed)
    assert retried.holds == "inconclusive" and "3 trials of its sides have not finished" in retried.statistic
    # Tasks with no seed in common (seed 0 on some, 1 on others) keep every run, so a pending run of any
    # seed enters the statistic and is waited for.
    disjoint = [
        dataclasses.replace(r, params={**r.params, "seed": 1}) if int(r.params["task"][1:]) % 2 else r
        for r in records
    ]
    disjoint += [
        dataclasses.replace(r, id=r.id + "-s2", params={**r.params, "seed": 2}, status="pending", rows=[])
        for r in records
        if r.params["task"] == "t00"
    ]
    (no_common,) = evaluate_claims([more], list(grid), grid, disjoint)
    assert (
        no_common.holds == "inconclusive" and "2 trials of its sides have not finished" in no_common.statistic
    )
    # That stage done, its seeds without progress: the mean over tasks stays the seed every task has
    # (averaging the chosen tasks over 3 runs and the rest over 1 would bias it low).
    later = [
        dataclasses.replace(
            r, id=f"{r.id}-s{seed}", params={**r.params, "seed": seed}, rows=_curve([0.0] * 10).rows
        )
        for r in records
        if r.params["task"] in ("t00", "t01")
        for seed in (1, 2)
    ]
    (staged_done,) = evaluate_claims([more], list(grid), {**grid, "seed": [0, 1, 2]}, records + later)
    assert staged_done.statistic.startswith(r_more.statistic.split(";")[0]), staged_done
    assert "from seed 0, which every task has (8 later runs" in staged_done.statistic
    assert evaluate_claims([more], list(grid), grid, records)[0].statistic == r_more.statistic


def test_claims_across_tasks_are_checked():
    from raps.sweep.experiment import parse

    grid = {"task": ["metaworld-reach", "metaworld-push"], "control": ["primitives", "raw"]}
    base = {
        "name": "x",
        "grid": grid,
        "base": {"algo": "sac"},
        "scales": {"cpu": {"base": {"total_steps": 100}}},
    }
    claim = {"claim": "c", "metric": "progress", "left": {"control": "primitives"}, "op": ">",
             "right": {"control": "raw"}, "across": "task"}  # fmt: skip
    parse({**base, "claims": [claim]}, "cpu")
    for bad, message in (
        ({"across": "seed"}, "across must be 'task'"),
        ({"holds": "most"}, "do not apply to a claim across tasks"),
        ({"left": {"control": "primitives", "task": "metaworld-reach"}}, "cannot pick a task"),
        ({"metric": "progres"}, "unknown metric"),
    ):
        with pytest.raises(ValueError, match=message):
            parse({**base, "claims": [{**claim, **bad}]}, "cpu")


def test_the_per_task_figure_and_the_planner_ceiling(tmp_path):
    import json

    from raps.sweep.ceiling import load_ceiling
    from raps.sweep.figures import plot_task_counts, task_table

    tasks = [f"metaworld-t{i:02d}" for i in range(10)]
    records = _many_tasks(lambda t, c, s: [0.0] * 5 + [0.9 if c == "primitives" and t < "metaworld-t05"
                                                       else 0.0] * 5, tasks)  # fmt: skip
    sweep = {"name": "many", "scale": "cpu", "axes": ["task", "control", "seed"]}
    table = task_table(sweep, records)
    assert table["primitives"]["metaworld-t00"] == {
        "runs": 1.0,
        "late_success": 0.9,
        "progress": 1.0,
        "solved": 1.0,
    }
    from raps.sweep.figures import count_text

    assert count_text(table["primitives"]) == "solved 5, progress 5 of 10 tasks"
    # A task with more runs (a later stage's seeds) counts where any of them did, and the text says so.
    more = {
        **table["raw"],
        "metaworld-t09": {"runs": 3.0, "late_success": 0.0, "progress": 1 / 3, "solved": 0.0},
    }
    assert count_text(more) == "solved 0, progress 1 of 10 tasks (on any run)"
    plans = tmp_path / "plans"
    plans.mkdir()
    # name, task, horizon searched in, decisions it took, success, extra (start offset, another arm)
    saved = (("a.json", "metaworld-t00", None, 5, True, {}), ("b.json", "metaworld-t07", 10, 8, True, {}))
    saved += (("c.json", "metaworld-t08", None, 5, False, {}), ("d.json", "metaworld-t09", 10, 4, True, {}))
    saved += (("e.json", "metaworld-t01", 5, 3, True, {"reset": {"options": {"start_offset": [0.01] * 3}}}),)
    saved += (("f.json", "metaworld-t02", 5, 3, True, {"env": {"horizon": 5, "robot": "IIWA"}}),)
    for name, task, horizon, decisions, success, extra in saved:
        plan = {
            "format": "raps-plan/1",
            "task": task,
            "task_seed": 42,
            "success": success,
            "env": {"horizon": horizon},
            "actions": [[0.0] * 3] * decisions,
            **extra,
        }
        (plans / name).write_text(json.dumps(plan))
    ceiling = load_ceiling(plans)  # not from an offset start, nor on another arm
    assert set(ceiling) == {("metaworld-t00", 42), ("metaworld-t07", 42), ("metaworld-t09", 42)}
    assert ceiling[("metaworld-t07", 42)].horizon == 8
    assert ceiling[("metaworld-t09", 42)].horizon == 4  # found with 10 decisions, takes 4: fits 5
    path = plot_task_counts(
        sweep, records, tmp_path, ceiling={"metaworld-t00": 5, "metaworld-t07": 10}, horizon=5
    )
    assert path.name == "tasks.png" and path.stat().st_size > 10_000
    (tmp_path / "again").mkdir()
    marks = {"metaworld-t00": 5, "metaworld-t07": 10}
    again = plot_task_counts(sweep, records, tmp_path / "again", ceiling=marks, horizon=5)
    assert again.read_bytes() == path.read_bytes()
    assert plot_task_counts(sweep, records[:10], tmp_path) is None  # five tasks: no such figure
    (plans / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="not a plan file"):
        load_ceiling(plans)
    with pytest.raises(ValueError, match="not a directory"):
        load_ceiling(tmp_path / "missing")
