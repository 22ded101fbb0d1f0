"""`raps train`: one command trains SAC / PPO (Stable-Baselines3) or Dreamer on any registered task.

This module validates a `TrainConfig` (`validate`), derives the values that follow from it (`derive`)
and dispatches the run to its algorithm's trainer (`train`). The config lives in `raps.agents.config`,
the run directory's files in `raps.runs`, the loops in `raps.agents`; importing this module imports
neither torch nor Stable-Baselines3.

A run directory holds `config.json` (the config as given plus the values derived from it),
TensorBoard events (`tb/`), `metrics.csv`, checkpoints (`checkpoints/step_<n>/`: model with its
optimizers, replay buffer, RNG states, counters) and eval videos (`videos/`). An existing run directory
is never touched without `--resume` (continue from its last checkpoint) or `--force` (move the old one
aside to `<dir>.old-<time>`, then start over).

Resume is exact on CPU: checkpoints are taken between updates at episode (and rollout) boundaries,
and every generator the learner draws from (torch, SB3's use of NumPy's global generator, the action
space's warm-up sampler) is saved and restored, so an interrupted and resumed run writes the same
metrics and weights as an uninterrupted one.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from raps import runs
from raps.agents.common import make_env
from raps.agents.config import DUMMIES, PRIOR_CONTROLS, Derived, TrainConfig, primitive_names
from raps.agents.domains import check_domains
from raps.agents.sb3.options import check_options
from raps.runs import MetricsLog, stop

#: Importable from here as before the layers were split (callers and tests use these names).
__all__ = [
    "Derived",
    "MetricsLog",
    "TrainConfig",
    "config_from_json",
    "default_run_dir",
    "derive",
    "make_env",
    "primitive_names",
    "train",
    "validate",
]


def validate(cfg: TrainConfig) -> None:
    import raps
    from raps.suites import check_controller, check_reward, check_robot

    check_domains(cfg)  # every field's own domain first: the checks below may rely on them
    if cfg.resume and cfg.force:
        raise ValueError("--resume and --force exclude each other")
    if cfg.eval_starts == "offsets" and cfg.control == "joint_velocity":
        raise ValueError(
            "eval_starts='offsets' moves the hand through the mocap weld, which control='joint_velocity' "
            "turns off (the offsets would not be reached); use eval_starts='reset'"
        )
    if getattr(cfg, "eval_at", None) is not None and cfg.eval_count is not None:
        raise ValueError("eval_at (evaluations at given env steps) and eval_count exclude each other")
    tasks = raps.list_tasks()
    if cfg.task not in tasks:
        raise ValueError(f"unknown task {cfg.task!r}; registered tasks: {tasks}")
    check_reward(cfg.task, cfg.reward)
    check_robot(cfg.task, cfg.robot)
    check_controller(cfg.task, cfg.controller)
    _validate_prior(cfg)
    _validate_algo_sizes(cfg)
    _validate_primitives(cfg)
    check_options(cfg, horizon=lambda: derive(cfg).horizon)
    if cfg.device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise ValueError("device='cuda' but no CUDA device is available; use --device cpu or auto")


def _validate_prior(cfg: TrainConfig) -> None:
    """prior: given for (and only for) the prior controls, a prior directory of that method trained on
    the task's suite (sizes are checked when the env is built). Torch-free: reads prior.json."""
    from raps.priors.base import read_info

    if cfg.control in PRIOR_CONTROLS and cfg.prior is None:
        raise ValueError(
            f"control={cfg.control!r} runs a learned behaviour prior: give --prior DIR, a directory "
            f"written by `raps prior train --method {cfg.control}`"
        )
    if cfg.control not in PRIOR_CONTROLS:
        if cfg.prior is not None:
            raise ValueError(
                f"prior is for control in {list(PRIOR_CONTROLS)} only; control={cfg.control!r} takes none"
            )
        return
    if cfg.control == "spirl" and cfg.algo == "sac" and cfg.obs != "state":
        raise ValueError(
            "control='spirl' with algo='sac' trains PriorSAC, whose KL to the skill prior p(z|s) reads the "
            "state from the replay buffer's observations: it needs obs='state' (got obs="
            f"{cfg.obs!r})"
        )
    info = read_info(cfg.prior)
    suite = cfg.task.split("-", 1)[0]
    if info.method != cfg.control or info.suite != suite:
        raise ValueError(
            f"prior {str(cfg.prior)!r} is a {info.method!r} prior trained on the {info.suite!r} suite "
            f"({info.dataset}); control={cfg.control!r} on {cfg.task} needs a {cfg.control!r} prior of "
            f"the {suite!r} suite"
        )


