"""`RapsEnv`: a Gymnasium env = one suite task + its arm + the primitive library (or raw control).

Info contract of `step()` (DESIGN.md section 2), defined here once. Every key is present on every step,
with one type and shape per env and control mode whatever primitive ran, so that Gymnasium's vector envs
(`SyncVectorEnv`, `AsyncVectorEnv`, `make_vec`) can stack infos:

* ``primitive`` (str), ``primitive_index`` (int): the primitive executed (low-level control: the
  control's name, e.g. "raw", and -1);
* ``low_level_steps`` (int): simulator-level steps actually executed by this step;
* ``success`` (bool): task success reached at any probed low-level step of this step;
* ``args`` (float64 array, fixed length per env): primitives: the chosen primitive's physical args
  first, zero-padded to the most args any primitive of the env takes; low-level control: the clipped
  action actually applied (the action space's size);
* ``num_args`` (int): how many leading entries of ``args`` are meaningful (``args[:num_args]``);
* ``pos_error`` (float, m): end-effector distance to the last phase's clipped target at the end of a
  primitive; 0.0 where a step has no position target (twists, low-level control);
* ``sim_unstable`` (bool): the simulator diverged; the episode is then truncated;
* ``completed_tasks`` (list[str], multi-task only): subtasks completed so far this episode, sorted.

Padding is 0.0, not NaN, because Gymnasium's `check_env` compares infos with `==`, under which NaN never
equals itself. Reset infos are empty.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from raps.controls.prior import PRIOR_CONTROLS
from raps.primitives import ActionCodec, Phase, build_specs, execute, run_phase
from raps.render import FastRenderer
from raps.suites.base import CONTROLS, REWARDS, LowLevelControl, Task

OBS_MODES = ("pixels", "state", "both")


class RapsEnv(gym.Env):
    """See `raps.make` for the arguments."""

    metadata = {"render_modes": ["rgb_array", "rgb_array_list"], "render_fps": 30}
    _spec: EnvSpec | None = None

    def __init__(
        self,
        task: Task,
        *,
        control: str = "primitives",
        obs: str = "pixels",
        reward: str = "sparse",
        image_size: int = 64,
        horizon: int | None = None,
        primitive_set: list[str] | None = None,
        dummy: str | None = "3dof",
        stop_tolerance: float | None = None,
        terminate_on_success: bool = False,
        success_check_every: int = 50,
        render_mode: str | None = None,
        render_size: int = 256,
        record_every: int = 10,
        prior=None,
    ):
        _check_options(task, control, reward)
        _check_prior_given(control, prior)
        check_env_options(
            obs=obs,
            render_mode=render_mode,
            horizon=horizon,
            stop_tolerance=stop_tolerance,
            image_size=image_size,
            success_check_every=success_check_every,
            render_size=render_size,
            record_every=record_every,
            primitive_set=primitive_set,
            dummy=dummy,
        )
        self.task = task
        self.arm = task.arm
        self.control, self.obs_mode, self.image_size = control, obs, int(image_size)
        self.reward_mode = reward
        task.use_reward(reward)  # before the control: robosuite's VICES rebuild keeps its reward mode
        self.stop_tolerance, self.terminate_on_success = stop_tolerance, terminate_on_success
        self.success_check_every, self.record_every = int(success_check_every), int(record_every)
        self.render_mode, self.render_size = render_mode, int(render_size)
        #: The behaviour prior of control="spirl" / "parrot" (None under other controls).
        self.prior = _load_prior(task, control, prior) if control in PRIOR_CONTROLS else None
        self._set_up_actions(primitive_set, dummy, horizon)
        self._set_up_observations()
        self._frames: list[np.ndarray] = []
        self._t = 0
        self._completed: set[str] = set()  # this episode's completed subtasks (multi-task)
        self._reached: set[str] = set()  # subtasks seen complete during the current step
        self._bad_qacc = 0
        self.task_rng_before_reset = None

    def _set_up_actions(self, primitive_set, dummy, horizon) -> None:
        """Action space, horizon and info layout of the control mode (primitives or a low-level one)."""
        task, d = self.task, self.task.defaults
        self._low_level: LowLevelControl | None = None
        if self.control == "primitives":
            names = d.primitive_set if primitive_set is None else tuple(primitive_set)
            self.primitives = build_specs(names, d.low_level_steps, d.move_range, dummy)
            self.codec: ActionCodec | None = ActionCodec(self.primitives)
            self.action_space = self.codec.space
            self.horizon = int(horizon or d.horizon)
            self._info_args_size = max(spec.num_args for spec in self.primitives)
        else:
            self.primitives, self.codec = [], None
            if self.prior is not None:
                # A multi-task env records the subtasks complete after every raw period of a decision.
                after = self._probe if task.subtasks else None
                self._low_level = task.use_prior_control(self.prior, after_period=after)
            else:
                # DMP's 200-step decisions probe the subtasks of a multi-task env as primitives do.
                probe = self._probe if task.subtasks else None
                self._low_level = task.use_low_level_control(self.control, probe=probe)
            self.arm = task.arm  # a control may rebuild it (VICES on an OSC arm)
            self.action_space = self._low_level.action_space
            self.horizon = int(horizon or self._low_level.horizon)
            self._info_args_size = int(np.prod(self.action_space.shape))

    def _set_up_observations(self) -> None:
        task, d, size = self.task, self.task.defaults, self.image_size
        pixel_space = spaces.Box(0, 255, (size, size, 3), np.uint8)
        self.observation_space = {
            "pixels": pixel_space,
            "state": task.state_space,
            "both": spaces.Dict({"pixels": pixel_space, "state": task.state_space}),
        }[self.obs_mode]
        self._obs_renderer = (
            FastRenderer(task.model, size, size, d.camera, detail=d.geometry_detail)
            if self.obs_mode != "state"
            else None
        )
        self._view_renderer = (
            FastRenderer(task.model, self.render_size, self.render_size, d.camera)
            if self.render_mode is not None
            else None
        )

    @property
    def spec(self) -> EnvSpec | None:
        """Gymnasium's spec of this env (set by `raps.make` and by `gymnasium.make`), whose
        `max_episode_steps` is this env's own horizon: the step it truncates at, for the control and
        horizon it was built with. `gymnasium.make` sets a spec without one (the ids are registered
        without one: see `raps._register_gymnasium_ids`), so it is filled in here, and no TimeLimit
        is wrapped around the env's own truncation."""
        if self._spec is None:
            return None
        return dataclasses.replace(self._spec, max_episode_steps=self.horizon)

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        self._spec = value

    # ---- public helpers of the contract ----------------------------------------------------------
    def encode_action(self, name: str, *args: float) -> np.ndarray:
        return self._require_codec().encode(name, *args)

    def decode_action(self, action) -> tuple[str, np.ndarray]:
        return self._require_codec().decode(action)

    def _require_codec(self) -> ActionCodec:
        if self.codec is None:
            raise ValueError("encode_action/decode_action need control='primitives'")
        return self.codec

    # ---- gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        offset = options.pop("start_offset", None)
        if options:
            raise ValueError(f"unknown reset option(s) {sorted(options)}; RapsEnv.reset accepts start_offset")
        if offset is not None:
            offset = np.asarray(offset, dtype=np.float64)
            if offset.shape != (3,) or not np.all(np.isfinite(offset)):
                raise ValueError(f"start_offset must be 3 finite numbers (m), got {offset!r}")
        if seed is not None:
            self.task.seed(seed)
        #: The task generator's state before this reset's draw (a checkpoint at an episode boundary,
        #: after a vector env's automatic reset, saves it: the resumed run draws that episode again).
        self.task_rng_before_reset = self.task.rng_state()
        self.task.reset()
        if offset is not None:
            self._move_start(offset)
        if self._low_level is not None and self._low_level.reset is not None:
            self._low_level.reset()  # after the start move: VICES turns the weld off
        self._potential = self.task.potential() if self.reward_mode == "progress" else 0.0
        self._t = 0
        self._completed, self._reached = set(), set()
        self._bad_qacc = self._qacc_warnings()
        self._frames = []
        if self.render_mode == "rgb_array_list":
            self._record()
        return self._observe(), {}

    def restore_task_rng(self, state) -> None:
        """Put the task's generator back to a saved `task_rng_before_reset` (resume)."""
        self.task.set_rng_state(state)

    def _move_start(self, offset: np.ndarray) -> None:
        """Reset option start_offset, the one way to move the hand before an episode (training's
        exploring starts, demonstrations, the scripted tests' seeded starts): move it toward its
        position + `offset` (world, m; the target is clipped to the arm's workspace) with the gripper
        open, as a move_delta_ee_pose phase of as many low-level steps (so that episodes can start from
        other hand positions than the scene's one reset pose)."""
        steps = self.task.defaults.low_level_steps["move_delta_ee_pose"]
        run_phase(self.arm, Phase(delta_pos=tuple(offset), gripper=-1.0), steps)
        self.task.start_moved()

    def step(self, action):
        if self._low_level is not None:
            return self._step_low_level(action)
        name, args = self.codec.decode(action)
        index = self.codec.index(name)
        on_step, recording = None, self.render_mode == "rgb_array_list"
        if recording:
            every = self.record_every

            def on_step(k: int) -> None:
                if k % every == 0:
                    self._record()

        outcome = execute(
            self.arm,
            self.primitives[index],
            args,
            success_probe=self._probe,
            probe_every=self.success_check_every,
            stop_tolerance=self.stop_tolerance,
            on_step=on_step,
        )
        info = self._step_info(
            name, index, outcome.low_level_steps, outcome.success, args, outcome.final_pos_error
        )
        # on_step recorded the last low-level step when the primitive's step count divides by record_every
        frame_taken = recording and outcome.low_level_steps % self.record_every == 0
        return self._finish(outcome.success, info, frame_taken=frame_taken)

    def _step_low_level(self, action):
        space = self.action_space
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"action cannot be converted to a float array: {e}") from None
        if a.shape != space.shape:
            raise ValueError(f"action has shape {a.shape}, expected {space.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action contains NaN or inf")
        applied = np.clip(a, space.low, space.high)
        success = bool(self._low_level.step(applied))
        info = self._step_info(
            self.control, -1, self._low_level.low_level_steps, success, applied.ravel(), pos_error=0.0
        )
        return self._finish(success, info)

    def _step_info(self, primitive: str, index: int, low_level_steps, success, args, pos_error) -> dict:
        """The keys every step reports, as plain Python / fixed-shape NumPy values (see the module doc)."""
        padded = np.zeros(self._info_args_size, dtype=np.float64)
        padded[: len(args)] = args
        return {
            "primitive": str(primitive),
            "primitive_index": int(index),
            "low_level_steps": int(low_level_steps),
            "success": bool(success),
            "args": padded,
            "num_args": len(args),
            "pos_error": float(pos_error),
        }

    def _finish(self, success: bool, info: dict, frame_taken: bool = False):
        """Reward, termination and the step's frame. Frames (rgb_array_list): a primitive's every
        `record_every`-th low-level step and its end (`frame_taken`: that end was just recorded); under
        a low-level control every `record_every`-th step and the episode's last."""
        self._t += 1
        subtasks = self.task.subtasks
        if subtasks:
            # Subtasks count once they were complete at any probed step of this primitive, or now.
            newly = (self._reached | set(self.task.completed())) - self._completed
            self._completed |= newly
            self._reached = set()
            reward = float(len(newly))
            info["completed_tasks"] = sorted(self._completed)
            success = len(self._completed) == len(subtasks)
            info["success"] = bool(success)
        elif self.reward_mode == "dense":
            reward = float(self.task.shaped_reward())
            if not np.isfinite(reward):  # a diverged simulation (truncated below): nothing to learn from
                reward = 0.0
        else:
            reward = 1.0 if success else 0.0
            if self.reward_mode == "progress":
                potential = float(self.task.potential())
                if np.isfinite(potential):
                    reward += potential - self._potential
                    self._potential = potential
        terminated = bool(success and self.terminate_on_success)
        truncated = self._t >= self.horizon
        unstable = self._qacc_warnings() > self._bad_qacc or not np.all(np.isfinite(self.task.data.qpos))
        info["sim_unstable"] = bool(unstable)
        truncated = truncated or unstable
        if self.render_mode == "rgb_array_list":
            if self._low_level is None:
                if not frame_taken:
                    self._record()
            elif self._t % self.record_every == 0 or terminated or truncated:
                self._record()
        return self._observe(), reward, terminated, bool(truncated and not terminated), info

    def _probe(self) -> bool:
        if self.task.subtasks:
            self._reached |= self.task.completed()
            return False
        return self.task.success()

    def _qacc_warnings(self) -> int:
        return int(self.task.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)

    def _observe(self):
        if self.obs_mode == "state":
            return self.task.state()
        mujoco.mj_forward(self.task.model, self.task.data)
        pixels = self._obs_renderer.render(self.task.data)
        if self.obs_mode == "pixels":
            return pixels
        return {"pixels": pixels, "state": self.task.state()}

    # ---- rendering -------------------------------------------------------------------------------
    def _record(self) -> None:
        self._frames.append(self._view_renderer.render(self.task.data))

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        if self.render_mode == "rgb_array":
            mujoco.mj_forward(self.task.model, self.task.data)
            return self._view_renderer.render(self.task.data)
        frames, self._frames = self._frames, []
        return frames

    def close(self) -> None:
        for r in (self._obs_renderer, self._view_renderer):
            if r is not None:
                r.close()
        self._obs_renderer = self._view_renderer = None
        self.task.close()


