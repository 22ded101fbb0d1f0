"""Experiment files (`experiments/*.yaml`): a grid of `raps train` runs at a named scale.

```yaml
name: metaworld-six                 # the sweep's directory name
description: ...
base: {algo: sac, reward: sparse}   # any raps train field by dotted name (sac.batch_size, dummy, ...)
grid:                               # axes; their product is the trials (any field)
  task: [metaworld-drawer-close, metaworld-sweep-into]
  control: [primitives, raw]
  seed: [0, 1, 2]
extra_grids:                        # more trials, where the grid's product is too many: each a grid
  - {seed: [3, 4], task: [metaworld-sweep-into]}  # over some axes; the others take the grid's values
when:                               # settings for some trials, applied in order
  - if: {control: raw}
    set: {eval_every: 5000}
variants:                           # named sets of fields, the values of a grid axis `variant`
  sac: {algo: sac}                  # (applied after base, before when; e.g. methods to compare)
  sac-self-imitation: {algo: sac, sac.self_imitation: 5}
resources: {cpus: 1, gpus: 0}       # per trial; gpus may be a fraction
max_failures: 1                     # retries of a failed trial
replicates: [seed]                  # axes that summary.csv and the report average over
evaluations:                        # after training: `raps eval` runs (e.g. on another arm)
  - {name: on-ur5e, robot: UR5e, episodes: 20, seed: 1000}
claims: [...]                       # see raps.sweep.claims
scales:                             # named scales merged over the top level: `cpu` and `full`
  cpu: {base: {obs: state, max_minutes: 15}, grid: {seed: [0, 1, 2]}}
  full: {base: {obs: pixels, total_steps: 1200000}, resources: {cpus: 4, gpus: 0.5}}
```
Everything is checked before anything runs: an unknown field, task or value is a ValueError that names
the allowed ones, and every trial's config goes through `raps train`'s own validation and a round trip
through its command line."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from raps.sweep import fields
from raps.sweep.trial import Evaluation

SCALES = ("cpu", "full")
TOP_KEYS = (
    "name", "description", "base", "grid", "when", "resources", "max_failures", "replicates",
    "evaluations", "claims", "scales", "variants", "extra_grids",
)  # fmt: skip
SCALE_KEYS = (
    "description", "base", "grid", "when", "resources", "max_failures", "evaluations", "claims", "variants",
    "extra_grids",
)  # fmt: skip
RESOURCE_KEYS = ("cpus", "gpus")
EVAL_KEYS = ("name", "task", "robot", "seed", "episodes", "checkpoint")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


@dataclass(frozen=True)
class Trial:
    """One run of the grid: one ordinary `raps train` run directory."""

    id: str
    params: dict[str, Any]
    """The grid axes' values (dotted name -> value)."""
    overrides: dict[str, Any]
    """Every field the trial sets: base, then the axes, then matching `when` rules."""
    argv: list[str]
    cpus: float
    gpus: float
    evaluations: tuple[Evaluation, ...] = ()

    def command(self, run_dir: Path | str) -> list[str]:
        """The `raps train` command of this trial (without --resume)."""
        return ["raps", "train", *self.argv, "--run-dir", str(run_dir), "--no-progress"]


