"""Experiment files, trial ids, results tables, claims and the report, without Ray (fast)."""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("yaml")

from raps.sweep import fields  # noqa: E402
from raps.sweep.claims import evaluate_claims  # noqa: E402
from raps.sweep.experiment import load, parse  # noqa: E402
from raps.sweep.results import (  # noqa: E402
    TrialRecord,
    load_records,
    summary_rows,
    trial_metrics,
    write_results,
)


@pytest.fixture(autouse=True)
def _fewer_resamples(monkeypatch):
    # These tests check the reports' shape and wording, not the bootstrap's precision (test_sweep_stats
    # does): a tenth of the resamples makes each report about twice as fast.
    from raps.sweep import stats

    monkeypatch.setattr(stats, "REPS", 200)


EXPERIMENTS = sorted(Path(__file__).resolve().parents[1].glob("experiments/*.yaml"))


def _data(**changes) -> dict:
    data = {
        "name": "unit",
        "base": {"algo": "sac", "obs": "state", "total_steps": 20, "sac.batch_size": 16},
        "grid": {"task": ["metaworld-drawer-close", "metaworld-reach"], "control": ["primitives", "raw"]},
        "scales": {"cpu": {"grid": {"seed": [0, 1]}}, "full": {"base": {"obs": "pixels"}}},
    }
    data.update(changes)
    return data


def test_fields_are_read_from_the_train_config_by_dotted_name():
    names = fields.settable_fields()
    # Nested configs flattened; fields another module adds show up without a list kept here.
    for name in ("task", "seed", "task_seed", "sac.batch_size", "ppo.n_envs", "dreamer.lambda_", "dummy"):
        assert name in names
    assert "run_dir" not in names and "resume" not in names


@pytest.mark.parametrize(
    "overrides",
    [
        {"task": "metaworld-sweep-into", "task_seed": None, "video": False},
        {"sac.net_arch": (64, 64), "dreamer.lambda_": 0.9, "sac.her": True, "max_minutes": 1.5},
        {"primitive_set": ("grasp", "lift"), "dummy": "none", "robot": None, "sac.gamma": 0.9},
    ],
)
def test_argv_round_trip_through_raps_train(overrides):
    cfg = fields.build_config(overrides)
    assert fields.parse_argv(fields.to_argv(overrides)) == cfg
    assert fields.overrides_from_argv(fields.to_argv(overrides)) == {
        k: v for k, v in overrides.items() if fields._get(fields.build_config({}), k) != v
    }


def test_scales_merge_and_trials_are_the_grid_product():
    cpu, full = parse(_data(), "cpu"), parse(_data(), "full")
    assert [len(e.trials()) for e in (cpu, full)] == [8, 4]
    assert cpu.replicates == ("seed",) and full.replicates == ()
    assert {t.params["seed"] for t in cpu.trials()} == {0, 1}
    assert all(t.overrides["obs"] == "pixels" for t in full.trials())


def test_trial_ids_are_deterministic_readable_and_change_with_any_setting():
    a, b = parse(_data(), "cpu").trials(), parse(_data(), "cpu").trials()
    assert [t.id for t in a] == [t.id for t in b]
    assert a[0].id.startswith("metaworld-drawer-close_primitives_s0_")
    changed = _data(base={"algo": "sac", "obs": "state", "total_steps": 21, "sac.batch_size": 16})
    assert not {t.id for t in a} & {t.id for t in parse(changed, "cpu").trials()}


def test_the_fingerprint_changes_with_the_trials_not_with_the_order_of_an_axis_s_values(tmp_path):
    import json

    from raps.sweep.archive import _same_experiment
    from raps.sweep.runner import SweepError, SweepOptions, _check_directory

    exp = parse(_data(), "cpu")
    grid = {"task": ["metaworld-reach", "metaworld-drawer-close"], "control": ["raw", "primitives"]}
    reordered = parse(_data(grid=grid), "cpu")
    ids, reordered_ids = [t.id for t in exp.trials()], [t.id for t in reordered.trials()]
    assert reordered_ids != ids and sorted(reordered_ids) == sorted(ids)
    assert reordered.fingerprint() == exp.fingerprint()
    changed = parse(
        _data(base={"algo": "sac", "obs": "state", "total_steps": 21, "sac.batch_size": 16}), "cpu"
    )
    assert changed.fingerprint() != exp.fingerprint()

    # A sweep recorded before fingerprints ignored the order: the grid's order, as its trials are listed.
    legacy = {"name": "unit", "scale": "cpu", "trials": dict.fromkeys(reordered_ids, {})}
    legacy["fingerprint"] = reordered.fingerprint(reordered_ids)
    assert legacy["fingerprint"] != exp.fingerprint()
    assert exp.matches(legacy) and reordered.matches(legacy) and not changed.matches(legacy)
    assert exp.matches({"fingerprint": exp.fingerprint()}) and not exp.matches(None)
    # Its archive merges a sweep of the same file started anew (the order-free fingerprint).
    fresh = {
        "name": "unit",
        "scale": "cpu",
        "trials": dict.fromkeys(ids, {}),
        "fingerprint": exp.fingerprint(),
    }
    assert _same_experiment(legacy, fresh)
    assert not _same_experiment(legacy, {**fresh, "trials": dict.fromkeys(ids[1:], {})})
    assert not _same_experiment(legacy, {**fresh, "scale": "full"}) and not _same_experiment(None, fresh)

    directory = tmp_path / "unit-cpu"
    directory.mkdir()
    options = SweepOptions(storage=tmp_path, resume=True)
    for record in (legacy, fresh):
        (directory / "sweep.json").write_text(json.dumps(record))
        _check_directory(directory, exp, options)  # resumes
        _check_directory(directory, reordered, options)
        with pytest.raises(SweepError, match="trials added or removed"):
            _check_directory(directory, changed, options)
    (directory / "sweep.json").write_text("null")
    with pytest.raises(SweepError, match="the experiment changed"):
        _check_directory(directory, exp, options)


def test_when_rules_set_fields_for_matching_trials_only():
    exp = parse(_data(when=[{"if": {"control": "raw"}, "set": {"horizon": 10}}]), "cpu")
    horizons = {t.params["control"]: t.overrides.get("horizon") for t in exp.trials()}
    assert horizons == {"primitives": None, "raw": 10}
    assert "--horizon" in next(t for t in exp.trials() if t.params["control"] == "raw").argv


def test_extra_grids_add_trials_over_some_axes_and_keep_the_grids_trials_as_they_are():
    plain = parse(_data(), "cpu")
    extra = [{"seed": [2, 3], "task": ["metaworld-reach"]}, {"seed": [0, 3], "control": ["raw"]}]
    exp = parse(_data(extra_grids=extra), "cpu")
    trials = exp.trials()
    # The grid's 8 trials first, unchanged (same ids: a sweep of the grid alone is reused as a part of
    # this one), then reach x both controls x {2, 3} (the axes' order), then raw x seed 3 on
    # drawer-close (seed 0 and reach's seed 3 raw are already there).
    assert [t.id for t in trials[:8]] == [t.id for t in plain.trials()]
    added = [(t.params["task"], t.params["control"], t.params["seed"]) for t in trials[8:]]
    assert added == [
        ("metaworld-reach", "primitives", 2),
        ("metaworld-reach", "primitives", 3),
        ("metaworld-reach", "raw", 2),
        ("metaworld-reach", "raw", 3),
        ("metaworld-drawer-close", "raw", 3),
    ]
    assert len({t.id for t in trials}) == len(trials) == 13
    assert exp.grid["seed"] == [0, 1, 2, 3] and exp.axes == plain.axes
    assert exp.fingerprint() != plain.fingerprint()
    # A claim may name a value only an extra grid has; a when rule applies to extra trials too.
    data = _data(extra_grids=extra, when=[{"if": {"seed": 3}, "set": {"horizon": 10}}])
    data["claims"] = [{"claim": "x", "left": {"seed": 3}, "op": ">", "right": {"seed": 0}}]
    assert {t.overrides.get("horizon") for t in parse(data, "cpu").trials() if t.params["seed"] == 3} == {10}
    for bad, match in (
        ({"extra_grids": [{"robot": ["UR5e"]}]}, r"extra_grids\[0\] names \['robot'\], not grid axes"),
        ({"extra_grids": [{}]}, r"extra_grids\[0\] is empty"),
        ({"extra_grids": {"seed": [4]}}, r"extra_grids must be a list"),
        ({"extra_grids": [{"task": ["metaworld-nope"]}]}, r"unknown task\(s\) \['metaworld-nope'\]"),
        ({"extra_grids": [{"seed": []}]}, r"grid axis 'seed' needs a non-empty list"),
    ):
        with pytest.raises(ValueError, match=match):
            parse(_data(**bad), "cpu")


