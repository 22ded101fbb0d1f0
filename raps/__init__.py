"""raps-rl: robot RL over parameterized action primitives (RAPS) on MuJoCo suites.

>>> import raps
>>> env = raps.make("metaworld-drawer-close", control="primitives", obs="state", seed=0)
>>> obs, info = env.reset()
>>> obs, reward, terminated, truncated, info = env.step(env.unwrapped.encode_action("push", 0.1))
"""

from __future__ import annotations

import inspect
import os

os.environ.setdefault("MUJOCO_GL", "egl")

from raps.env import RapsEnv, check_env_options  # noqa: E402
from raps.suites import (  # noqa: E402
    available_suites,
    check_control,
    check_controller,
    check_reward,
    check_robot,
    make_task,
    suite_tasks,
)

__version__ = "0.1.0"

_ENV_OPTIONS = frozenset(
    {
        "reward",
        "primitive_set",
        "dummy",
        "stop_tolerance",
        "terminate_on_success",
        "success_check_every",
        "render_mode",
        "render_size",
        "record_every",
        "prior",
    }
)
#: Options of the task itself (beside robot=), checked statically and given to its suite's Task.
_TASK_OPTIONS = frozenset({"controller"})


def list_tasks(suite: str | None = None) -> list[str]:
    """All task ids of the installed suites (or of one suite), e.g. 'metaworld-drawer-close'."""
    suites = available_suites()
    if suite is not None:
        if suite not in suites:
            raise ValueError(f"suite {suite!r} is not available; installed suites: {suites}")
        suites = [suite]
    return [t for s in suites for t in suite_tasks(s)]