@dataclass(frozen=True)
class Experiment:
    """An experiment file resolved at one scale."""

    name: str
    scale: str
    description: str
    base: dict[str, Any]
    grid: dict[str, list[Any]]
    """Each axis's values: the grid's, then those only `extra_grids` add."""
    when: list[dict[str, dict[str, Any]]]
    variants: dict[str, dict[str, Any]]
    """Variant name -> the fields it sets (the values of the grid axis `variant`)."""
    cpus: float
    gpus: float
    max_failures: int
    replicates: tuple[str, ...]
    evaluations: tuple[Evaluation, ...]
    claims: list[dict] = field(default_factory=list)
    source: str = ""
    """The file's text, kept with the sweep."""
    grids: tuple[dict[str, list[Any]], ...] = ()
    """The products whose union is the trials: the grid, then each of `extra_grids` completed with the
    grid's values of the axes it leaves out (empty: the grid alone)."""

    @property
    def axes(self) -> list[str]:
        return list(self.grid)

    def fingerprint(self, order: list[str] | None = None) -> str:
        """Changes whenever the trials would, not with the order of an axis's values: what `--resume`
        checks against the sweep it continues. `order`: the trial ids as a sweep's record lists them,
        which gives the fingerprint as sweeps recorded it until 2026-12-24 (in the grid's order)."""
        data = [(t.id, t.overrides, [dataclasses.asdict(e) for e in t.evaluations]) for t in self.trials()]
        rank = {tid: i for i, tid in enumerate(order or ())}
        data.sort(key=lambda entry: (rank.get(entry[0], len(rank)), entry[0]))  # no order: by id
        return hashlib.sha256(json.dumps(data, default=fields.plain, sort_keys=True).encode()).hexdigest()

    def matches(self, record: dict | None) -> bool:
        """Whether a sweep's record (sweep.json) is of these trials: its fingerprint, or one recorded
        before fingerprints ignored the order, rebuilt in the order its trials are listed."""
        if not isinstance(record, dict) or not isinstance(record.get("fingerprint"), str):
            return False
        if record["fingerprint"] == self.fingerprint():
            return True
        listed = record.get("trials")
        return isinstance(listed, dict) and record["fingerprint"] == self.fingerprint(list(listed))

    def trials(self) -> list[Trial]:
        """The grid's trials, each validated (computed once)."""
        return self._trials

    @functools.cached_property
    def _trials(self) -> list[Trial]:
        return _expand(self)


def _merge(name: str, top: dict, scale: dict) -> dict:
    for key, value in scale.items():
        if key not in top:
            top[key] = value
        elif key in ("base", "grid", "resources", "variants"):
            _mapping(value, f"{name}: scales.{key}")
            top[key] = {**_mapping(top[key], f"{name}: {key}"), **value}
        elif key in ("when", "claims", "evaluations", "extra_grids"):
            # the scale's come after the file's
            top[key] = _listed(top[key], key, name) + _listed(value, key, f"{name}: scales")
        else:
            top[key] = value
    return top


def _listed(value, key: str, where: str) -> list:
    """A list-valued key's entries (one evaluation may be given as a mapping alone, as unmerged)."""
    if value is None:
        return []
    if isinstance(value, dict) and key == "evaluations":
        return [value]
    if not isinstance(value, list):
        raise ValueError(f"{where}: {key} must be a list, got {value!r}")
    return value


def _mapping(value, where: str) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a mapping, got {value!r}")
    return value


def _unknown_keys(data: dict, allowed: tuple[str, ...], where: str) -> None:
    unknown = [k for k in data if k not in allowed]
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed keys: {list(allowed)}")


