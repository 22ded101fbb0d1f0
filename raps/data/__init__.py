"""Offline datasets in Minari's format (`raps data collect / check / info`).

`collect` runs a source's episodes (scripted primitive solutions, the planner's committed solutions,
or a trained run's rollouts) and writes one Minari dataset per layout: "primitives" (one row per
decision: the flat primitive action) and "raw" (one row per raw control period: the same decisions
re-executed as the suite's raw actions, see `raps.data.episodes`). `check` replays a raw dataset under
control="raw" from each episode's recorded start. minari is optional (`pip install "raps-rl[data]"`).
"""

from raps.data.options import Check, Collect, Info

__all__ = ["Check", "Collect", "Info", "check", "collect", "info"]


def collect(options: Collect) -> dict:
    from raps.data.dataset import collect as run

    return run(options)


def check(options: Check) -> dict:
    from raps.data.dataset import check as run

    return run(options)


def info(options: Info) -> dict:
    from raps.data.dataset import info as run

    return run(options)
