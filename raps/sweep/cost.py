"""What a sweep costs before it runs (`raps sweep --dry-run`): each trial's env steps (or wall-clock
budget) over a measured training rate for its suite, algorithm, control and observations.

Every rate says where it comes from. All were measured on the project's 2-core Xeon CPU (no GPU), each
run with one torch thread while a second run shared the machine, so they are per-trial rates at one
CPU. A trial on a GPU runs faster by a factor not measured yet: the GPU-hours below are an upper bound
(trial hours at the CPU rate times the trial's GPU share). Add a GPU row here once one is measured."""

from __future__ import annotations

from dataclasses import dataclass

from raps.sweep.experiment import Experiment, Trial


@dataclass(frozen=True)
class Rate:
    steps_per_s: float
    source: str


BENCH = "docs/benchmarks.md"
#: (suite, algo, control, obs) -> measured (or derived, as stated) env steps per second of one trial.
RATES: dict[tuple[str, str, str, str], Rate] = {
    ("metaworld", "sac", "primitives", "state"): Rate(
        19.0,
        "docs/results/metaworld-50 (2026-12-24): 6 env-step-budgeted SAC trials, sparse reward, 10 "
        "evaluations included: 14,000 env steps in 677-771 CPU s, 18.2-20.7 a CPU second (AMD family "
        "25; a family 23 VM did about half)",
    ),
    ("metaworld", "sac", "raw", "state"): Rate(
        29.0, "same sweep, 6 raw trials: 21,000 env steps in 707-743 CPU s, 28.3-29.7 a CPU second"
    ),
    ("kitchen", "sac", "primitives", "state"): Rate(
        19.0,
        "docs/results/kitchen/kitchen-pilot (2026-12-18, 20): SAC with and without self-imitation, "
        "14,570-19,425 env steps in 15 min on the seven subtasks",
    ),
    ("kitchen", "dreamer", "primitives", "state"): Rate(
        3.1,
        "docs/results/kitchen/kitchen-pilot (2026-12-18, 20): Dreamer from state, 2,700-2,875 env steps "
        "in 15 min (2,500 of them random prefill)",
    ),
    ("kitchen", "sac", "spirl", "state"): Rate(
        6.1,
        "docs/results/skill-priors/READING.md (2026-12-23): a 4-CPU-minute SAC run over SPiRL skills on "
        "kitchen-microwave, skills per CPU second after the first update (AMD family 23, where the "
        "primitive arm did 6.1 decisions per CPU second: about a third of the family 25 rate above)",
    ),
    ("kitchen", "sac", "parrot", "state"): Rate(
        8.7, "same runs: 8.7 PARROT raw periods per CPU second after the first update (AMD family 23)"
    ),
    ("kitchen", "sac", "raw", "state"): Rate(
        37.0, "DESIGN.md section 4 (2026-12-15): same, raw 7-D actions, ~37/s"
    ),
    ("robosuite", "sac", "primitives", "state"): Rate(
        3.2,
        "experiments/robosuite.yaml's cpu scale (2026-12-23, AMD family 23): one 4-CPU-minute SAC run "
        "each under the lean OSC, Lift 3.85 and Door 2.63 primitive decisions per CPU second after the "
        "first update (their mean here)",
    ),
    ("robosuite", "sac", "raw", "state"): Rate(
        12.0, "same runs: Lift 12.5 and Door 11.7 raw steps per CPU second after the first update"
    ),
    ("metaworld", "dreamer", "primitives", "state"): Rate(
        1.4,
        f"{BENCH}, 'Dreamer over primitives from state, one update per env step' (2026-12-14): "
        "900 env steps in 11 min",
    ),
    ("metaworld", "dreamer", "primitives", "pixels"): Rate(
        0.28,
        f"{BENCH}, 'Dreamer from 64x64 pixels over primitives learns drawer-close in 47 minutes' "
        "(2026-12-14): 800 env steps in 47 min, shared CPU",
    ),
    ("metaworld", "dreamer", "raw", "pixels"): Rate(
        0.7,
        f"derived: {BENCH} 'Dreamer update throughput (pixels)' 50x50 batch 4.6 s + behaviour 2.4 s per "
        "update, one update per 5 raw env steps",
    ),
    ("metaworld", "dreamer", "raw", "state"): Rate(
        2.0,
        f"derived: {BENCH} 'Dreamer update throughput (state)' 50x50 batch 0.21 s + behaviour 2.33 s per "
        "update, one update per 5 raw env steps",
    ),
}


@dataclass(frozen=True)
class TrialCost:
    trial: Trial
    env_steps: int
    seconds: float | None
    """None: no rate for this kind of trial."""
    budget: str
    source: str


def suite_of(task: str) -> str:
    return task.split("-", 1)[0]


#: The same for a trial holding a GPU: none measured yet (no GPU was lent to this project's sessions).
GPU_RATES: dict[tuple[str, str, str, str], Rate] = {}


def _lookup(table: dict, suite: str, algo: str, control: str, obs: str) -> Rate | None:
    exact = table.get((suite, algo, control, obs))
    if exact is not None:
        return exact
    for (other, a, c, o), rate in table.items():
        if (a, c, o) == (algo, control, obs):
            return Rate(rate.steps_per_s, f"{suite} not measured: {other}'s rate ({rate.source})")
    return None