def parse(data: dict, scale: str, source: str = "", where: str = "experiment") -> Experiment:
    """An experiment (a mapping as read from YAML) resolved at `scale`."""
    if not isinstance(data, dict):
        raise ValueError(f"{where}: an experiment file is a mapping, got {type(data).__name__}")
    _unknown_keys(data, TOP_KEYS, where)
    name = data.get("name")
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"{where}: name must be a word of letters, digits, '.', '_', '-', got {name!r}")
    scales = _mapping(data.get("scales"), f"{where}: scales")
    if scale not in SCALES:
        raise ValueError(f"scale {scale!r} is not allowed; choose one of {list(SCALES)}")
    unknown = [s for s in scales if s not in SCALES]
    if unknown:
        raise ValueError(f"{where}: unknown scale(s) {unknown}; scales: {list(SCALES)}")
    if scale not in scales:
        raise ValueError(f"{where} has no {scale!r} scale; it defines {list(scales)}")
    scale_data = _mapping(scales[scale], f"{where}: scales.{scale}")
    _unknown_keys(scale_data, SCALE_KEYS, f"{where}: scales.{scale}")
    merged = _merge(where, {k: v for k, v in data.items() if k != "scales"}, scale_data)
    base = {k: fields.check_value(k, v) for k, v in _mapping(merged.get("base"), f"{where}: base").items()}
    raw_grid = _mapping(merged.get("grid"), f"{where}: grid")
    variants = _variants(_mapping(merged.get("variants"), f"{where}: variants"), raw_grid, base, where)
    main_grid = _grid(raw_grid, base, where, variants)
    grids = (main_grid, *_extra_grids(merged.get("extra_grids"), main_grid, base, where, variants))
    grid = {axis: _union(g[axis] for g in grids) for axis in main_grid}
    cpus, gpus = _resources(_mapping(merged.get("resources"), f"{where}: resources"), where)
    max_failures = merged.get("max_failures", 1)
    if not isinstance(max_failures, int) or isinstance(max_failures, bool) or max_failures < 0:
        raise ValueError(f"{where}: max_failures must be an integer >= 0, got {max_failures!r}")
    replicates = merged.get("replicates", ["seed"] if "seed" in grid else [])
    if not isinstance(replicates, list) or not all(isinstance(a, str) for a in replicates):
        raise ValueError(f"{where}: replicates must be a list of grid axes, e.g. [seed], got {replicates!r}")
    replicates = tuple(replicates)
    for axis in replicates:
        if axis not in grid:
            raise ValueError(f"{where}: replicate axis {axis!r} is not a grid axis; axes: {list(grid)}")
    experiment = Experiment(
        name=name,
        scale=scale,
        description=str(merged.get("description") or ""),
        base=base,
        grid=grid,
        when=_rules(merged.get("when") or [], grid, where),
        variants=variants,
        cpus=cpus,
        gpus=gpus,
        max_failures=max_failures,
        replicates=replicates,
        evaluations=_evaluations(merged.get("evaluations") or [], where),
        claims=list(merged.get("claims") or []),
        source=source,
        grids=grids if len(grids) > 1 else (),
    )
    from raps.sweep.claims import check_claims

    check_claims(experiment)
    return experiment


def load(path: str | Path, scale: str) -> Experiment:
    try:
        import yaml
    except ImportError:
        raise ValueError("experiment files are YAML: pip install 'raps-rl[sweep]'") from None

    path, text = read_experiment_file(path)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ValueError(f"{path} is not valid YAML: {e}") from None
    return parse(data, scale, source=text, where=str(path))


def packaged_experiments() -> list[str]:
    """Names of the experiment files that ship with raps (the repository's experiments/*.yaml)."""
    folder = resources.files("raps") / "experiments"
    if not folder.is_dir():
        return []
    return sorted(f.name.removesuffix(".yaml") for f in folder.iterdir() if f.name.endswith(".yaml"))


def read_experiment_file(path: str | Path) -> tuple[str, str]:
    """(where, text) of an experiment file: `path` if it is a file, else the file of that name that
    ships with raps, given as its name (metaworld-six), its file name (metaworld-six.yaml) or its path
    in the repository (experiments/metaworld-six.yaml), so that the repository's commands also run
    from another directory with an installed wheel."""
    given = Path(path)
    if given.is_file():
        return str(given), given.read_text()
    name = given.name.removesuffix(".yaml")
    packaged = packaged_experiments()
    if given.parent in (Path("."), Path("experiments")) and name in packaged:
        where = resources.files("raps") / "experiments" / f"{name}.yaml"
        return f"{given} (the experiment file shipped with raps: {where})", where.read_text()
    raise ValueError(
        f"experiment file {given} does not exist; the experiment files that ship with raps, by name: "
        f"{', '.join(packaged) or 'none'}"
    )


def _variants(variants: dict, grid: dict, base: dict, where: str) -> dict[str, dict[str, Any]]:
    out = {}
    for name, settings in variants.items():
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(f"{where}: variant names are words of letters, digits, '.', '_', '-': {name!r}")
        settings = _mapping(settings, f"{where}: variants.{name}")
        for key in settings:
            if key in grid:
                raise ValueError(f"{where}: variants.{name} sets grid axis {key!r}; axes name the trials")
        out[name] = {k: fields.check_value(k, v) for k, v in settings.items()}
    if out and fields.VARIANT_AXIS not in grid:
        raise ValueError(f"{where}: variants are defined but the grid has no {fields.VARIANT_AXIS!r} axis")
    return out