def _check_choice(label: str, value, allowed) -> None:
    if value not in allowed:
        raise ValueError(f"{label}={value!r} is not allowed; choose one of {list(allowed)}")


def _check_options(task: Task, control, reward) -> None:
    """The options that depend on the task (the rest: `check_env_options`)."""
    _check_choice("control", control, CONTROLS)
    if control not in task.controls:
        raise ValueError(f"control={control!r} is not offered by this task; it offers {list(task.controls)}")
    _check_choice("reward", reward, REWARDS)
    if reward not in task.rewards:
        raise ValueError(f"reward={reward!r} is not offered by this task; it offers {list(task.rewards)}")


def check_env_options(
    *,
    obs="pixels",
    render_mode=None,
    horizon=None,
    stop_tolerance=None,
    image_size=64,
    success_check_every=50,
    render_size=256,
    record_every=10,
    primitive_set=None,
    dummy="3dof",
) -> None:
    """The options of `RapsEnv` that need no task, checked (raps.make: before the simulation is built)."""
    _check_choice("obs", obs, OBS_MODES)
    _check_choice("render_mode", render_mode, (None, *RapsEnv.metadata["render_modes"]))
    _check_choice("dummy", dummy, ("3dof", "6dof", None))
    if horizon is not None and (
        not isinstance(horizon, (int, np.integer)) or isinstance(horizon, bool) or horizon < 1
    ):
        raise ValueError(f"horizon must be a positive integer or None, got {horizon!r}")
    if stop_tolerance is not None and not (
        isinstance(stop_tolerance, (int, float, np.floating))
        and np.isfinite(stop_tolerance)
        and stop_tolerance > 0
    ):
        raise ValueError(f"stop_tolerance must be None or a positive float, got {stop_tolerance!r}")
    if primitive_set is not None and (
        isinstance(primitive_set, (str, bytes)) or not all(isinstance(n, str) for n in primitive_set)
    ):
        raise ValueError(
            f"primitive_set must be a list of primitive names, e.g. ['grasp', 'lift'], got {primitive_set!r}"
        )
    _check_positive(
        image_size=image_size,
        success_check_every=success_check_every,
        render_size=render_size,
        record_every=record_every,
    )


