"""Run directories and the config's JSON round trip.

An existing run directory is never touched without `resume` (continue it) or `force` (move the old one
aside to `<dir>.old-<time>`, then start over). `config.json` holds the config as given plus the values
derived from it; loading it back is generic over nested dataclasses.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
import types
import typing
from pathlib import Path


def prepare_run_dir(run: Path, *, resume: bool, force: bool) -> Path:
    """The run directory to write into: `run` itself, created if needed. A non-empty one is kept for
    `resume`, moved aside for `force`, and refused otherwise; `resume` of an empty or missing one fails."""
    run = Path(run)
    if run.exists() and any(run.iterdir()):
        if resume:
            return run
        if not force:
            raise ValueError(
                f"run directory {run} already exists; pass --resume to continue it or --force to "
                f"move it aside and start over"
            )
        aside = run.with_name(f"{run.name}.old-{time.strftime('%Y%m%d-%H%M%S')}")
        shutil.move(str(run), str(aside))
        print(f"moved the existing run to {aside}")
    elif resume:
        raise ValueError(f"--resume: {run} has no run to continue")
    run.mkdir(parents=True, exist_ok=True)
    return run


def config_to_json(config, derived) -> dict:
    """`config.json`'s contents: {"config": the (nested dataclass) config, "derived": the derived values},
    as JSON values (paths as strings, tuples as lists)."""
    return {"config": to_json(config), "derived": dataclasses.asdict(derived)}


def to_json(config) -> dict:
    def plain(x):
        if isinstance(x, Path):
            return str(x)
        raise TypeError(f"{type(x).__name__} {x!r} has no JSON form in a config")

    return json.loads(json.dumps(dataclasses.asdict(config), default=plain))


def config_from_json(data: dict, config_class: type):
    """The `config_class` instance `config.json`'s "config" part describes."""
    return from_json(config_class, data["config"])


def from_json(config_class: type, values: dict):
    """A dataclass from its JSON values, nested dataclasses, tuples and paths rebuilt from the field types.

    Fields a saved config lacks take their defaults, except where the class says otherwise: a config
    class may define `legacy_defaults(saved) -> dict`, the values of fields added later whose default
    changed what a run does, so that an old run loads (and resumes) as it ran."""
    legacy = getattr(config_class, "legacy_defaults", None)
    values = {**legacy(values), **values} if legacy is not None else dict(values)
    hints = typing.get_type_hints(config_class)
    names = [f.name for f in dataclasses.fields(config_class)]
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ValueError(
            f"saved {config_class.__name__} has unknown field(s) {unknown}; its fields are {names}"
        )
    return config_class(**{name: _from_json_value(hints[name], value) for name, value in values.items()})


def _from_json_value(annotation, value):
    if value is None:
        return None
    if dataclasses.is_dataclass(annotation) and isinstance(value, dict):
        return from_json(annotation, value)
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _from_json_value(options[0], value) if len(options) == 1 else value
    if annotation is Path and isinstance(value, str):
        return Path(value)
    if origin is tuple and isinstance(value, list):
        args = typing.get_args(annotation)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_from_json_value(args[0], v) for v in value)
        return tuple(_from_json_value(a, v) for a, v in zip(args, value, strict=True))
    return value