def _grid(grid: dict, base: dict, where: str, variants: dict | None = None) -> dict[str, list]:
    import raps

    out = {}
    for axis, values in grid.items():
        if axis in base:
            raise ValueError(f"{where}: {axis!r} is both a base field and a grid axis; keep one")
        if not isinstance(values, list) or not values:
            raise ValueError(f"{where}: grid axis {axis!r} needs a non-empty list of values, got {values!r}")
        if axis == fields.VARIANT_AXIS:
            unknown = [v for v in values if v not in (variants or {})]
            if unknown:
                raise ValueError(
                    f"{where}: grid axis {axis!r} names unknown variant(s) {unknown}; "
                    f"variants: {list(variants or {})}"
                )
        checked = [fields.check_axis_value(axis, v) for v in values]
        if len({json.dumps(fields.plain(v)) for v in checked}) < len(checked):
            raise ValueError(f"{where}: grid axis {axis!r} repeats a value: {values}")
        out[axis] = checked
    tasks = out.get("task", [base.get("task", fields.train_fields()["task"].default)])
    known = raps.list_tasks()
    unknown = [t for t in tasks if t not in known]
    if unknown:
        raise ValueError(f"{where}: unknown task(s) {unknown}; registered tasks: {known}")
    return out


def _extra_grids(items, grid: dict, base: dict, where: str, variants: dict) -> list[dict[str, list]]:
    if items is None:
        return []
    if not isinstance(items, list):
        raise ValueError(f"{where}: extra_grids must be a list of grids ({{axis: [values]}}), got {items!r}")
    out = []
    for i, item in enumerate(items):
        item = _mapping(item, f"{where}: extra_grids[{i}]")
        if not item:
            raise ValueError(f"{where}: extra_grids[{i}] is empty; give some axes' values")
        unknown = [axis for axis in item if axis not in grid]
        if unknown:
            raise ValueError(
                f"{where}: extra_grids[{i}] names {unknown}, not grid axes; axes: {list(grid)} (an extra "
                "grid varies the grid's own axes)"
            )
        checked = _grid(item, base, f"{where}: extra_grids[{i}]", variants)
        out.append({axis: checked.get(axis, values) for axis, values in grid.items()})
    return out


def _union(lists) -> list:
    out, seen = [], set()
    for values in lists:
        for value in values:
            key = json.dumps(fields.plain(value), sort_keys=True)
            if key not in seen:
                seen.add(key)
                out.append(value)
    return out