def _check_prior_given(control: str, prior) -> None:
    if control in PRIOR_CONTROLS and prior is None:
        raise ValueError(
            f"control={control!r} runs a learned behaviour prior: give prior=PATH, a directory written by "
            f"`raps prior train --method {control}`"
        )
    if control not in PRIOR_CONTROLS and prior is not None:
        raise ValueError(
            f"prior= applies to control in {list(PRIOR_CONTROLS)} only; control={control!r} takes none"
        )


def _load_prior(task: Task, control: str, prior):
    """The prior of a prior control: a directory (checked against the task from its prior.json before
    torch loads the model) or a `BehaviourPrior` object (checked by its attributes)."""
    from raps.priors.base import check_compatible, read_info

    state_dim, action_dim = int(task.state_space.shape[0]), int(task.raw_action_space.shape[0])
    if isinstance(prior, (str, bytes)) or hasattr(prior, "__fspath__"):
        from raps.priors import load_prior

        info = read_info(prior)
        check_compatible(info, control=control, suite=task.suite, state_dim=state_dim, action_dim=action_dim)
        prior = load_prior(prior)
    missing = [
        a
        for a in ("method", "latent_dim", "latent_bound", "steps_per_decision", "state_dim", "action_dim")
        if not hasattr(prior, a)
    ]
    if missing or not all(callable(getattr(prior, m, None)) for m in ("reset", "begin", "action")):
        raise ValueError(
            f"prior= must be a prior directory or a raps.priors.BehaviourPrior; {type(prior).__name__} "
            f"lacks {missing or 'reset/begin/action'}"
        )
    check_compatible(prior, control=control, suite=task.suite, state_dim=state_dim, action_dim=action_dim)
    return prior


def _check_positive(**values) -> None:
    for label, value in values.items():
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"{label} must be a positive integer, got {value!r}")