def test_variants_are_named_sets_of_fields_on_the_variant_axis():
    variants = {
        "sac": {"algo": "sac"},
        "sac-si": {"algo": "sac", "sac.self_imitation": 5.0},
        "dreamer": {"algo": "dreamer", "dreamer.train_every": 2},
    }
    data = _data(base={"obs": "state", "total_steps": 20}, variants=variants)
    data["grid"] = {"task": ["metaworld-drawer-close"], "variant": list(variants)}
    data["when"] = [{"if": {"variant": "dreamer"}, "set": {"dreamer.prefill": 10}}]
    data["claims"] = [{"claim": "x", "left": {"variant": "sac-si"}, "op": ">", "right": {"variant": "sac"}}]
    trials = {t.params["variant"]: t for t in parse(data, "cpu").trials()}
    assert list(trials) == ["sac", "sac-si", "dreamer"]
    assert (
        trials["sac-si"].overrides["sac.self_imitation"] == 5.0
        and "sac.self_imitation" not in trials["sac"].overrides
    )
    assert (
        trials["dreamer"].overrides["dreamer.prefill"] == 10 and "variant" not in trials["dreamer"].overrides
    )
    assert "--sac.self-imitation" in trials["sac-si"].argv and trials["dreamer"].id.startswith(
        "metaworld-drawer-close_dreamer_s1_"
    )
    for bad, match in (
        (
            {"grid": {"variant": ["sac", "td3"]}},
            r"unknown variant\(s\) \['td3'\]; variants: \['sac', 'sac-si'",
        ),
        ({"variants": {**variants, "x": {"task": "metaworld-reach"}}}, r"variants.x sets grid axis 'task'"),
        ({"variants": {"x": {"sac.batch_sise": 1}}}, r"unknown field 'sac.batch_sise'"),
        ({"grid": {"task": ["metaworld-drawer-close"]}}, r"no 'variant' axis"),
    ):
        changed = {**data, **bad}
        if "variants" in bad and "x" in bad["variants"] and len(bad["variants"]) == 1:
            changed["grid"] = {"task": ["metaworld-drawer-close"], "variant": ["x"]}
            changed.pop("when"), changed.pop("claims")
        if "grid" in bad:
            changed.pop("when"), changed.pop("claims")
        with pytest.raises(ValueError, match=match):
            parse(changed, "cpu").trials()


@pytest.mark.parametrize(
    "changes,match",
    [
        (
            {"base": {"sac.batch_sise": 16}},
            r"unknown field 'sac.batch_sise'; did you mean one of \[.*'sac.batch_size'",
        ),
        (
            {"grid": {"task": ["metaworld-nope"]}},
            r"unknown task\(s\) \['metaworld-nope'\]; registered tasks: \[",
        ),
        (
            {"grid": {"control": ["primitives", "joystick"]}},
            r"control: 'joystick' is not allowed; choose one of",
        ),
        ({"base": {"total_steps": 2.5}}, r"total_steps: expected an integer"),
        ({"base": {"run_dir": "x"}}, r"set by the sweep"),
        ({"base": {"seed": 1}, "grid": {"seed": [0]}}, r"both a base field and a grid axis"),
        ({"resources": {"cpus": 0}}, r"resources.cpus must be a number > 0"),
        ({"resources": {"gpu": 1}}, r"unknown key\(s\) \['gpu'\]; allowed keys: \['cpus', 'gpus'\]"),
        ({"extra": 1}, r"unknown key\(s\) \['extra'\]"),
        ({"grid": {"task": []}}, r"non-empty list"),
        ({"when": [{"if": {"algo": "sac"}, "set": {}}]}, r"names 'algo', not a grid axis"),
        ({"base": {"algo": "sac", "sac.her": True}}, r"sac.her"),  # raps train's own validation
        (
            {"claims": [{"claim": "x", "left": {"control": "vices"}, "op": ">", "right": 0}]},
            r"not in the grid",
        ),
        (
            {"claims": [{"claim": "x", "metric": "nope", "left": {}, "op": ">", "right": 0}]},
            r"unknown metric",
        ),
        ({"claims": [{"claim": "x", "left": {}, "op": "=>", "right": 0}]}, r"op '=>' is not allowed"),
        # Post-training evaluations are checked before anything trains, not after each trial.
        ({"evaluations": [{"name": "a", "task": "metaworld-nope"}]}, r"evaluation 'a': .*metaworld-nope"),
        ({"evaluations": [{"name": "a", "robot": "IIWA"}]}, r"evaluation 'a': robot= applies to robosuite"),
        ({"replicates": "seed"}, r"replicates must be a list of grid axes, e.g. \[seed\], got 'seed'"),
        ({"when": {"if": {"control": "raw"}, "set": {}}}, r"when must be a list"),
    ],
)
def test_bad_experiments_are_rejected_naming_what_is_allowed(changes, match):
    data = _data(**changes)
    if "grid" in changes:
        data["grid"] = {**_data()["grid"], **changes["grid"]}
    with pytest.raises(ValueError, match=match):
        parse(data, "cpu").trials()


def test_an_unknown_scale_is_rejected():
    with pytest.raises(ValueError, match=r"scale 'gpu' is not allowed; choose one of \['cpu', 'full'\]"):
        parse(_data(), "gpu")
    with pytest.raises(ValueError, match=r"has no 'full' scale"):
        parse({**_data(), "scales": {"cpu": {}}}, "full")


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: p.stem)
@pytest.mark.parametrize("scale", ["cpu", "full"])
def test_every_experiment_file_is_valid_at_both_scales(path, scale):
    exp = load(path, scale)  # fields, values, tasks, rules and claims (the trials' own checks: below)
    assert exp.grid and exp.scale == scale
    if scale == "full":
        assert exp.base.get("obs") == "pixels" and exp.gpus > 0
    else:
        assert exp.base.get("obs") == "state" and exp.gpus == 0


def test_an_experiment_file_expands_into_valid_trials_with_a_cost():
    from raps.sweep.cost import dry_run_text

    exp = load(Path(__file__).resolve().parents[1] / "experiments" / "metaworld-six.yaml", "cpu")
    text = dry_run_text(exp, concurrency=2)
    assert len(exp.trials()) == 36 and "19 steps/s: docs/results/metaworld-50" in text
    assert "9.0 trial-hours" in text and "or 15 CPU min" in text  # 36 runs of 15 CPU minutes


def test_a_trial_without_a_measured_rate_is_bounded_by_its_time_budget():
    from raps.sweep.cost import trial_cost

    exp = load(Path(__file__).resolve().parents[1] / "experiments" / "kitchen-joint-velocity.yaml", "cpu")
    costs = [trial_cost(t) for t in exp.trials()]
    assert len(costs) == 2 and all(c.seconds == 15 * 60 for c in costs)
    assert all("no measured rate for sac joint_velocity state: its time budget" in c.source for c in costs)