def _resources(resources: dict, where: str) -> tuple[float, float]:
    _unknown_keys(resources, RESOURCE_KEYS, f"{where}: resources")
    cpus, gpus = resources.get("cpus", 1), resources.get("gpus", 0)
    for key, value, low in (("cpus", cpus, 0.0), ("gpus", gpus, -1e-12)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > low:
            bound = "> 0" if key == "cpus" else ">= 0"
            raise ValueError(f"{where}: resources.{key} must be a number {bound}, got {value!r}")
    return float(cpus), float(gpus)


def _rules(rules, grid: dict, where: str) -> list[dict[str, dict[str, Any]]]:
    if not isinstance(rules, list):
        raise ValueError(f"{where}: when must be a list of {{if: {{axis: value}}, set: {{field: value}}}}")
    out = []
    for i, rule in enumerate(rules):
        rule = _mapping(rule, f"{where}: when[{i}]")
        _unknown_keys(rule, ("if", "set"), f"{where}: when[{i}]")
        condition = _mapping(rule.get("if"), f"{where}: when[{i}].if")
        for axis, value in condition.items():
            if axis not in grid:
                raise ValueError(f"{where}: when[{i}].if names {axis!r}, not a grid axis; axes: {list(grid)}")
            value = fields.check_axis_value(axis, value)
            if value not in grid[axis]:
                raise ValueError(f"{where}: when[{i}].if: {axis}={value!r} is not in the grid: {grid[axis]}")
            condition[axis] = value
        settings = {}
        for name, value in _mapping(rule.get("set"), f"{where}: when[{i}].set").items():
            if name in grid:
                raise ValueError(f"{where}: when[{i}].set changes grid axis {name!r}; axes name the trials")
            settings[name] = fields.check_value(name, value)
        out.append({"if": condition, "set": settings})
    return out


def _evaluations(items, where: str) -> tuple[Evaluation, ...]:
    import typing

    from raps.evaluate import EvalConfig

    types = typing.get_type_hints(EvalConfig)
    out, names = [], set()
    for i, item in enumerate(items if isinstance(items, list) else [items]):
        item = dict(_mapping(item, f"{where}: evaluations[{i}]"))
        _unknown_keys(item, EVAL_KEYS, f"{where}: evaluations[{i}]")
        name = item.pop("name", None)
        if not isinstance(name, str) or not _NAME.match(name) or name in names:
            raise ValueError(
                f"{where}: evaluations[{i}] needs a unique name (letters, digits, -), got {name!r}"
            )
        names.add(name)
        values = {k: fields.coerce(v, types[k], f"evaluations[{i}].{k}") for k, v in item.items()}
        if values.get("episodes", 1) < 1:
            raise ValueError(f"{where}: evaluations[{i}].episodes must be a positive integer")
        out.append(Evaluation(name=name, **values))
    return tuple(out)


def _check_evaluation(evaluation: Evaluation, cfg) -> None:
    """The task and arm a post-training evaluation runs on exist (the trained run's where it names none)."""
    from raps import suites

    task = evaluation.task or cfg.task
    try:
        suites.info(task)
        suites.check_robot(task, evaluation.robot or getattr(cfg, "robot", None))
    except ValueError as err:
        raise ValueError(f"evaluation {evaluation.name!r}: {err}") from None


def _label(axis: str, value) -> str:
    if axis == "seed":
        return f"s{value}"
    if axis == "task_seed":
        return f"t{value}"
    if axis in ("task", "control", "algo", "obs", "reward", "robot", "dummy", fields.VARIANT_AXIS):
        return str(value)
    text = ",".join(map(str, value)) if isinstance(value, (tuple, list)) else str(value)
    return f"{axis.split('.')[-1]}-{text}"


def trial_id(params: dict[str, Any], overrides: dict[str, Any], evaluations=()) -> str:
    """Readable and deterministic: the axis values, then a hash of everything the trial sets, so that a
    resumed sweep finds the same run directories and a changed setting never reuses an old one."""
    readable = "_".join(re.sub(r"[^A-Za-z0-9.,-]+", "-", _label(a, v)) for a, v in params.items())
    payload = json.dumps(
        [overrides, [dataclasses.asdict(e) for e in evaluations]], default=fields.plain, sort_keys=True
    )
    digest = hashlib.sha1(payload.encode()).hexdigest()[:8]
    return f"{readable[:90]}_{digest}" if readable else digest


def _expand(exp: Experiment) -> list[Trial]:
    from raps.train import validate

    trials, seen = [], set()
    products = itertools.chain.from_iterable(itertools.product(*g.values()) for g in exp.grids or (exp.grid,))
    for values in products:
        key = json.dumps([fields.plain(v) for v in values], sort_keys=True)
        if key in seen:  # an extra grid repeating a trial of the grid (or of an earlier extra grid)
            continue
        seen.add(key)
        params = dict(zip(exp.grid, values))
        variant = exp.variants.get(params.get(fields.VARIANT_AXIS), {})
        overrides = {**exp.base, **variant, **{a: v for a, v in params.items() if a != fields.VARIANT_AXIS}}
        for rule in exp.when:
            if all(params[a] == v for a, v in rule["if"].items()):
                overrides.update(rule["set"])
        tid = trial_id(params, overrides, exp.evaluations)
        cfg = fields.build_config(overrides)
        try:
            validate(cfg)
            for e in exp.evaluations:  # checked now, not after the trial's training
                _check_evaluation(e, cfg)
        except ValueError as e:
            raise ValueError(f"trial {tid}: {e}") from None
        argv = fields.to_argv(overrides)
        if fields.parse_argv(argv) != cfg:  # the command must mean exactly this config
            raise ValueError(f"trial {tid}: `raps train {' '.join(argv)}` does not reproduce its config")
        trials.append(Trial(tid, params, overrides, argv, exp.cpus, exp.gpus, exp.evaluations))
    return trials