def prior_record(cfg: TrainConfig) -> dict | None:
    """config.json's record of the run's prior: its directory (as given and absolute), the sha256 of
    its prior.json and of its weights (`weights_sha256`, from prior.json; absent for priors trained
    before it was recorded). A resumed run refuses a prior whose weights changed since (or, without a
    weights hash, whose prior.json did): a prior retrained to the same weights elsewhere is the same."""
    if cfg.prior is None:
        return None
    from raps.priors.base import read_info

    info = read_info(cfg.prior)
    out = {
        "path": str(cfg.prior),
        "absolute": str(Path(cfg.prior).resolve()),
        "prior_json_sha256": info.sha256,
    }
    if info.record.get("weights_sha256"):
        out["weights_sha256"] = info.record["weights_sha256"]
    return out


def _same_prior(saved: dict, now: dict) -> tuple[bool, str]:
    """Whether a resumed run's prior is the one it started with, and the hash it was judged by."""
    if saved.get("weights_sha256") and now.get("weights_sha256"):
        return saved["weights_sha256"] == now["weights_sha256"], "weights_sha256"
    return saved["prior_json_sha256"] == now["prior_json_sha256"], "prior_json_sha256"


def _validate_primitives(cfg: TrainConfig) -> None:
    """dummy / primitive_set: allowed values, names the task's suite offers, primitives control only."""
    from raps.primitives.library import PRIMITIVE_NAMES

    if cfg.dummy not in DUMMIES:
        raise ValueError(f"dummy={cfg.dummy!r} is not allowed; choose one of {list(DUMMIES)}")
    names = primitive_names(cfg)
    if names is None and cfg.dummy == "3dof":
        return
    if cfg.control != "primitives":
        raise ValueError(
            f"dummy and primitive_set choose primitives; control={cfg.control!r} has none (use "
            "control='primitives', or leave dummy='3dof' and primitive_set unset)"
        )
    if names is not None:
        if not names:
            raise ValueError("primitive_set is empty; give comma-separated names, e.g. grasp,lift,push")
        unknown = [n for n in names if n not in PRIMITIVE_NAMES]
        if unknown:
            raise ValueError(
                f"primitive_set: unknown primitive(s) {unknown}; primitives: {list(PRIMITIVE_NAMES)}"
            )
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"primitive_set names {repeated} more than once")
        if cfg.dummy == "6dof" and "move_delta_ee_pose" not in names:
            raise ValueError(
                "dummy='6dof' configures move_delta_ee_pose, which primitive_set leaves out; add it or "
                "keep dummy='3dof'"
            )
    _validate_suite_primitives(cfg, names)


def _validate_suite_primitives(cfg: TrainConfig, names: tuple[str, ...] | None) -> None:
    """What the task's suite can run: its primitives' step budgets, and whether its arm turns the hand."""
    from raps.suites import info

    facts = info(cfg.task)
    offered, position_only = list(facts.primitives), not facts.turns_hand
    chosen = facts.primitive_set if names is None else names
    missing = [n for n in chosen if n not in offered]
    if missing:
        raise ValueError(
            f"primitive_set: {missing} not available on {cfg.task}; its primitives: {offered} (its "
            f"default set: {list(facts.primitive_set)})"
        )
    if cfg.dummy == "none" and all(n == "move_delta_ee_pose" for n in chosen):
        raise ValueError("the primitive set is empty once dummy='none' removes move_delta_ee_pose")
    if cfg.dummy == "6dof" and position_only:
        raise ValueError(
            f"dummy='6dof' turns the hand; {cfg.task}'s OSC position control does not (use '3dof' or 'none')"
        )