def rate_for(suite: str, algo: str, control: str, obs: str, gpu: bool = False) -> Rate | None:
    """The measured rate, else the same algorithm / control / observations on another suite (flagged);
    a GPU trial without a GPU measurement gets the CPU rate, flagged as an upper bound of its time."""
    if gpu:
        rate = _lookup(GPU_RATES, suite, algo, control, obs)
        if rate is not None:
            return rate
        cpu = _lookup(RATES, suite, algo, control, obs)
        if cpu is not None:
            return Rate(
                cpu.steps_per_s,
                f"no GPU measurement, the CPU rate (an upper bound of the time): {cpu.source}",
            )
        return None
    return _lookup(RATES, suite, algo, control, obs)


def trial_cost(trial: Trial) -> TrialCost:
    from raps.sweep.fields import build_config

    cfg = build_config(trial.overrides)
    rate = rate_for(suite_of(cfg.task), cfg.algo, cfg.control, cfg.obs, gpu=trial.gpus > 0)
    budget = f"{cfg.total_steps:,} steps" + (
        f" or {cfg.max_minutes:g} min" if cfg.max_minutes is not None else ""
    )
    budget += f" or {cfg.max_cpu_minutes:g} CPU min" if cfg.max_cpu_minutes is not None else ""
    # A CPU-time budget bounds the wall-clock as a wall-clock one does where the trial has the CPUs it
    # holds to itself (CPU share 1); on a loaded machine it takes longer.
    limits = [60.0 * m for m in (cfg.max_minutes, cfg.max_cpu_minutes) if m is not None]
    if rate is None:
        unknown = f"no measured rate for {cfg.algo} {cfg.control} {cfg.obs}"
        if not limits:
            return TrialCost(trial, cfg.total_steps, None, budget, unknown)
        # The time budget still bounds it (a trial stops at whichever budget it meets first).
        return TrialCost(trial, cfg.total_steps, min(limits), budget, f"{unknown}: its time budget")
    seconds = min([cfg.total_steps / rate.steps_per_s, *limits])
    return TrialCost(trial, cfg.total_steps, seconds, budget, f"{rate.steps_per_s:g} steps/s: {rate.source}")


def estimate(exp: Experiment, skip: dict[str, str] | None = None) -> tuple[list[TrialCost], dict]:
    """Each trial's cost, and the totals over the trials that would run (those not in `skip`)."""
    skip = skip or {}
    costs = [trial_cost(t) for t in exp.trials()]
    to_run = [c for c in costs if c.trial.id not in skip]
    known = [c.seconds for c in to_run if c.seconds is not None]
    hours = sum(known) / 3600.0
    totals = {
        "trials": len(costs),
        "to_run": len(to_run),
        "unknown": len(to_run) - len(known),
        "trial_hours": hours,
        "cpu_hours": hours * exp.cpus,
        "gpu_hours": hours * exp.gpus,
    }
    return costs, totals


def dry_run_text(exp: Experiment, concurrency: int | None = None, skip: dict[str, str] | None = None) -> str:
    """The trials and their estimated cost, as `raps sweep --dry-run` prints them. `skip` maps the
    trials that would not run to why ("done" for a resumed sweep, "reused <sweep>/<trial>" for
    `--reuse`); they are listed but left out of the estimate."""
    skip = skip or {}
    costs, totals = estimate(exp, skip)
    left = f", {totals['to_run']} to run" if skip else ""
    lines = [
        f"experiment {exp.name}, scale {exp.scale}: {len(costs)} trials{left} over "
        f"{', '.join(exp.axes) or 'no axes'}; per trial {exp.cpus:g} CPU, {exp.gpus:g} GPU; "
        f"{exp.max_failures} retries",
        "",
        f"{'trial':<60} {'budget':<32} {'est. h':>7}",
    ]
    for c in costs:
        hours = "?" if c.seconds is None else f"{c.seconds / 3600:.2f}"
        why = f"  ({skip[c.trial.id]}: not run)" if c.trial.id in skip else ""
        lines.append(f"{c.trial.id:<60} {c.budget:<32} {hours:>7}{why}")
    lines += ["", "rates used (env steps/s of one trial on one CPU):"]
    for source in sorted({c.source for c in costs if c.trial.id not in skip}):
        lines.append(f"  - {source}")
    unknown = f" (+ {totals['unknown']} trials with no measured rate)" if totals["unknown"] else ""
    of = f" for the {totals['to_run']} trials to run" if skip else ""
    lines += [
        "",
        f"estimate{of}: {totals['trial_hours']:.1f} trial-hours{unknown}: "
        f"{totals['cpu_hours']:.1f} CPU-hours, "
        f"{totals['gpu_hours']:.1f} GPU-hours (at the CPU rates: an upper bound for GPU trials)",
    ]
    if concurrency:
        lines.append(
            f"with {concurrency} trials at a time: ~{totals['trial_hours'] / concurrency:.1f} h of wall-clock"
        )
    return "\n".join(lines)
