"""What a suite provides to `RapsEnv`: one simulated task, its arm, and its per-suite data.

A suite owns the simulator; the environment owns the action space, episode bookkeeping and rendering.
Per-suite differences (workspace, step budgets, move range, camera) are data here, never branches in
the primitives.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from gymnasium import spaces

from raps.arms.base import Arm
from raps.controls import (
    PRIOR_CONTROLS,
    SKILL_CONTROLS,
    PriorControl,
    dmp_control,
    dmp_horizon,
    vices_control,
)
from raps.primitives import PRIMITIVE_NAMES
from raps.render import CameraSpec, GeometryDetail

#: Every control mode; each task offers some of them (`Task.controls`).
CONTROLS = ("primitives", "raw", "joint_velocity", *SKILL_CONTROLS, *PRIOR_CONTROLS)

#: Low-level steps per primitive of the original code's mocap-driven suites (Meta-World, Kitchen; one
#: mocap update + one `mj_step` each). Kitchen differs only in `grasp` (200 instead of 300).
MOCAP_LOW_LEVEL_STEPS = {
    "grasp": 300,
    "release": 200,
    "lift": 300,
    "drop": 300,
    "push": 300,
    "pull": 300,
    "shift_right": 300,
    "shift_left": 300,
    "move_delta_ee_pose": 300,
    "x_twist": 300,
    "y_twist": 300,
    "angled_forward_grasp": 1100,
    "top_z_grasp": 250,
    "top_grasp": 1500,
}


#: Reward modes: "sparse" (success, the paper's), "dense" (a suite's own shaped reward) and "progress"
#: (success plus potential-based shaping on hand-object and object-goal distances, see `Task.potential`).
REWARDS = ("sparse", "dense", "progress")


@dataclass(frozen=True)
class GoalCondition:
    """How a task's success reads as "object within `radius` of the goal" in its state observation, for
    hindsight relabeling (HER): the state entries of the achieved goal (the object) and of the desired
    goal, and which of their coordinates the distance counts."""

    achieved: slice
    desired: slice
    axes: tuple[int, ...]
    radius: float

    def success(self, achieved: np.ndarray, desired: np.ndarray) -> np.ndarray:
        """Success of (batches of) achieved / desired goals, as the task itself decides it."""
        diff = np.asarray(achieved)[..., list(self.axes)] - np.asarray(desired)[..., list(self.axes)]
        return np.linalg.norm(diff, axis=-1) <= self.radius


@dataclass(frozen=True)
class SuiteDefaults:
    """Per-suite primitive data and episode defaults."""

    #: The suite's primitive set (Table 5), in canonical order.
    primitive_set: tuple[str, ...]
    #: Low-level steps per primitive (the paper's per-suite numbers).
    low_level_steps: dict[str, int]
    #: Largest distance (m) a single move argument can command.
    move_range: float
    #: Primitive horizon (single task 5, multi-task 15) and raw-control horizon.
    horizon: int
    raw_horizon: int
    camera: CameraSpec
    #: Coarser geometry for the observation frames (None: the scene as modelled).
    geometry_detail: GeometryDetail | None = None


@dataclass(frozen=True)
class TaskInfo:
    """Static facts of one registered task (`raps.suites.info`), read from its suite's class-level data
    without building a simulation."""

    task_id: str
    #: Control modes the task offers.
    controls: tuple[str, ...]
    #: Default episode length (decisions) per control mode.
    horizons: dict[str, int]
    #: Reward modes the task offers.
    rewards: tuple[str, ...]
    #: Arms `robot=` may name, the default first; () where the suite has one fixed arm.
    robots: tuple[str, ...]
    #: Success as an object-goal distance (for HER), or None.
    goal_condition: GoalCondition | None
    #: The default primitive set, and every primitive the suite can run (canonical order).
    primitive_set: tuple[str, ...]
    primitives: tuple[str, ...]
    #: Whether the arm turns the hand (rotation primitives, the 6-DOF dummy).
    turns_hand: bool
    #: Subtask names of a multi-task env (empty for single-task).
    subtasks: tuple[str, ...]

    def horizon(self, control: str) -> int:
        """The default episode length under `control`."""
        if control not in self.horizons:
            raise ValueError(
                f"control={control!r} is not offered by {self.task_id}; it offers {list(self.controls)}"
            )
        return self.horizons[control]


@dataclass(frozen=True)
class LowLevelControl:
    """One of a task's native action interfaces (the baselines that primitives are compared with)."""

    action_space: spaces.Box
    #: Runs one action (already validated and clipped to `action_space`); returns task success after it.
    step: Callable[[np.ndarray], bool]
    #: Simulator steps one action runs (its frame skip).
    low_level_steps: int
    #: Default episode length in actions.
    horizon: int
    #: Called by `RapsEnv` after every reset (and start move), for controls that switch the arm's
    #: actuation or hold targets (VICES turns the mocap weld off); None: nothing to do.
    reset: Callable[[], None] | None = None