def make(
    task: str,
    *,
    control: str = "primitives",
    obs: str = "pixels",
    image_size: int = 64,
    horizon: int | None = None,
    robot: str | None = None,
    seed: int = 0,
    **kwargs,
) -> RapsEnv:
    """Build an environment for task id `task` ("<suite>-<task>", see `list_tasks()`).

    A task's static facts (the controls, rewards and robots it offers, its default horizons) are
    `raps.suites.info(task)`; they are checked before anything is built.

    control: "primitives" (flat Box(-1, 1, (K + A,)) hybrid action), "raw" (the suite's native low-level
        action), "vices" / "dmp" (the skill baselines), "joint_velocity" (a scene's native joint-velocity
        actuation, where the suite offers it) or "spirl" / "parrot" (a learned behaviour prior's latent
        action over the raw control; needs prior=PATH, a directory written by `raps prior train`).
    obs: "pixels" (uint8 HxWx3), "state" (float32 vector) or "both" (Dict).
    horizon: decisions per episode; default 5 (multi-task 15) for primitives, else the suite's raw horizon.
    robot: the arm, for tasks that offer a choice (`info(task).robots`, the default first); else None.
    controller: who computes the arm's torques, for tasks that offer a choice (robosuite: "lean", the
        default, robosuite's OSC law on MuJoCo's functions, or "robosuite", its own controller); else None.
    seed: seeds the task (single-task mode: the fixed goal) and the env's generator.
    reward: "sparse" (default, as in the paper: 1.0 on a step with success, multi-task +1 per new
        subtask), "dense" (the suite's own shaped reward after each step, where it ships one) or
        "progress" (tasks whose success is an object-goal distance: the sparse reward plus
        potential-based shaping on the hand-object and object-goal distances).
    prior: control="spirl" / "parrot" only: the prior's directory (or a `raps.priors.BehaviourPrior`);
        refused where it was trained on another suite, state size or raw action size.
    Other keyword arguments go to `RapsEnv`: reward, primitive_set, dummy ("3dof" | "6dof" | None),
    stop_tolerance, terminate_on_success, success_check_every, render_mode, render_size, record_every.
    """
    if not isinstance(seed, (int,)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    unknown = sorted(set(kwargs) - _ENV_OPTIONS - _TASK_OPTIONS)
    if unknown:
        raise ValueError(
            f"unknown option(s) {unknown}; raps.make accepts control, obs, image_size, horizon, robot, "
            f"seed and {sorted(_ENV_OPTIONS | _TASK_OPTIONS)}"
        )
    # Static checks first (`raps.suites.info`: no simulation is built for a bad request).
    check_control(task, control)
    check_robot(task, robot)
    check_controller(task, kwargs.get("controller"))
    _check_prior(task, control, kwargs.get("prior"))
    check_reward(task, kwargs.get("reward", "sparse"))
    env_kwargs = {k: v for k, v in kwargs.items() if k not in _TASK_OPTIONS}
    static = inspect.signature(check_env_options).parameters  # the options it checks
    check_env_options(
        obs=obs,
        image_size=image_size,
        horizon=horizon,
        **{k: v for k, v in env_kwargs.items() if k in static},
    )
    task_kwargs = {} if robot is None else {"robot": robot}
    task_kwargs.update({k: kwargs[k] for k in _TASK_OPTIONS if kwargs.get(k) is not None})
    built = make_task(task, seed=seed, **task_kwargs)
    try:
        env = RapsEnv(built, control=control, obs=obs, image_size=image_size, horizon=horizon, **env_kwargs)
    except BaseException:
        built.close()  # a refused option leaves no simulation (nor its renderer) behind
        raise
    env.spec = _spec(
        task,
        control=control,
        obs=obs,
        image_size=image_size,
        horizon=horizon,
        robot=robot,
        seed=seed,
        **kwargs,
    )
    env.reset(seed=seed)
    return env


def _check_prior(task: str, control: str, prior) -> None:
    """Before anything is built: a prior control has a prior, other controls none, and a prior directory
    is one trained on the task's suite for this control (sizes are checked once the task is built)."""
    from raps.env import _check_prior_given

    _check_prior_given(control, prior)
    if isinstance(prior, (str, os.PathLike)):
        from raps.priors.base import read_info

        info = read_info(prior)
        suite = task.split("-", 1)[0]
        wrong = []
        if info.method != control:
            wrong.append(f"it is a {info.method!r} prior, control={control!r} needs a {control!r} one")
        if info.suite != suite:
            wrong.append(f"it was trained on the {info.suite!r} suite, {task} is a {suite!r} task")
        if wrong:
            raise ValueError(f"prior {str(prior)!r} does not fit {task}: " + "; ".join(wrong))


def _spec(task: str, **kwargs):
    """The gymnasium spec of an env `raps.make(task, **kwargs)` built: its registered id with these
    kwargs; `RapsEnv.spec` adds max_episode_steps (so `gymnasium.make(env.spec)` builds the same env,
    under a TimeLimit at its own horizon, as gymnasium does for any spec with max_episode_steps)."""
    from gymnasium.envs.registration import EnvSpec

    return EnvSpec(
        id=f"raps/{task}-v0",
        entry_point="raps:make",
        kwargs={"task": task, **kwargs},
        disable_env_checker=True,
    )


def _register_gymnasium_ids() -> None:
    """Register every task as "raps/<task>-v0" (entry point `raps.make`; make's keyword arguments,
    control= and horizon= included, go to it).

    The registered specs have max_episode_steps None on purpose: gymnasium.make wraps a TimeLimit at a
    registered value whatever control= or horizon= it is given, so a registered 5 would cut a raw-action
    episode (500 steps) at 5. The env truncates itself at its horizon and reports it in its spec instead:
    `gymnasium.make(id, **kwargs).spec.max_episode_steps` is the horizon of that env (5 decisions for
    single-task primitives, 15 multi-task, the suite's raw horizon for low-level controls, or the
    horizon= given), with no TimeLimit in the wrapper stack. Passing max_episode_steps=N to
    gymnasium.make adds gymnasium's TimeLimit at N as usual."""
    import gymnasium as gym

    for task_id in list_tasks():
        gid = f"raps/{task_id}-v0"
        if gid not in gym.registry:
            gym.register(id=gid, entry_point="raps:make", kwargs={"task": task_id}, disable_env_checker=True)


_register_gymnasium_ids()

__all__ = ["RapsEnv", "list_tasks", "make"]