def _validate_algo_sizes(cfg: TrainConfig) -> None:
    """Sizes that depend on each other (each field's own domain is checked already)."""
    cfg.dreamer.envs_for(cfg.task)  # a bad dreamer.n_envs fails here, before a run directory exists
    if cfg.algo == "ppo":
        rollout = cfg.ppo.n_steps * cfg.ppo.n_envs
        if rollout % cfg.ppo.n_minibatches:
            raise ValueError(
                f"ppo.n_minibatches={cfg.ppo.n_minibatches} must divide a rollout, ppo.n_steps * "
                f"ppo.n_envs = {rollout}"
            )
    if cfg.algo == "dreamer" and cfg.obs == "pixels" and cfg.image_size not in (None, 64):
        raise ValueError(
            f"image_size={cfg.image_size}: Dreamer's pixel encoder and decoder are 64x64; leave "
            "image_size unset (64) for algo='dreamer'"
        )


def derive(cfg: TrainConfig) -> Derived:
    import torch

    from raps.suites import info

    horizon = cfg.horizon or info(cfg.task).horizon(cfg.control)  # a static fact: no env is built
    if cfg.horizon is None and cfg.control in PRIOR_CONTROLS and cfg.prior is not None:
        from raps.priors.base import decision_horizon, read_info

        # The prior's own steps per decision (prior.json, no torch) over the task's raw episode.
        horizon = decision_horizon(info(cfg.task).horizon("raw"), read_info(cfg.prior).steps_per_decision)
    algo_gamma = {"sac": cfg.sac.gamma, "ppo": cfg.ppo.gamma}.get(cfg.algo)
    gamma = (
        algo_gamma
        if algo_gamma is not None
        else (1.0 - 1.0 / horizon if cfg.control == "primitives" else 0.99)
    )
    image = cfg.image_size or (84 if cfg.algo == "ppo" else 64)
    n_envs = {"ppo": cfg.ppo.n_envs, "dreamer": cfg.dreamer.envs_for(cfg.task)}.get(cfg.algo, 1)
    quantum = horizon * n_envs
    if cfg.algo == "ppo":
        quantum = math.lcm(quantum, cfg.ppo.n_steps * n_envs)
    device = cfg.device if cfg.device != "auto" else ("cuda" if torch.cuda.is_available() else "cpu")
    return Derived(horizon, float(gamma), int(image), n_envs, quantum, device)


def default_run_dir(cfg: TrainConfig) -> Path:
    on = f"-{cfg.robot}" if cfg.robot else ""
    placement = "" if cfg.task_seed is None else f"-t{cfg.task_seed}"
    # Ablations get their own directory, so that they never collide with the run they are compared to.
    names = primitive_names(cfg)
    ablation = ("" if cfg.dummy == "3dof" else f"-dummy-{cfg.dummy}") + (
        "" if names is None else "-set-" + "+".join(names)
    )
    return Path("runs") / (
        f"{cfg.task}{on}-{cfg.algo}-{cfg.control}-{cfg.obs}-s{cfg.seed}{placement}{ablation}"
    )


def _run_dir(cfg: TrainConfig) -> Path:
    run = Path(cfg.run_dir) if cfg.run_dir is not None else default_run_dir(cfg)
    return runs.prepare_run_dir(run, resume=cfg.resume, force=cfg.force)


def config_from_json(data: dict) -> TrainConfig:
    """The TrainConfig of a run's config.json (`raps.runs.config_from_json`: nested configs rebuilt from
    their field types; fields added later load as old runs had them)."""
    return runs.config_from_json(data, TrainConfig)


