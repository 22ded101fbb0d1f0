"""Behaviour priors learned from offline data, the action spaces of control="spirl" and control="parrot"
(`raps prior train`; see `raps.priors.base` for the protocol and a saved prior's directory).

`METHODS` maps a method name to its module, imported when first used (torch is imported only then):
each has `Config` (a dataclass of the method's hyper-parameters, extending
`raps.priors.training.TrainingConfig`), `train(config, dataset, out_dir, *, resume=False) -> FitResult`
(`dataset`: a `raps.priors.data.PriorDataset`) and `load(path) -> BehaviourPrior`. `load_prior(path)`
reads prior.json and dispatches; `train_prior` is what `raps prior train` runs.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
from pathlib import Path

from raps.priors.base import (
    METHOD_NAMES,
    STEPS_PER_DECISION,
    BehaviourPrior,
    PriorInfo,
    check_compatible,
    decision_horizon,
    read_info,
)


class _Method:
    """A method's module, imported at first attribute access (`METHODS["spirl"].Config`)."""

    def __init__(self, module: str):
        self.module = module

    def __getattr__(self, name: str):
        return getattr(importlib.import_module(self.module), name)

    def __repr__(self) -> str:
        return f"<prior method {self.module}>"


METHODS = {"parrot": _Method("raps.priors.parrot"), "spirl": _Method("raps.priors.spirl")}


def method(name: str):
    if name not in METHODS:
        raise ValueError(f"unknown prior method {name!r}; choose one of {list(METHODS)}")
    return METHODS[name]


def load_prior(path) -> BehaviourPrior:
    """The prior saved in directory `path` (any method), ready to drive its control."""
    info = read_info(path)
    if not (Path(path) / "model.pt").is_file():
        raise ValueError(f"prior {str(path)!r} has no model.pt: its training has not finished (resume it)")
    return method(info.method).load(Path(path))


def train_prior(
    method_name: str,
    dataset_id: str | None,
    out_dir,
    *,
    data_path=None,
    steps: int | None = None,
    seed: int | None = None,
    resume: bool = False,
    config=None,
):
    """Train (or, with `resume`, continue) a prior of `method_name` on a raw-layout dataset into
    `out_dir`. A resumed prior keeps its saved config, dataset and seed; only `steps` may grow."""
    from raps.priors.data import load_dataset
    from raps.priors.training import prepare_directory

    m = method(method_name)
    saved = prepare_directory(Path(out_dir), resume)  # refuses to overwrite before anything is loaded
    if saved is not None:
        if saved.get("method") != method_name:
            raise ValueError(
                f"--resume: {str(out_dir)!r} holds a {saved.get('method')!r} prior, not {method_name!r}"
            )
        saved_id = saved["dataset"]["id"]
        if dataset_id is not None and dataset_id != saved_id:
            raise ValueError(
                f"--resume: the prior in {str(out_dir)!r} was trained on {saved_id!r}, not {dataset_id!r}"
            )
        if seed is not None and seed != saved["seed"]:
            raise ValueError(f"--resume: the prior was trained with seed {saved['seed']}, not {seed}")
        fields = {f.name for f in dataclasses.fields(m.Config)}
        config = m.Config(**{k: v for k, v in saved["config"].items() if k in fields})
        config = dataclasses.replace(config, steps=max(config.steps, steps or 0))
        dataset_id = saved_id
        data_path = data_path if data_path is not None else saved["dataset"].get("data_path")
    else:
        if dataset_id is None:
            raise ValueError("give --dataset ID (a raw-layout dataset written by raps data collect)")
        config = config if config is not None else m.Config()
        changes = {k: v for k, v in (("steps", steps), ("seed", seed)) if v is not None}
        config = dataclasses.replace(config, **changes)
    config.check()
    dataset = load_dataset(dataset_id, data_path)
    if saved is not None:
        _check_same_dataset(saved["dataset"], dataset.record(), out_dir)
    return m.train(config, dataset, Path(out_dir), resume=saved is not None)


def _check_same_dataset(saved: dict, now: dict, out_dir) -> None:
    """A resumed prior continues on the very data it started on: a dataset collected again under the same
    id (other episodes, seeds or commit) would change the split and batches under the restored state."""
    from raps.priors.training import _plain

    now = json.loads(json.dumps(now, default=_plain))  # as prior.json stores it
    changed = [k for k in ("metadata", "episodes") if saved.get(k) != now.get(k)]
    if changed:
        raise ValueError(
            f"--resume: dataset {now['id']!r} is not the one the prior in {str(out_dir)!r} was trained on "
            f"(its {' and '.join(changed)} changed; was it collected again?): train a new prior with "
            "another --out"
        )


__all__ = [
    "METHODS",
    "METHOD_NAMES",
    "STEPS_PER_DECISION",
    "BehaviourPrior",
    "PriorInfo",
    "check_compatible",
    "decision_horizon",
    "load_prior",
    "method",
    "read_info",
    "train_prior",
]