class Task:
    """One task instance. Subclasses implement the hooks below."""

    #: Control modes the task offers; "primitives" works on every task through its `arm`, and so do
    #: the skill baselines "vices" (given a `vices_driver`) and "dmp"; the learned priors' controls
    #: "spirl" and "parrot" run on the raw control (given prior=PATH, see `use_prior_control`).
    controls: tuple[str, ...] = ("primitives", "raw", *SKILL_CONTROLS, *PRIOR_CONTROLS)
    #: The suite's name, the prefix of its task ids (a prior records the suite it was trained on).
    suite: str = ""

    defaults: SuiteDefaults
    model: mujoco.MjModel
    data: mujoco.MjData
    arm: Arm
    raw_action_space: spaces.Box
    state_space: spaces.Box
    #: Subtask names for multi-task envs (empty for single-task).
    subtasks: tuple[str, ...] = ()
    #: Simulator steps one native (raw) action runs (its frame skip).
    raw_low_level_steps: int = 1
    #: Largest hand translation (m) and rotation (rad; None: the raw action does not turn the hand) one
    #: raw action commands; VICES's pose deltas scale with them.
    raw_translation: float = 0.0
    raw_rotation: float | None = None
    #: The VICES / DMP control object once `use_low_level_control` built one (None before): its `layout`
    #: encodes actions from physical units, e.g. `task.skill.layout.encode(...)`.
    skill = None
    #: Reward modes: "sparse" (success) everywhere; "dense" where the suite ships a shaped reward;
    #: "progress" where the task implements `potential`.
    rewards: tuple[str, ...] = ("sparse",)
    #: Arms `robot=` may name, the default first; () where the suite has one fixed arm.
    robots: tuple[str, ...] = ()
    #: Arm controllers `controller=` may name, the default first; () where the suite has one.
    controllers: tuple[str, ...] = ()
    #: Whether the suite's arm turns the hand (rotation primitives, the 6-DOF dummy).
    turns_hand: bool = True

    # ---- static facts, per task name, without building a simulation (see `raps.suites.info`) -----
    @classmethod
    def rewards_for(cls, name: str) -> tuple[str, ...]:
        """The reward modes task `name` of this suite offers."""
        return cls.rewards

    @classmethod
    def defaults_for(cls, name: str) -> SuiteDefaults:
        """The per-suite data of task `name` (the instance's `defaults`)."""
        return cls.defaults

    @classmethod
    def goal_condition_for(cls, name: str) -> GoalCondition | None:
        """Task `name`'s success as an object-goal distance (the instance's `goal_condition()`)."""
        return None

    @classmethod
    def subtasks_for(cls, name: str) -> tuple[str, ...]:
        return ()

    @classmethod
    def horizon_for(cls, name: str, control: str) -> int:
        """Default episode length of task `name` under `control`: the primitive horizon, else one action
        per raw control period of the raw episode (DMP and the priors' controls: one decision per
        several periods; a prior's own steps per decision decide when it is built)."""
        from raps.priors.base import STEPS_PER_DECISION

        defaults = cls.defaults_for(name)
        if control == "primitives":
            return defaults.horizon
        if control in PRIOR_CONTROLS:
            return defaults.raw_horizon // STEPS_PER_DECISION[control]
        return dmp_horizon(defaults.raw_horizon) if control == "dmp" else defaults.raw_horizon

    @classmethod
    def info(cls, task_id: str, name: str) -> TaskInfo:
        defaults = cls.defaults_for(name)
        return TaskInfo(
            task_id=task_id,
            controls=cls.controls,
            horizons={control: cls.horizon_for(name, control) for control in cls.controls},
            rewards=cls.rewards_for(name),
            robots=cls.robots,
            goal_condition=cls.goal_condition_for(name),
            primitive_set=defaults.primitive_set,
            primitives=tuple(n for n in PRIMITIVE_NAMES if n in defaults.low_level_steps),
            turns_hand=cls.turns_hand,
            subtasks=cls.subtasks_for(name),
        )

    def seed(self, seed: int) -> None:
        """Re-seed the task's own generator (suites with randomized initial states); called by
        `RapsEnv.reset(seed=...)` before `reset()`. Fixed-goal suites ignore it."""

    def rng_state(self):
        """The state of the generator `reset()` draws the initial state from (None: fixed-goal suites
        draw nothing), so that a checkpoint can save it and a resumed run draw the same placements."""
        return None

    def set_rng_state(self, state) -> None:
        """Restore what `rng_state` returned."""

    def reset(self) -> None:
        """Put the simulation in the task's initial state (deterministic for a given task seed)."""
        raise NotImplementedError

    def start_moved(self) -> None:
        """Called after the hand was moved before the episode (reset option start_offset): a task that
        keeps reset-time observation state brings it up to date here."""

    def state(self) -> np.ndarray:
        """Low-dimensional observation (float32), consistent with `state_space`."""
        raise NotImplementedError

    def success(self) -> bool:
        """Task success in the current simulator state (called at the probe interval)."""
        raise NotImplementedError

    def use_reward(self, reward: str) -> None:
        """Called once by `RapsEnv`, before the first reset, with its reward mode (one of `rewards`)."""

    def shaped_reward(self) -> float:
        """The suite's own shaped reward for the current state (reward="dense"; called once per step,
        after it)."""
        raise NotImplementedError

    def potential(self) -> float:
        """Shaping potential of the current state for reward="progress" (<= 0, 0 at the goal): minus the
        hand-object plus object-goal distance, in units of that sum at the task's reset. The env adds its
        change over a step to the success reward (potential-based shaping, Ng, Harada and Russell 1999;
        it keeps the optimal policies of undiscounted returns; under a discount it also pays for being
        near the goal sooner)."""
        raise NotImplementedError

    def goal_condition(self) -> GoalCondition | None:
        """The task's success as an object-goal distance in its state (for HER), or None where success is
        not of that form."""
        return None

    def completed(self) -> frozenset[str]:
        """Subtasks complete in the current state (multi-task suites)."""
        return frozenset()

    def raw_step(self, action: np.ndarray) -> bool:
        """One step of the suite's native low-level action; returns task success after it."""
        raise NotImplementedError

    def vices_driver(self):
        """The `raps.controls.ImpedanceDriver` that runs VICES's impedance law on this task's arm (called
        once, by `use_low_level_control("vices")`; it may rebuild the arm)."""
        raise NotImplementedError

    def use_low_level_control(self, control: str, probe: Callable[[], bool] | None = None) -> LowLevelControl:
        """Prepare the simulation for low-level `control` (one of `controls` but "primitives") and return
        its interface. `RapsEnv` calls this once, before the first reset; tasks whose native modes need a
        different simulation setup (Kitchen's joint velocity drops the mocap weld) override it. `probe`:
        what a control whose decision spans many low-level steps (DMP) calls at its probes instead of
        `success` (a multi-task env's, which records the subtasks complete at that step)."""
        if control in SKILL_CONTROLS and control in self.controls:
            self.skill = skill = self._skill_control(control, probe)
            return LowLevelControl(
                skill.action_space, skill.step, skill.low_level_steps, skill.horizon, skill.reset
            )
        if control in PRIOR_CONTROLS:
            raise ValueError(f"control={control!r} runs a learned prior: build it with use_prior_control")
        if control != "raw":
            raise ValueError(
                f"control={control!r} is not offered by this task; it offers {list(self.controls)}"
            )
        return LowLevelControl(
            self.raw_action_space, self.raw_step, self.raw_low_level_steps, self.defaults.raw_horizon
        )

    def use_prior_control(self, prior, after_period=None) -> LowLevelControl:
        """control="spirl" / "parrot": `prior` (a `raps.priors.BehaviourPrior`, checked against this
        task by the caller) over this task's raw control (`raps.controls.prior`); `after_period` is
        called after every raw control period. `RapsEnv` calls this once, before the first reset."""
        raw = self.use_low_level_control("raw")
        self.skill = control = PriorControl(
            prior,
            raw_step=raw.step,
            raw_space=raw.action_space,
            raw_period=raw.low_level_steps,
            raw_horizon=self.defaults.raw_horizon,
            state=self.state,
            after_period=after_period,
        )
        return LowLevelControl(
            control.action_space, control.step, control.low_level_steps, control.horizon, control.reset
        )

    def _skill_control(self, control: str, probe: Callable[[], bool] | None = None):
        timing = {"raw_period": self.raw_low_level_steps, "raw_horizon": self.defaults.raw_horizon}
        if control == "dmp":
            d = self.defaults
            move = {"move_range": d.move_range, "move_steps": d.low_level_steps["move_delta_ee_pose"]}
            return dmp_control(self.arm, success=probe or self.success, **move, **timing)
        driver = self.vices_driver()  # before reading `arm`: robosuite rebuilds it
        return vices_control(
            self.arm,
            driver,
            translation_step=self.raw_translation,
            rotation_step=self.raw_rotation,
            success=self.success,
            **timing,
        )

    def close(self) -> None:
        pass
