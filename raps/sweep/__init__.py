"""The experiment layer: experiment files -> Ray Tune trials (each an ordinary `raps train` run
directory) -> results tables -> the paper's figures and a claims table.

- `experiment`: experiment files (YAML), scales, the grid of trials, validation
- `fields`: `raps train`'s config fields by dotted name, read from its dataclasses
- `cost`: the dry run's cost estimate from measured training rates
- `trial`: one trial inside Ray Tune (a `raps train` subprocess, metrics reported as they are logged)
- `runner`: `raps sweep` (local Ray or a cluster, resume, failures)
- `results`: results.csv and summary.csv; `claims`: machine-checkable claims; `report`: `raps report`;
  `combined`: one report over several sweeps of a study
"""

from raps.sweep.experiment import Experiment, Trial, load, parse

__all__ = ["Experiment", "Trial", "load", "parse"]