def _reproducible(cfg: TrainConfig) -> bool:
    """Whether the run uses the reproducible mode: a resumed run as it started (its saved config.json,
    read without torch; a run saved before the mode ran without it), a new one as `cfg` says."""
    if not cfg.resume or not isinstance(cfg.run_dir, (str, Path, type(None))):
        return cfg.reproducible  # a bad run_dir is refused by validate, which runs next
    try:
        run = Path(cfg.run_dir) if cfg.run_dir is not None else default_run_dir(cfg)
    except (TypeError, ValueError, KeyError):
        return cfg.reproducible
    if (run / "config.json").exists():
        try:
            return bool(json.loads((run / "config.json").read_text())["config"].get("reproducible", False))
        except (OSError, ValueError, KeyError):
            pass  # an unreadable config: the resume fails on it with its own message
    return cfg.reproducible


def train(cfg: TrainConfig, *, keep_total_steps: bool = False) -> Path:
    """Run (or resume) training; returns the run directory. On resume the saved run's step target
    grows to `cfg.total_steps` if that is larger; `keep_total_steps` keeps the saved target (the CLI sets
    it when `--total-steps` was not given)."""
    from raps import machine

    mode = machine.pin_environment(_reproducible(cfg), cfg.device)  # before anything imports torch
    validate(cfg)
    if cfg.resume:
        run = _run_dir(cfg)
        if not (run / "config.json").is_file():
            raise ValueError(
                f"--resume: {run} holds no config.json (no run of raps train to continue); give the run's "
                "directory, or start a new run without --resume"
            )
        saved = json.loads((run / "config.json").read_text())
        resumed = config_from_json(saved)
        for flag, given, had in (
            ("--max-minutes", cfg.max_minutes, resumed.max_minutes),
            ("--max-cpu-minutes", cfg.max_cpu_minutes, resumed.max_cpu_minutes),
        ):
            if given is not None and had is None:
                raise ValueError(
                    f"--resume {flag} {given}: the run was started without that budget and a resume may "
                    "only grow a run's budgets; continue it without the flag, or start a new run"
                )
        # The saved run defines the experiment; only the length (steps, wall-clock and CPU budgets) may
        # grow (an eval_count grid spans the grown budget from there on).
        minutes = resumed.max_minutes
        if cfg.max_minutes is not None and minutes is not None:
            minutes = max(minutes, cfg.max_minutes)
        cpu_minutes = resumed.max_cpu_minutes
        if cfg.max_cpu_minutes is not None and cpu_minutes is not None:
            cpu_minutes = max(cpu_minutes, cfg.max_cpu_minutes)
        cfg = dataclasses.replace(
            resumed,
            resume=True,
            total_steps=resumed.total_steps
            if keep_total_steps
            else max(cfg.total_steps, resumed.total_steps),
            max_minutes=minutes,
            max_cpu_minutes=cpu_minutes,
            progress=cfg.progress,
            run_dir=run,
        )
    else:
        run = _run_dir(cfg)
        cfg = dataclasses.replace(cfg, run_dir=run, primitive_set=primitive_names(cfg))
    derived = derive(cfg)
    record = runs.config_to_json(cfg, derived)
    prior = prior_record(cfg)
    if prior is not None:
        saved_prior = saved.get("prior") if cfg.resume else None
        same, key = _same_prior(saved_prior, prior) if saved_prior else (True, "")
        if not same:
            was, now = saved_prior[key][:12], prior[key][:12]
            what = "weights" if key == "weights_sha256" else "prior.json"
            raise ValueError(
                f"--resume: the prior {prior['path']!r} changed since the run started (the sha256 of its "
                f"{what} was {was}..., now {now}...)"
            )
        record["prior"] = prior
    (run / "config.json").write_text(json.dumps(record, indent=2))
    machine.write_run_record(run, machine.enter_mode(mode, derived.device), resumed=cfg.resume)
    with stop.on_sigterm():  # SIGTERM: checkpoint at the next boundary, then Terminated (exit 143)
        if cfg.algo == "dreamer":
            from raps.agents.dreamer.trainer import train_dreamer

            train_dreamer(cfg, derived, run)
        else:
            from raps.agents.sb3.trainer import train_sb3

            train_sb3(cfg, derived, run)
    return run
