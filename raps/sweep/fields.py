"""`raps train`'s config fields by dotted name (`sac.batch_size`, `dummy`, `task_seed`), read from the
dataclasses themselves, so that fields added to `TrainConfig` (or its nested configs) are known to
experiment files without a list to keep in step.

A value from a YAML file is checked against the field's annotation (Literal choices, int, float, bool,
str, Path, tuples, `X | None`) and turned into the command line `raps train` takes, which is parsed back
with tyro to prove that the command means the config."""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import re
import types
import typing
from pathlib import Path
from typing import Any, Literal, Union

#: Fields the sweep sets itself for every trial: an experiment file may not set them.
SWEEP_OWNED = ("run_dir", "resume", "force", "progress")


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    name: str
    """Dotted name: `task`, `sac.batch_size`."""
    annotation: Any
    default: Any


def _config_class():
    from raps.train import TrainConfig

    return TrainConfig


def _walk(cls, prefix: str = "") -> dict[str, FieldSpec]:
    hints = typing.get_type_hints(cls)
    out: dict[str, FieldSpec] = {}
    instance = cls()
    for f in dataclasses.fields(cls):
        annotation = hints[f.name]
        default = getattr(instance, f.name)
        if dataclasses.is_dataclass(annotation):
            out.update(_walk(annotation, f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = FieldSpec(prefix + f.name, annotation, default)
    return out


@functools.cache
def train_fields() -> dict[str, FieldSpec]:
    """Every settable field of `raps train`, by dotted name (nested configs flattened)."""
    return _walk(_config_class())


def settable_fields() -> list[str]:
    return [name for name in train_fields() if name not in SWEEP_OWNED]


def field_spec(name: str) -> FieldSpec:
    fields = train_fields()
    if name in SWEEP_OWNED:
        raise ValueError(
            f"field {name!r} is set by the sweep for every trial; leave it out of the experiment"
        )
    if name not in fields:
        close = closest_fields(name)
        hint = f"did you mean one of {close}?" if close else "no field has a similar name;"
        raise ValueError(f"unknown field {name!r}; {hint} raps train --help lists them")
    return fields[name]


def closest_fields(name: str, n: int = 6) -> list[str]:
    """The settable fields whose dotted names are closest to `name`, and those whose last part is
    (`batch_size` -> `sac.batch_size`, `dreamer.batch_size`): a few, not all ~80."""
    names = settable_fields()
    close = difflib.get_close_matches(name, names, n=n, cutoff=0.6)
    last = name.rsplit(".", 1)[-1]
    parts = difflib.get_close_matches(last, {f.rsplit(".", 1)[-1] for f in names}, n=3, cutoff=0.75)
    close += [f for f in names if f.rsplit(".", 1)[-1] in parts and f not in close]
    return close[:n]


def _type_name(annotation) -> str:
    return getattr(annotation, "__name__", None) or str(annotation).replace("typing.", "")


def _is_union(annotation) -> bool:
    return typing.get_origin(annotation) in (Union, types.UnionType)


def _number(value, name: str, want: type):
    if isinstance(value, str):
        # YAML reads `1e6` as a string (it wants `1.0e+6`): accept numeric strings.
        try:
            value = float(value)
        except ValueError:
            raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name}: expected {want.__name__}, got {value!r}")
    if want is int:
        if not math.isfinite(value) or float(value) != int(value):
            raise ValueError(f"{name}: expected an integer, got {value!r}")
        return int(value)
    return float(value)


def _coerce_union(value, annotation, name: str):
    options = typing.get_args(annotation)
    if value is None and type(None) in options:
        return None
    errors = []
    for option in options:
        if option is type(None):
            continue
        try:
            return coerce(value, option, name)
        except ValueError as e:
            errors.append(str(e))
    allowed = " or ".join("null" if o is type(None) else _type_name(o) for o in options)
    raise ValueError(f"{name}: {value!r} is not allowed; expected {allowed} ({'; '.join(errors)})")


def _coerce_scalar(value, annotation, name: str):
    if annotation is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{name}: expected true or false, got {value!r}")
        return value
    if annotation in (int, float):
        return _number(value, name, annotation)
    if annotation is str:
        if not isinstance(value, str):
            raise ValueError(f"{name}: expected a string, got {value!r}")
        return value
    if annotation is Path:
        if not isinstance(value, (str, Path)):
            raise ValueError(f"{name}: expected a path, got {value!r}")
        return Path(value)
    raise ValueError(f"{name}: fields of type {_type_name(annotation)} cannot be set from an experiment file")


def coerce(value, annotation, name: str):
    """`value` (from YAML) as the field's type; ValueError naming the field and what it allows."""
    if annotation is Any:
        return value
    if _is_union(annotation):
        return _coerce_union(value, annotation, name)
    origin = typing.get_origin(annotation)
    if origin is Literal:
        choices = typing.get_args(annotation)
        # `True in (1, 2)` holds in Python: a bool must match a bool choice.
        if value not in choices or isinstance(value, bool) != any(isinstance(c, bool) for c in choices):
            raise ValueError(f"{name}: {value!r} is not allowed; choose one of {list(choices)}")
        return value
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{name}: expected a list, got {value!r}")
        args = typing.get_args(annotation)
        item = args[0] if args else Any
        return tuple(coerce(v, item, f"{name}[{i}]") for i, v in enumerate(value))
    return _coerce_scalar(value, annotation, name)


def check_value(name: str, value):
    """The value as the named field's type (ValueError for an unknown field or a bad value)."""
    return coerce(value, field_spec(name).annotation, name)


#: The grid axis whose values name an experiment's `variants` (sets of fields) rather than one field.
VARIANT_AXIS = "variant"


def check_axis_value(axis: str, value):
    """A grid axis value: a variant's name as written, any other axis's as its field's type."""
    if axis == VARIANT_AXIS:
        if not isinstance(value, str):
            raise ValueError(f"variant names are strings, got {value!r}")
        return value
    return check_value(axis, value)


def build_config(overrides: dict[str, Any]):
    """A `TrainConfig` with these dotted fields replaced (values already checked)."""
    cls = _config_class()
    top: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for name, value in overrides.items():
        head, _, rest = name.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            top[name] = value
    cfg = cls()
    for head, values in nested.items():
        top[head] = dataclasses.replace(getattr(cfg, head), **values)
    return dataclasses.replace(cfg, **top)


def _flag(name: str) -> str:
    # tyro's spelling: inner underscores become hyphens, a trailing one (`lambda_`) stays.
    return "--" + re.sub(r"(?<=[A-Za-z0-9])_(?=[A-Za-z0-9])", "-", name)


def _negated(name: str) -> str:
    head, _, last = name.rpartition(".")
    return _flag(f"{head}.no_{last}" if head else f"no_{name}")


def _text(value) -> str:
    if value is None:
        return "None"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def to_argv(overrides: dict[str, Any]) -> list[str]:
    """`raps train` flags that set these fields (in the given order)."""
    argv: list[str] = []
    for name, value in overrides.items():
        if isinstance(value, bool):
            argv.append(_flag(name) if value else _negated(name))
        elif isinstance(value, (tuple, list)):
            argv += [_flag(name), *(_text(v) for v in value)]
        else:
            argv += [_flag(name), _text(value)]
    return argv


def parse_argv(argv: list[str]):
    """The `TrainConfig` that `raps train ARGV` would run (ValueError if tyro rejects the flags)."""
    import contextlib
    import io

    import tyro

    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            return tyro.cli(_config_class(), args=argv, prog="raps train")
    except SystemExit:
        message = re.sub(r"[\s│╭╮╰╯─]+", " ", err.getvalue()).strip()
        raise ValueError(f"raps train rejects {' '.join(argv)!r}: {message[:400]}") from None


def overrides_from_argv(argv: list[str]) -> dict[str, Any]:
    """The dotted fields that `raps train ARGV` sets to something other than their defaults."""
    cfg = parse_argv(list(argv))
    defaults = build_config({})
    out = {}
    for name in train_fields():
        value, default = _get(cfg, name), _get(defaults, name)
        if value != default:
            out[name] = value
    return out


def _get(cfg, name: str):
    for part in name.split("."):
        cfg = getattr(cfg, part)
    return cfg


def plain(value):
    """A JSON/YAML-friendly copy of a field value (tuples as lists, paths as strings)."""
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (tuple, list)):
        return [plain(v) for v in value]
    return value