def _record(tid, params, rows, status="done", evaluations=None):
    return TrialRecord(tid, params, status, rows=rows, evaluations=evaluations or {})


def _rows(successes, steps=10, extra=None):
    out = []
    for i, s in enumerate(successes):
        row = {"env_steps": str(steps * (i + 1)), "wall_time": str(1.5 * (i + 1)), "updates": str(5 * i)}
        row.update({"eval_success": "" if s is None else str(s), **(extra or {})})
        out.append(row)
    return out


def test_trial_metrics_final_best_and_first_reach():
    m = trial_metrics(_record("a", {}, _rows([0.0, None, 0.6, 1.0, 0.2])))
    assert (m["final_success"], m["best_success"]) == (0.2, 1.0)
    # Reached where the running mean of 3 evaluations after the first update (0.6, 1.0, 0.2) first gets
    # there, dated at that window's middle evaluation; the first evaluation (0 updates) never counts.
    assert (m["env_steps_to_0.5"], m["wall_time_to_0.5"], m["updates_to_0.5"]) == (40.0, 6.0, 15.0)
    assert m["env_steps_to_0.9"] == math.inf and m["final_env_steps"] == 50.0
    assert m["untrained_success"] == 0.0
    assert trial_metrics(_record("b", {}, _rows([0.0, 0.4])))["env_steps_to_0.5"] == math.inf


def test_summary_averages_over_seeds_and_counts_failures():
    sweep = {"axes": ["task", "seed"], "replicates": ["seed"]}
    records = [
        _record("a", {"task": "t", "seed": 0}, _rows([0.0, 1.0])),
        _record("b", {"task": "t", "seed": 1}, _rows([0.5, 0.5])),
        _record("c", {"task": "t", "seed": 2}, _rows([0.0]), status="failed"),
        _record("d", {"task": "t", "seed": 3}, [], status="pending"),
    ]
    _, (row,) = summary_rows(sweep, records)
    # A pending trial of a sweep in progress is neither finished nor failed.
    assert (row["trials"], row["finished"], row["failures"]) == (4, 2, 1)
    assert float(row["final_success_mean"]) == 0.75
    assert float(row["final_success_std"]) == pytest.approx(math.sqrt(0.125))
    # Two evaluations after the first update are fewer than the 3-evaluation window: not reached.
    assert row["reached_0.5"] == "0/2" and row["env_steps_to_0.5_mean"] == ""
    # Late success (no budget recorded: the last fifth of each run, at least its last evaluation).
    assert float(row["late_success_mean"]) == 0.75 and float(row["held_mean"]) == 1.0


def _claim_records():
    out = []
    for task, prim, raw in (("t1", 1.0, 0.0), ("t2", 0.8, 0.2), ("t3", 0.0, 0.5)):
        for seed in (0, 1):
            out.append(
                _record(
                    f"{task}p{seed}", {"task": task, "control": "primitives", "seed": seed}, _rows([prim])
                )
            )
            out.append(
                _record(f"{task}r{seed}", {"task": task, "control": "raw", "seed": seed}, _rows([raw]))
            )
    return out


@pytest.mark.parametrize(
    "claim,holds,statistic",
    [
        # t1 1.0 vs 0.0 and t2 0.8 vs 0.2 on both seeds hold with certainty, t3 0.0 vs 0.5 does not.
        (
            {"left": {"control": "primitives"}, "op": ">", "right": {"control": "raw"}},
            "holds",
            "tasks: 2 hold, 0 inconclusive, 1 do not (needs 2 of 3); overall P(>) 0.67 [0.67, 0.67]",
        ),
        (
            {"left": {"control": "primitives"}, "op": ">", "right": {"control": "raw"}, "holds": "all"},
            "does not hold",
            "tasks: 2 hold",
        ),
        ({"left": {"control": "raw"}, "op": ">", "right": 0.4, "holds": 1}, "holds", "tasks: 1 hold"),
        (
            {"left": {"control": "primitives", "task": "t2"}, "op": "~", "right": 0.85, "tolerance": 0.1},
            "holds",
            "mean 0.80 [0.80, 0.80]",
        ),
        (
            {"left": {"control": "primitives"}, "op": "<", "right": {"control": "raw"}, "over": None},
            "does not hold",
            "P(<) 0.33 [0.33, 0.33]",
        ),
    ],
)
def test_claims_are_checked_per_task_against_the_finished_trials(claim, holds, statistic):
    grid = {"task": ["t1", "t2", "t3"], "control": ["primitives", "raw"], "seed": [0, 1]}
    (result,) = evaluate_claims([{"claim": "c", **claim}], list(grid), grid, _claim_records())
    assert result.holds == holds and result.statistic.startswith(statistic), result


def test_a_claim_without_finished_trials_is_not_tested():
    grid = {"task": ["t1"], "control": ["primitives", "raw"]}
    records = [_record("a", {"task": "t1", "control": "primitives"}, _rows([1.0]), status="failed")]
    claim = {"claim": "c", "left": {"control": "primitives"}, "op": ">", "right": {"control": "raw"}}
    assert evaluate_claims([claim], list(grid), grid, records)[0].holds == "not tested"


def _fake_sweep(directory: Path, with_usage: bool, name: str = "unit", claims: list | None = None) -> None:
    """A sweep directory as `raps sweep` leaves it, with hand-written run directories."""
    data = _data(
        name=name,
        claims=claims
        or [
            {"claim": "prims win", "left": {"control": "primitives"}, "op": ">", "right": {"control": "raw"}}
        ],
    )
    data["base"]["max_minutes"] = 1.0
    exp = parse(data, "cpu")
    import yaml

    directory.mkdir(parents=True)
    (directory / "experiment.yaml").write_text(yaml.safe_dump(data))
    trials = {}
    for i, t in enumerate(exp.trials()):
        trials[t.id] = {"params": t.params, "argv": t.argv, "command": t.command(directory / "runs" / t.id)}
        run, state = directory / "runs" / t.id, directory / "trials" / t.id
        run.mkdir(parents=True)
        state.mkdir(parents=True)
        usage = {"eval_usage_grasp": "3", "eval_usage_lift": "2", "eval_unique_primitives": "2.0"}
        columns = ["env_steps", "wall_time", "updates", "eval_success", "eval_return"]
        columns += list(usage) if with_usage else []
        success = 1.0 if t.params["control"] == "primitives" else 0.0
        with open(run / "metrics.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns)
            writer.writeheader()
            for step in (10, 20):
                writer.writerow(
                    {
                        "env_steps": step,
                        "wall_time": step / 10 + i,
                        "updates": step // 2,
                        "eval_success": success * step / 20,
                        "eval_return": 4 * success * step / 20 - step / 10,
                        **(usage if with_usage else {}),
                    }
                )
        (state / "done.json").write_text(json.dumps({"evaluations": {}}))
        launch = {"node_id": "n1", "node_ip": "1.2.3.4", **({"machine": "CPU-A, 2 cores"} if i % 2 else {})}
        if i == 1:  # one trial in the reproducible mode: its rerun needs only the vendor and torch build
            cpu, torch = {"vendor": "GenuineIntel"}, {"torch": "2.13.0"}
            launch.update(reproducible=True, machine_record={"cpu": cpu, "torch": torch})
        (state / "trial.json").write_text(json.dumps({"launches": [launch]}))
    sweep = {
        "name": name,
        "scale": "cpu",
        "axes": exp.axes,
        "replicates": ["seed"],
        "trials": trials,
        "invocations": [{"command": "raps sweep unit.yaml", "cluster": {"nodes": [], "ray": "x"}}],
    }
    (directory / "sweep.json").write_text(json.dumps(sweep))


@pytest.mark.parametrize("with_usage", [True, False])
def test_report_writes_the_figures_tables_and_claims(tmp_path, with_usage):
    from raps.sweep.report import write_report

    _fake_sweep(tmp_path / "s", with_usage)
    report = write_report(tmp_path / "s", tmp_path / "out")
    text = report.read_text()
    # primitives 1.0 vs raw 0.0 late in training on both tasks: late_success 0.75 vs 0.0 per seed.
    assert "| prims win |" in text and "| **holds** |" in text
    assert "raps sweep unit.yaml" in text and "raps train" in text
    # Each finished, time-budgeted trial gets the step-budget command that reproduces it exactly.
    # ... with the trial's torch threads (one per CPU it held), on which its floating-point results depend.
    # (The reproducible mode's trial pins one thread itself: no prefix.)
    prefix = "OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 raps train "
    exact = [line for line in text.splitlines() if "-exact " in line and "raps train" in line]
    assert len(exact) == 8 and all("--total-steps 20 " in c and "--max-minutes" not in c for c in exact)
    assert (
        sum(c.startswith(prefix) for c in exact) == 7 and sum(c.startswith("raps train") for c in exact) == 1
    )
    # ... in the kernel mode each ran in: the runs from before the mode rerun without it.
    assert all(c.endswith("--no-reproducible") == c.startswith(prefix) for c in exact)
    # ... grouped by what the machine must match: the CPU each ran on (half of these records name
    # theirs) with its threads, or in the reproducible mode the CPU vendor and torch build.
    block = text[text.index("To reproduce a finished trial") :]
    assert "# same CPU kind and thread count as it ran on: CPU-A, 2 cores\n" in block
    assert "# same CPU kind and thread count as it ran on: not recorded (see Machine below)\n" in block
    assert (
        "# reproducible mode: any x86-64 CPU with AVX2 from GenuineIntel, torch 2.13.0 (ran on CPU-A" in block
    )
    figures = {p.name for p in (tmp_path / "out").glob("*.png")}
    assert {
        "curves_env_steps.png",
        "curves_wall_time.png",
        "curves_updates.png",
        "final_success.png",
    } <= figures
    assert ("usage_primitives.png" in figures) == with_usage and (
        "unique_primitives.png" in figures
    ) == with_usage
    assert ("No primitive-usage figures" in text) != with_usage
    rows = list(csv.DictReader(open(tmp_path / "s" / "results.csv")))
    assert len(rows) == 16 and {r["status"] for r in rows} == {"done"}


def test_runs_without_primitives_have_no_primitive_usage(tmp_path):
    from raps.suites.base import CONTROLS
    from raps.sweep.figures import _usage_columns
    from raps.sweep.results import LOW_LEVEL_CONTROLS, TrialRecord, trial_metrics

    assert set(LOW_LEVEL_CONTROLS) == set(CONTROLS) - {"primitives"}
    for control in LOW_LEVEL_CONTROLS:  # each action reports the control's name as its primitive
        row = {"env_steps": "10", "eval_success": "0.0", "eval_unique_primitives": "1.0"}
        record = TrialRecord("t", {}, "done", rows=[{**row, f"eval_usage_{control}": "25"}])
        assert _usage_columns([record]) == [] and "final_unique_primitives" not in trial_metrics(record)
    record = TrialRecord("t", {}, "done", rows=[{**row, "eval_usage_grasp": "20", "eval_usage_lift": "5"}])
    assert _usage_columns([record]) == ["eval_usage_grasp", "eval_usage_lift"]
    metrics = trial_metrics(record)
    assert metrics["final_unique_primitives"] == 1.0 and metrics["final_usage:grasp"] == 0.8


def test_primitives_used_equally_often_share_their_rank():
    from raps.sweep.results import TrialRecord, trial_metrics

    counts = {"grasp": "0", "lift": "3", "push": "3", "pull": "4", "drop": "0", "release": "0"}
    row = {"env_steps": "10", "eval_success": "0.0", "eval_unique_primitives": "3.0"}
    row.update({f"eval_usage_{name}": c for name, c in counts.items()})
    metrics = trial_metrics(TrialRecord("t", {}, "done", rows=[row]))
    ranks = {name: metrics[f"final_usage_rank:{name}"] for name in counts}
    # pull first; lift and push tie for 2nd-3rd; the three never called tie for 4th-6th, whatever
    # their column order.
    assert ranks == {"pull": 1.0, "lift": 2.5, "push": 2.5, "grasp": 5.0, "drop": 5.0, "release": 5.0}
    assert sum(ranks.values()) == sum(range(1, 7))


def test_figure_colours_tell_every_kitchen_primitive_apart():
    import matplotlib.colors

    from raps.primitives import PRIMITIVE_NAMES
    from raps.sweep.figures import _colors

    colours = _colors(list(PRIMITIVE_NAMES))
    assert len({matplotlib.colors.to_hex(c) for c in colours.values()}) == len(PRIMITIVE_NAMES) >= 12


def test_an_arm_added_later_takes_a_new_colour_and_the_others_keep_theirs():
    from raps.sweep.figures import arm_colors
    from raps.sweep.results import TrialRecord

    def record(task, control, variant):
        params = {"task": task, "control": control, "variant": variant, "seed": 0}
        return TrialRecord(id=f"{task}_{control}_{variant}", params=params, status="done")

    lines = ["control", "variant"]
    grid = [record(t, c, "rl") for t in ("a", "b") for c in ("raw", "primitives")]
    before = arm_colors(grid, lines)
    after = arm_colors(grid + [record("b", "primitives", "demos")], lines)
    # The experiment's order, not the alphabet's: raw was listed first, and the new arm comes last.
    assert list(before) == ["raw, rl", "primitives, rl"]
    assert after == {**before, "primitives, demos": "C2"} and before["raw, rl"] == "C0"


def _without_figures(monkeypatch) -> None:
    """REPORT.md without drawing its figures (tests of its text; the figures have their own tests)."""
    from raps.sweep import report

    for name in ("plot_curves", "plot_usage", "plot_aggregates"):
        monkeypatch.setattr(report, name, lambda *args, **kwargs: [])
    for name in ("plot_unique", "plot_task_counts"):
        monkeypatch.setattr(report, name, lambda *args, **kwargs: None)
    monkeypatch.setattr(report, "plot_final_bars", lambda sweep, records, out: out / "final_success.png")


def test_report_embeds_the_hand_written_reading_and_never_writes_it(tmp_path, monkeypatch):
    from raps.sweep.report import write_report

    _without_figures(monkeypatch)
    _fake_sweep(tmp_path / "s", with_usage=False)
    out = tmp_path / "out"
    out.mkdir()
    reading = (
        "# Reading it\n\nPrimitives win here.\n\n## Why\n\n```\n# a shell comment\n```\n"
        "~~~~\n# tilde fence\n```\n# still code\n~~~~\n#42 is a seed, not a heading\n###### h6\n"
    )
    (out / "READING.md").write_text(reading)
    text = write_report(tmp_path / "s", out).read_text()
    assert "## Reading (written by hand: READING.md)" in text and "Primitives win here." in text
    # Its headings go one level down, its title goes, and code blocks (either fence) stay as written.
    assert "### Why" in text and "# Reading it" not in text and "\n# a shell comment\n" in text
    assert "\n# tilde fence\n" in text and "\n# still code\n" in text
    assert "\n#42 is a seed, not a heading\n" in text and "\n###### h6\n" in text
    # The summary table beside the report is the sweep's current one.
    assert (out / "summary.csv").read_text() == (tmp_path / "s" / "summary.csv").read_text()
    assert text.index("## Reading") < text.index("## Trials")
    write_report(tmp_path / "s", out)
    assert (out / "READING.md").read_text() == reading
    # Without one, or with only a title, no reading section.
    assert "## Reading" not in write_report(tmp_path / "s", tmp_path / "bare").read_text()
    (out / "READING.md").write_text("# Only a title\n\n")
    assert "## Reading" not in write_report(tmp_path / "s", out).read_text()


def test_a_combined_report_gathers_each_sweeps_report_claims_and_summary(tmp_path):
    from raps.sweep.combined import write_combined_report

    _fake_sweep(tmp_path / "a", with_usage=True, name="study-single")
    _fake_sweep(tmp_path / "b", with_usage=False, name="study-ablation")
    import yaml

    experiment = tmp_path / "a" / "experiment.yaml"
    data = yaml.safe_load(experiment.read_text())
    experiment.write_text(yaml.safe_dump({**data, "description": "Two tasks,\n  two controls."}))
    # One finished trial of the first sweep has a post-training evaluation (its policy on another arm).
    done = sorted((tmp_path / "a" / "trials").glob("*/done.json"))[0]
    done.write_text(json.dumps({"evaluations": {"on-ur5e": {"success": 0.4, "episodes": 20}}}))
    out = tmp_path / "out"
    out.mkdir()
    (out / "READING.md").write_text("# Reading\n\nBoth sweeps agree.\n")
    text = write_combined_report([tmp_path / "a", tmp_path / "b"], out, archive=True).read_text()
    # Each sweep's row says what it is, from its experiment file's description.
    assert "| cpu | Two tasks, two controls. | 8/8 |" in text
    # Each sweep has its own full report and archive under its name.
    for name in ("study-single", "study-ablation"):
        assert (out / name / "REPORT.md").is_file() and (out / name / "sweep" / "sweep.json").is_file()
        assert f"[{name}]({name}/REPORT.md)" in text and f"| {name} | prims win |" in text
        assert f"]({name}/curves_env_steps.png)" in text
    assert (out / "study-single" / "usage_primitives.png").is_file()
    assert "](study-single/usage_primitives.png)" in text
    assert "Both sweeps agree." in text and text.index("## Reading") < text.index("## Sweeps")
    # The stacked summary has every cell of both sweeps, named by its experiment.
    rows = list(csv.DictReader(open(out / "summary.csv")))
    assert [r["experiment"] for r in rows] == ["study-single"] * 4 + ["study-ablation"] * 4
    single = list(csv.DictReader(open(out / "study-single" / "summary.csv")))
    assert [r["final_success_mean"] for r in rows[:4]] == [r["final_success_mean"] for r in single]
    assert (out / "READING.md").read_text() == "# Reading\n\nBoth sweeps agree.\n"
    # The post-training evaluation is tabled in that sweep's report and in the combined one, once.
    assert "## Post-training evaluations" in (out / "study-single" / "REPORT.md").read_text()
    # (its cell has 2 seeds done, 1 of them evaluated)
    assert text.count("| seeds | on-ur5e |") == 1 and "| 2 | 0.40 (0.40) |" in text


def test_a_combined_report_refuses_an_experiment_given_twice_or_a_non_sweep(tmp_path):
    from raps.sweep.combined import write_combined_report

    _fake_sweep(tmp_path / "a", with_usage=False, name="same")
    _fake_sweep(tmp_path / "b", with_usage=False, name="same")
    with pytest.raises(ValueError, match="same experiment .same."):
        write_combined_report([tmp_path / "a", tmp_path / "b"], tmp_path / "out")
    (tmp_path / "c").mkdir()
    with pytest.raises(ValueError, match="not a sweep directory"):
        write_combined_report([tmp_path / "a", tmp_path / "c"], tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_raps_report_takes_several_sweeps_into_one_out_directory(tmp_path, capsys):
    from raps.cli import main

    _fake_sweep(tmp_path / "a", with_usage=False, name="one")
    _fake_sweep(tmp_path / "b", with_usage=False, name="two")
    assert main(["report", str(tmp_path / "a"), str(tmp_path / "b")]) == 2
    assert "--out is needed with several sweep directories" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "REPORT.md").is_file() and (tmp_path / "r" / "two" / "REPORT.md").is_file()
    assert main(["report", str(tmp_path / "a")]) == 0  # one sweep: its report beside it, as before
    assert (tmp_path / "a" / "report" / "REPORT.md").is_file()


def test_committed_sweep_archives_are_not_git_ignored():
    # An ignore rule for run directories once matched the archives' runs/ too, and a sweep continued from
    # the committed archive lost its first trials' metrics.
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        pytest.skip("not a git checkout")
    paths = [
        "docs/results/some-sweep/sweep/runs/trial_s0_0123abcd/metrics.csv",
        "docs/results/some-sweep/sweep/runs/trial_s0_0123abcd/config.json",
        "docs/results/some-sweep/sweep/trials/trial_s0_0123abcd/done.json",
        "docs/results/some-sweep/sweep/sweep.json",
        # ... and a study's sweeps, one directory down (docs/results/kitchen/<name>/sweep/)
        "docs/results/some-study/some-sweep/sweep/runs/trial_s0_0123abcd/metrics.csv",
    ]
    out = subprocess.run(["git", "check-ignore", *paths], cwd=root, capture_output=True, text=True)
    assert out.returncode == 1 and out.stdout == "", f"ignored by .gitignore: {out.stdout}"
    # ... while a user's own runs/ and sweeps/ stay out of git.
    ignored = subprocess.run(["git", "check-ignore", "runs/x/metrics.csv", "sweeps/x/sweep.json"], cwd=root)
    assert ignored.returncode == 0


def test_results_rows_copy_each_trials_metrics(tmp_path):
    _fake_sweep(tmp_path / "s", with_usage=True)
    write_results(tmp_path / "s")
    rows = list(csv.DictReader(open(tmp_path / "s" / "results.csv")))
    for row in rows:
        run = tmp_path / "s" / "runs" / row["trial_id"]
        own = [r for r in csv.DictReader(open(run / "metrics.csv")) if r["env_steps"] == row["env_steps"]]
        assert len(own) == 1 and all(row[k] == v for k, v in own[0].items())


def test_a_trial_resumes_from_the_checkpoint_raps_train_would(tmp_path):
    from raps.sweep.trial import latest_checkpoint_step

    try:
        from raps.runs import latest_checkpoint
    except ImportError:  # before run directories got their own module
        from raps.train import latest_checkpoint

    assert latest_checkpoint_step(tmp_path) is None and latest_checkpoint(tmp_path) is None
    for step, complete in ((10, True), (20, True), (100, True), (110, False)):
        path = tmp_path / "checkpoints" / f"step_{step}"
        path.mkdir(parents=True)
        if complete:
            (path / "counters.json").write_text("{}")
    assert latest_checkpoint_step(tmp_path) == 100 == int(latest_checkpoint(tmp_path).name.split("_")[1])


def test_an_archive_writes_the_storage_as_sweeps_and_leaves_other_paths():
    from raps.sweep.archive import _portable

    directory = Path("/data/store/exp-cpu")
    text = '["--storage", "/data/store"] /data/store/exp-cpu/runs/a /data/store2/x /data/storey'
    assert (
        _portable(text, directory)
        == '["--storage", "sweeps"] sweeps/exp-cpu/runs/a /data/store2/x /data/storey'
    )


def test_the_exact_command_of_a_timed_trial_sets_its_reached_steps():
    from raps.sweep.report import exact_command

    command = ["raps", "train", "--total-steps", "10000000", "--max-minutes", "15.0", "--seed", "1"]
    command += ["--run-dir", "sweeps/x-cpu/runs/t1", "--no-progress"]
    assert exact_command(command, 12670) == [
        "raps", "train", "--total-steps", "12670", "--seed", "1",
        "--run-dir", "sweeps/x-cpu/runs/t1-exact", "--no-progress",
    ]  # fmt: skip
    assert exact_command(["raps", "train", "--max-minutes", "1"], 5) == [
        "raps",
        "train",
        "--total-steps",
        "5",
    ]


def test_reuse_takes_finished_trials_with_the_same_train_config_from_another_sweep(tmp_path):
    from raps.sweep.archive import reuse_finished

    source = tmp_path / "single"
    _fake_sweep(source, with_usage=False)  # its trials: 2 tasks x {primitives, raw} x 2 seeds, done
    data = _data(
        base={"algo": "sac", "obs": "state", "total_steps": 20, "sac.batch_size": 16, "max_minutes": 1.0}
    )
    data["grid"] = {"task": ["metaworld-drawer-close", "metaworld-reach"], "dummy": ["3dof", "none"]}
    exp = parse(data, "cpu")  # an ablation: the default 3-DOF dummy arm is the source's primitive cell
    directory = tmp_path / "ablation"
    (directory / "runs" / exp.trials()[0].id).mkdir(parents=True)  # an earlier attempt: set aside
    reused = reuse_finished(directory, exp.trials(), [source])
    assert set(reused) == {t.id for t in exp.trials() if t.params["dummy"] == "3dof"} and len(reused) == 4
    src = json.loads((source / "sweep.json").read_text())["trials"]
    for tid, origin in reused.items():
        src_id = origin.split("/")[1]
        assert src[src_id]["params"]["control"] == "primitives"
        assert {k: v for k, v in src[src_id]["params"].items() if k != "control"} == {
            k: v for k, v in next(t for t in exp.trials() if t.id == tid).params.items() if k != "dummy"
        }
        assert (directory / "runs" / tid / "metrics.csv").read_text() == (
            source / "runs" / src_id / "metrics.csv"
        ).read_text()
        assert (directory / "trials" / tid / "done.json").exists()
        assert (
            json.loads((directory / "trials" / tid / "trial.json").read_text())["reused_from"]["trial"]
            == src_id
        )
    assert len(list((directory / "runs").glob("*.before-reuse-*"))) == 1
    assert reuse_finished(directory, exp.trials(), [source]) == {}  # done now: nothing more to take


def test_an_extended_experiment_replaces_the_archive_it_took_over_and_nothing_else(tmp_path, capsys):
    """An experiment that reused every finished trial of an archive (the same grid with another arm)
    archives over it and keeps its records; one that did not take every trial over is refused."""
    from raps.sweep.archive import archive_sweep, reuse_finished

    extra = "zz-extra-arm_s0_00000000"  # the extended experiment's own trial

    def extended(where: Path, take: int) -> Path:
        # The earlier sweep's grid under another name, `take` of its trials taken over from the archive
        # with --reuse (the others run here), and one trial of its own.
        _fake_sweep(where, with_usage=False, name="unit-plus")
        data = _data(name="unit-plus")
        data["base"]["max_minutes"] = 1.0
        trials = sorted(parse(data, "cpu").trials(), key=lambda t: t.id)[:take]
        for t in trials:
            shutil.rmtree(where / "trials" / t.id)
            shutil.rmtree(where / "runs" / t.id)
        assert len(reuse_finished(where, trials, [archive])) == take
        record = json.loads((where / "sweep.json").read_text())
        first = sorted(record["trials"])[0]
        record["trials"][extra] = record["trials"][first]
        shutil.copytree(where / "trials" / first, where / "trials" / extra)
        shutil.copytree(where / "runs" / first, where / "runs" / extra)
        (where / "trials" / extra / "trial.json").write_text(json.dumps({"launches": [{"node_id": "n2"}]}))
        (where / "sweep.json").write_text(json.dumps({**record, "fingerprint": "plus"}))
        return where

    source = tmp_path / "sweeps" / "unit-cpu"
    _fake_sweep(source, with_usage=False)
    record = json.loads((source / "sweep.json").read_text())
    (source / "sweep.json").write_text(json.dumps({**record, "fingerprint": "unit"}))
    empty = tmp_path / "empty" / "sweep"  # another experiment's archive with nothing finished
    empty.mkdir(parents=True)
    (empty / "sweep.json").write_text(json.dumps({**record, "name": "other", "fingerprint": "o"}))
    with pytest.raises(ValueError, match="is not an archive of this experiment"):
        archive_sweep(source, empty.parent)
    archive = archive_sweep(source, tmp_path / "docs")
    before = sorted(p.name for p in (archive / "trials").iterdir())

    partial = extended(tmp_path / "sweeps" / "partial-cpu", take=len(before) - 1)
    with pytest.raises(ValueError, match=r"not an archive of this experiment .*1 of its finished trials"):
        archive_sweep(partial, tmp_path / "docs")
    assert json.loads((archive / "sweep.json").read_text())["name"] == "unit"  # untouched
    changed = extended(tmp_path / "sweeps" / "changed-cpu", take=len(before))
    metrics = changed / "runs" / before[0] / "metrics.csv"
    metrics.write_text(metrics.read_text() + "30,9.0,15,1.0,1.0\n")  # not the run the archive holds
    with pytest.raises(ValueError, match="1 of its finished trials are not this sweep's"):
        archive_sweep(changed, tmp_path / "docs")

    plus = extended(tmp_path / "sweeps" / "unit-plus-cpu", take=len(before))
    archive = archive_sweep(plus, tmp_path / "docs")
    assert "was the archive of unit-cpu" in capsys.readouterr().out
    assert json.loads((archive / "sweep.json").read_text())["name"] == "unit-plus"
    assert sorted(p.name for p in (archive / "trials").iterdir()) == [*before, extra]
    kept = archive / "superseded" / "unit-cpu"
    assert json.loads((kept / "sweep.json").read_text())["name"] == "unit"
    assert (kept / "experiment.yaml").exists()
    archive_sweep(plus, tmp_path / "docs")  # the same experiment again: a merge that keeps the records
    assert (archive / "superseded" / "unit-cpu" / "sweep.json").exists()
    # Resumed elsewhere from a copy of the archive and archived into a new directory: the records go too.
    elsewhere = tmp_path / "elsewhere" / "unit-plus-cpu"
    shutil.copytree(archive, elsewhere)
    assert (archive_sweep(elsewhere, tmp_path / "new") / "superseded" / "unit-cpu" / "sweep.json").exists()


def test_reuse_takes_a_run_only_if_its_recorded_config_is_the_trial_s(tmp_path):
    """A run's argv read with today's defaults may mean another config than the one it ran (a default
    changed since): its config.json, as raps train wrote it, must agree too."""
    import dataclasses

    from raps.sweep import fields
    from raps.sweep.archive import reusable_trials

    source = tmp_path / "single"
    _fake_sweep(source, with_usage=False)
    exp = parse(
        _data(
            base={"algo": "sac", "obs": "state", "total_steps": 20, "sac.batch_size": 16, "max_minutes": 1.0}
        ),
        "cpu",
    )
    for t in exp.trials():  # as raps train records them (run_dir, resume and progress say how it ran)
        config = dataclasses.asdict(fields.build_config(t.overrides))
        config.update(run_dir=f"runs/{t.id}", resume=True, progress=False)
        (source / "runs" / t.id / "config.json").write_text(
            json.dumps({"config": config}, default=fields.plain)
        )
    assert len(reusable_trials(exp.trials(), [source])) == len(exp.trials())
    changed = exp.trials()[0]
    record = json.loads((source / "runs" / changed.id / "config.json").read_text())
    record["config"]["sac"]["gamma"] = 0.9  # it ran with another default than today's
    record["config"].pop("eval_count", None)  # a field added since: passes
    (source / "runs" / changed.id / "config.json").write_text(json.dumps(record))
    found = reusable_trials(exp.trials(), [source])
    assert changed.id not in found and len(found) == len(exp.trials()) - 1


def test_dry_run_leaves_reused_and_done_trials_out_of_its_estimate(tmp_path, capsys):
    import yaml

    from raps.cli import main

    source = tmp_path / "single"
    _fake_sweep(source, with_usage=False)  # 2 tasks x {primitives, raw} x 2 seeds, done
    data = _data(
        name="ablation",
        base={"algo": "sac", "obs": "state", "total_steps": 20, "sac.batch_size": 16, "max_minutes": 1.0},
    )
    data["grid"] = {"task": ["metaworld-drawer-close", "metaworld-reach"], "dummy": ["3dof", "none"]}
    path = tmp_path / "ablation.yaml"
    path.write_text(yaml.safe_dump(data))
    storage = tmp_path / "storage"
    argv = ["sweep", str(path), "--dry-run", "--storage", str(storage), "--max-concurrent", "1"]

    assert main(argv) == 0  # nothing to skip: all 8 trials are estimated
    assert "8 trials over" in (out := capsys.readouterr().out) and "estimate: " in out
    assert "not run" not in out

    assert main([*argv, "--reuse", str(source)]) == 0
    out = capsys.readouterr().out
    assert "8 trials, 4 to run" in out and "estimate for the 4 trials to run: " in out
    reused = [line.split()[0] for line in out.splitlines() if "(reused unit-cpu/" in line]
    exp = load(path, "cpu")  # as the command reads it (the file's grid order names the trials)
    assert sorted(reused) == sorted(t.id for t in exp.trials() if t.params["dummy"] == "3dof")
    from raps.cli import _trials_not_run
    from raps.cli import parse as parse_argv
    from raps.sweep.cost import estimate

    skip = _trials_not_run(exp, parse_argv([*argv, "--reuse", str(source)]))
    (_, everything), (_, left) = estimate(exp), estimate(exp, skip)
    assert left["to_run"] == 4 and left["trial_hours"] == pytest.approx(everything["trial_hours"] / 2)

    # A resumed sweep whose four 3-DOF trials are done: those are skipped as done, not reused again.
    from raps.sweep.archive import reuse_finished

    reuse_finished(storage / "ablation-cpu", exp.trials(), [source])
    assert main([*argv, "--resume", "--reuse", str(source)]) == 0
    out = capsys.readouterr().out
    assert out.count("(done: not run)") == 4 and "(reused" not in out and "4 to run" in out

    assert main([*argv, "--reuse", str(tmp_path / "nothing")]) == 2
    assert "--reuse" in capsys.readouterr().err


def test_first_unique_primitives_is_taken_after_learning_began():
    from raps.sweep.results import TrialRecord, trial_metrics

    # The warm-up's evaluations show the untrained network, which repeats one primitive.
    rows = [
        {"env_steps": str(s), "updates": str(u), "eval_success": "0.0", "eval_unique_primitives": n}
        for s, u, n in ((1000, 0, "1.0"), (2000, 0, "1.0"), (3000, 500, "3.0"), (4000, 1500, "2.0"))
    ]
    rows = [{**r, "eval_usage_grasp": "3", "eval_usage_lift": "2"} for r in rows]
    metrics = trial_metrics(TrialRecord("t", {}, "done", rows=rows))
    assert metrics["first_unique_primitives"] == 3.0 and metrics["final_unique_primitives"] == 2.0
    # A run whose log has no update count (or never updated) keeps its first evaluation.
    no_updates = [{k: v for k, v in r.items() if k != "updates"} for r in rows]
    assert trial_metrics(TrialRecord("t", {}, "done", rows=no_updates))["first_unique_primitives"] == 1.0


@pytest.mark.parametrize("claim_on_return", [True, False])
def test_report_shows_the_final_return_and_its_curves_when_a_claim_is_about_it(tmp_path, claim_on_return):
    from raps.sweep.report import write_report

    claim = {
        "claim": "more subtasks",
        "left": {"control": "primitives"},
        "op": ">",
        "right": {"control": "raw"},
    }
    _fake_sweep(
        tmp_path / "s", False, claims=[{**claim, "metric": "final_return"}] if claim_on_return else None
    )
    text = write_report(tmp_path / "s", tmp_path / "out").read_text()
    rows = list(csv.DictReader(open(tmp_path / "s" / "summary.csv")))
    # Primitive runs end at return 4 * 1.0 - 2 = 2.0 (best 2.0), raw ones at -2.0 (best -1.0, the first).
    by_control = {r["control"]: r for r in rows}
    assert float(by_control["primitives"]["final_return_mean"]) == 2.0
    assert (float(by_control["raw"]["final_return_mean"]), float(by_control["raw"]["best_return_mean"])) == (
        -2,
        -1,
    )
    header = next(line for line in text.splitlines() if line.startswith("| ") and "seeds done" in line)
    assert "| final return |" in header and "| 2.00 +- 0.00 |" in text
    figures = {p.name for p in (tmp_path / "out").glob("return_*.png")}
    assert figures == (
        {"return_env_steps.png", "return_wall_time.png", "return_updates.png"} if claim_on_return else set()
    )
    assert ("![return_env_steps](return_env_steps.png)" in text) == claim_on_return


def test_curve_legends_count_only_the_seeds_that_have_data():
    from raps.sweep.figures import _plot_lines, _plt
    from raps.sweep.results import TrialRecord

    rows = [{"env_steps": "10", "eval_success": "0.0"}, {"env_steps": "20", "eval_success": "1.0"}]
    finished = TrialRecord("a", {"seed": 0}, "done", rows=rows)
    pending = TrialRecord("b", {"seed": 1}, "pending")
    plt = _plt()
    fig, ax = plt.subplots()
    assert _plot_lines(
        ax, {"primitives": [finished, pending]}, "env_steps", "eval_success", {"primitives": "C0"}
    )
    assert [line.get_label() for line in ax.get_lines()] == ["primitives (n=1)"]
    plt.close(fig)


def test_a_regenerated_report_is_byte_identical(tmp_path):
    from raps.sweep.report import write_report

    _fake_sweep(tmp_path / "s", with_usage=True)
    first = write_report(tmp_path / "s", tmp_path / "a").read_text()
    second = write_report(tmp_path / "s", tmp_path / "b").read_text()
    assert first == second and "[95% interval]" in first and "## Evaluation protocol" in first
    assert (tmp_path / "a" / "summary.csv").read_bytes() == (tmp_path / "b" / "summary.csv").read_bytes()
    figures = sorted(p.name for p in (tmp_path / "a").glob("*.png"))
    assert "aggregate.png" in figures and "curves_env_steps.png" in figures
    assert all((tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes() for f in figures)


def test_a_curve_runs_to_its_longest_seed_and_counts_the_seeds_behind_each_point():
    from raps.sweep.figures import curve

    short = ([0.0, 100.0, 200.0], [0.0, 0.5, 1.0])
    long = ([0.0, 200.0, 400.0, 800.0], [0.0, 0.5, 0.5, 1.0])
    c = curve([short, long], seed=0)
    assert c.grid[-1] == 800.0 and c.seeds[0] == 2 and c.seeds[-1] == 1
    assert set(np.unique(c.seeds)) == {1, 2}
    # Where both seeds run the band is a bootstrap interval inside the values' range; beyond the short
    # seed's end the line is the long seed alone (no band).
    both = c.seeds == 2
    assert (c.low[both] >= 0).all() and (c.high[both] <= 1).all()
    assert (c.low <= c.mean).all() and (c.mean <= c.high).all()
    alone = c.seeds == 1
    np.testing.assert_allclose(c.low[alone], c.mean[alone])
    np.testing.assert_allclose(c.mean[c.grid == 800.0], [1.0])
    # Seeded: the same band twice.
    np.testing.assert_array_equal(curve([short, long], seed=0).low, c.low)


def test_aggregate_figures_and_their_intervals(tmp_path):
    from raps.sweep import stats
    from raps.sweep.figures import aggregate, improvement, plot_aggregates, profile

    strata = [np.array([1.0, 1.0, 0.0]), np.array([0.5, 0.5, 0.5])]
    iv = aggregate(strata, stats.mean, seed=1)
    assert iv.point == pytest.approx(3.5 / 6) and iv.low < iv.point < iv.high <= 1.0
    point, low, high = profile(strata, seed=1)
    assert point[0] == pytest.approx(5 / 6) and point[-1] == 0.0 and (low <= point).all()
    ones = {"t1": np.ones(3), "t2": np.ones(3)}
    zeros = {"t1": np.zeros(3), "t2": np.zeros(3)}
    p, n = improvement(ones, zeros, seed=1)
    assert n == 2 and (p.point, p.low, p.high) == (1.0, 1.0, 1.0)

    _fake_sweep(tmp_path / "s", with_usage=False)
    sweep, records = load_records(tmp_path / "s")
    for name in "abc":
        (tmp_path / name).mkdir()
    first = plot_aggregates(sweep, records, tmp_path / "a")
    assert [p.name for p in first] == ["aggregate.png", "profile.png", "improvement.png"]
    second = plot_aggregates(sweep, records, tmp_path / "b")
    assert [p.read_bytes() for p in first] == [p.read_bytes() for p in second]  # byte-identical
    one_task = [r for r in records if r.params["task"] == records[0].params["task"]]
    assert plot_aggregates(sweep, one_task, tmp_path / "c") == []  # one task: no aggregate figures


@pytest.mark.parametrize("limit", [None, 1])
def test_a_resume_given_max_concurrent_starts_tunes_side_over_at_that_limit(tmp_path, monkeypatch, limit):
    # Tune's restore keeps the limit its state was saved with (a resume's --max-concurrent 1 ran two
    # trials at once): with a limit given, a new Tune state at that limit; the old one is kept aside.
    pytest.importorskip("ray")
    from ray import tune

    from raps.sweep import runner

    made = []

    class FakeTuner:
        def __init__(self, trainable, param_space, tune_config, run_config):
            made.append(("new", tune_config.max_concurrent_trials, param_space))

        @staticmethod
        def can_restore(path):
            return Path(path, "state.json").is_file()

        @classmethod
        def restore(cls, path, trainable, **kwargs):
            made.append(("restore", path, kwargs))
            return cls.__new__(cls)

        def fit(self):
            pass

    monkeypatch.setattr(tune, "Tuner", FakeTuner)
    monkeypatch.setattr(tune, "with_parameters", lambda f, **kwargs: f)
    monkeypatch.setattr(tune, "with_resources", lambda f, resources: f)
    exp = parse(_data(), "cpu")
    directory = tmp_path / "unit-cpu"
    (directory / "tune").mkdir(parents=True)
    (directory / "tune" / "state.json").write_text("{}")
    options = runner.SweepOptions(storage=tmp_path, resume=True, max_concurrent=limit)
    runner._fit(directory, exp, exp.trials(), options)
    if limit is None:
        assert [m[0] for m in made] == ["restore"] and (directory / "tune" / "state.json").is_file()
    else:
        assert made[0][:2] == ("new", 1) and not (directory / "tune").exists()
        (kept,) = directory.glob("tune.old-*")
        assert (kept / "state.json").read_text() == "{}"
        runner._fit(directory, exp, exp.trials(), options)  # nothing to move the second time
        assert len(list(directory.glob("tune.old-*"))) == 1 and made[1][:2] == ("new", 1)


def test_the_report_tables_post_training_evaluations_per_cell_in_seed_order():
    from raps.sweep.report import _evaluations_section
    from raps.sweep.results import TrialRecord

    def record(tid, task, seed, ur5e, panda, status="done"):
        evaluations = {
            "on-ur5e": {"success": ur5e, "episodes": 20},
            "on-panda": {"success": panda, "episodes": 20},
        }
        return TrialRecord(tid, {"task": task, "seed": seed}, status, evaluations=evaluations)

    sweep = {"axes": ["task", "seed"], "replicates": ["seed"]}
    records = [
        record("a", "door", 10, 0.5, 0.0),
        record("b", "door", 2, 0.25, 0.1),
        record("c", "door", 0, 0.0, 0.2),
        record("d", "lift", 0, 1.0, 1.0),
        record("e", "lift", 1, 0.0, 0.0, status="failed"),  # not counted: its policy is no final one
    ]
    lines = _evaluations_section(sweep, records)
    table = [line for line in lines if line.startswith("| ")]
    # Columns in the experiment's order (on-ur5e first), seeds in numeric order (0, 2, 10).
    assert table[0] == "| task | seeds | on-ur5e | on-panda |"
    assert table[1] == "| door | 3 | 0.25 +- 0.25 (0.00, 0.25, 0.50) | 0.10 +- 0.10 (0.20, 0.10, 0.00) |"
    assert table[2] == "| lift | 1 | 1.00 (1.00) | 1.00 (1.00) |"
    assert "20 episodes each" in " ".join(lines)
    assert _evaluations_section(sweep, [TrialRecord("f", {"task": "door", "seed": 0}, "done")]) == []


def test_a_lock_left_by_a_killed_driver_is_stale_after_a_restart_or_a_reused_pid(tmp_path, monkeypatch):
    import os

    from raps.sweep import trial

    state = tmp_path / "trial"
    state.mkdir()
    me = trial._lock_record(os.getpid())  # a live process: this one
    assert me["boot_id"] and me["start_time"]
    for stale in ({"boot_id": "another-boot"}, {"start_time": "1"}):  # restarted machine; pid reused
        (state / trial.LOCK).write_text(json.dumps({**me, **stale}))
        trial._wait_for_earlier_attempt(state)  # returns at once: nothing of that launch still runs
    (state / trial.LOCK).write_text(json.dumps(me))
    monkeypatch.setattr(trial, "LOCK_WAIT_S", 0.3)
    with pytest.raises(trial.TrialError, match=f"pid {os.getpid()}\\) still runs"):
        trial._wait_for_earlier_attempt(state)
    (failure,) = json.loads((state / trial.FAILURES).read_text())  # and the report will say why
    assert "still runs" in failure["error"]


def test_an_unexpected_error_of_a_trial_is_recorded_in_its_failures(tmp_path, monkeypatch):
    from raps.sweep import trial

    def broken(run):
        raise OSError("disk full")

    monkeypatch.setattr(trial, "prepare_run_dir", broken)
    with pytest.raises(OSError, match="disk full"):
        trial.run_trial({"id": "t1"}, str(tmp_path))
    (failure,) = json.loads((tmp_path / "trials" / "t1" / trial.FAILURES).read_text())
    assert failure["error"] == "OSError: disk full"


def test_a_resume_with_other_resources_or_retries_says_so_and_does_not_restore_the_old_ones(tmp_path):
    from raps.sweep.runner import _settings_changed

    exp = parse(_data(), "cpu")
    saved = {"resources": {"cpus": exp.cpus, "gpus": exp.gpus}, "max_failures": exp.max_failures}
    (tmp_path / "sweep.json").write_text(json.dumps(saved))
    assert _settings_changed(tmp_path, exp) == []
    more = parse(_data(resources={"cpus": 2}, max_failures=3), "cpu")
    changed = _settings_changed(tmp_path, more)
    assert len(changed) == 2 and "max_failures 1 -> 3" in changed[1] and "'cpus': 2.0" in changed[0]


def test_a_corrupt_reuse_source_is_refused_before_the_sweep_writes_anything(tmp_path, capsys):
    import yaml

    from raps.cli import main

    source = tmp_path / "broken"
    source.mkdir()
    (source / "sweep.json").write_text("{not json")
    path = tmp_path / "unit.yaml"
    path.write_text(yaml.safe_dump(_data()))
    storage = tmp_path / "storage"
    assert main(["sweep", str(path), "--storage", str(storage), "--reuse", str(source)]) == 2
    assert "--reuse" in capsys.readouterr().err and not (storage / "unit-cpu").exists()
