"""Episodes for `raps data collect`: the primitive decisions of a source, their primitive-rate rows, and
the same decisions converted to raw actions (raw-rate rows).

Raw actions. The primitive executor does not drive the arm through the suite's raw action: it moves the
mocap body along a smooth path, one update per simulator step, while a raw action moves the mocap body
by at most `raw_translation` (m per axis) once per raw control period (40 simulator steps in Kitchen,
Meta-World's frame skip there) and sets the gripper. A primitive covers up to 0.5 m in 300 steps, far
faster than raw actions in [-1, 1] can follow, so the per-period mocap displacement of the primitive's
own run is no valid raw action. Instead each decision is re-executed in a second env under
control="raw" from the same start: every phase the primitive ran in the primitive env (the absolute
end-effector target, hand orientation and gripper command its arm received, recorded at
`start_phase`) becomes a mocap goal for this env's hand, and each raw period's action is the remaining
mocap displacement divided by the raw scale, clipped to [-1, 1] (a speed-limited straight line to the
goal), with the phase's gripper command as the gripper entry (both suites map it to the same finger
controls as the executor does) and, in Kitchen, the remaining hand rotation (rotation vector divided by
the raw rotation scale, clipped) as its rotation entries. A phase lasts at least as many periods as its
step budget spans, and at least until the goal is reached plus the settle share (40%) of that budget.
Absolute targets keep the raw run on the primitive run's waypoints where the two drift apart.
So the raw layout is the same decision sequence run at the raw control's speed: the raw episode is
longer than the primitive one and can end in another state (the check measures how often it completes
the same subtasks).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import mujoco
import numpy as np

#: The Kitchen subtasks, in the order of the `completed` info mask.
KITCHEN_SUBTASKS = (
    "slide-cabinet",
    "light-switch",
    "microwave",
    "hinge-cabinet",
    "top-left-burner",
    "bottom-left-burner",
    "kettle",
)
#: The env the mixed Kitchen episodes run in (all Kitchen tasks share the scene; rewards are ours).
KITCHEN_MIXED = "kitchen-mixed"
KITCHEN_MIXED_ENV = "kitchen-multitask-1"
#: Largest number of raw periods one phase may take to reach its goal.
MAX_REACH_PERIODS = 200
SETTLE_SHARE = 0.4
#: Decision cap of an episode in the primitive env (the scripts and plans end sooner).
PRIMITIVE_HORIZON = 60


@dataclass
class Episode:
    """One episode in both layouts."""

    seed: int
    options: dict
    prim_obs: list = field(default_factory=list)
    prim_actions: list = field(default_factory=list)
    prim_rewards: list = field(default_factory=list)
    prim_infos: list = field(default_factory=list)
    raw_obs: list = field(default_factory=list)
    raw_actions: list = field(default_factory=list)
    raw_rewards: list = field(default_factory=list)
    raw_infos: list = field(default_factory=list)
    #: Subtasks (of the episode's targets) completed by the primitive run / the raw run.
    prim_completed: list = field(default_factory=list)
    raw_completed: list = field(default_factory=list)


def env_task(task: str) -> str:
    return KITCHEN_MIXED_ENV if task == KITCHEN_MIXED else task


def subtask_names(task: str) -> tuple[str, ...]:
    """The names of the `completed` info mask: the seven Kitchen subtasks, or the task itself."""
    return KITCHEN_SUBTASKS if task.startswith("kitchen-") else (task,)


def default_targets(task: str) -> tuple[str, ...]:
    """The subtasks an episode of `task` aims at (kitchen-mixed draws its own per episode)."""
    if not task.startswith("kitchen-"):
        return (task,)
    from raps.suites.kitchen import MULTITASKS

    name = task.split("-", 1)[1]
    return tuple(MULTITASKS.get(name, (name,)))


def completed_mask(env, task: str) -> np.ndarray:
    """Which of `subtask_names(task)` are complete in the env's current state."""
    t = env.unwrapped.task
    if not task.startswith("kitchen-"):
        return np.array([t.success()], dtype=bool)
    from raps.suites.kitchen import SUBTASKS, SUCCESS_THRESHOLD, _scene

    scene = _scene()
    qpos = t.data.qpos
    out = []
    for name in KITCHEN_SUBTASKS:
        idx = np.asarray(scene.element_indices[SUBTASKS[name]])
        goal = np.asarray(scene.element_goals[SUBTASKS[name]])
        out.append(float(np.linalg.norm(qpos[idx] - goal)) < SUCCESS_THRESHOLD)
    return np.array(out, dtype=bool)


def make_env(task: str, control: str, task_seed: int, horizon: int, obs: str = "state"):
    """`obs`: "state", or "both" (a Dict of the 64x64 camera frame and the state)."""
    import raps

    return raps.make(env_task(task), control=control, obs=obs, image_size=64, seed=task_seed, horizon=horizon)


# ---- the raw re-execution ---------------------------------------------------------------------------
class RawRunner:
    """Runs primitive decisions as raw actions in an env built with control='raw' (see the module doc)."""

    def __init__(self, env, task: str, targets: tuple[str, ...], episode: Episode):
        self.env, self.u, self.task, self.targets, self.ep = env, env.unwrapped, task, targets, episode
        t = self.u.task
        self.arm, self.data = self.u.arm, t.data
        self.period = int(t.raw_low_level_steps)
        self.scale = float(t.raw_translation)
        self.rot_scale = t.raw_rotation
        self.size = int(np.prod(self.u.action_space.shape))
        self.grip = -1.0  # the start move leaves the gripper open
        self.done: set[str] = set()
        self.decision = 0

    def reset(self, seed: int, options: dict) -> None:
        obs, _ = self.env.reset(seed=seed, options=options)
        self.ep.raw_obs.append(obs)
        self.ep.raw_infos.append(self._info(False))

    def run(self, phases: list[tuple]) -> None:
        """Track the phases one primitive ran in the primitive env: (end-effector target, hand
        orientation target or None, gripper command, step budget) each, as its arm received them."""
        for goal, quat, grip, budget in phases:
            self.grip = float(grip)
            # The mocap goal as MocapArm.start_phase computes it, from this env's own hand.
            start = self.arm.hand_pos() + self.arm._offset
            mocap_goal = np.clip(start + (goal - self.arm.ee_pos()), self.arm.mocap_low, self.arm.mocap_high)
            least = math.ceil(budget / self.period)
            settle = math.ceil(SETTLE_SHARE * budget / self.period)
            n, reached_at = 0, None
            while True:
                a, reached = self._action(mocap_goal, quat)
                if reached and reached_at is None:
                    reached_at = n
                if n >= least and reached_at is not None and n >= reached_at + settle:
                    break
                if n >= least + MAX_REACH_PERIODS:
                    break
                self._step(a)
                n += 1
        self.decision += 1

    def _action(self, mocap_goal: np.ndarray, quat) -> tuple[np.ndarray, bool]:
        a = np.zeros(self.size)
        delta = mocap_goal - self.arm._mocap_pos
        a[:3] = np.clip(delta / self.scale, -1.0, 1.0)
        reached = bool(np.max(np.abs(delta)) < 1e-6)
        if self.size == 7 and quat is not None and self.rot_scale:
            rotvec = _rotation_vector(np.asarray(quat, float), self.arm.mocap_quat())
            a[3:6] = np.clip(rotvec / self.rot_scale, -1.0, 1.0)
            reached = reached and bool(np.max(np.abs(rotvec)) < 1e-4)
        a[-1] = self.grip
        return a, reached

    def _step(self, a: np.ndarray) -> None:
        obs, _, _, _, info = self.env.step(a.astype(np.float32))
        info_out = self._info(bool(info["sim_unstable"]))
        mask = info_out["completed"]
        if not self.task.startswith("kitchen-"):
            mask |= bool(info["success"])
        newly = {n for n, m in zip(subtask_names(self.task), mask) if m and n in self.targets} - self.done
        self.done |= newly
        self.ep.raw_obs.append(obs)
        self.ep.raw_actions.append(np.asarray(info["args"], dtype=np.float32))  # the clipped action applied
        self.ep.raw_rewards.append(float(len(newly)))
        self.ep.raw_infos.append(info_out)

    def _info(self, unstable: bool) -> dict:
        return {
            "completed": completed_mask(self.env, self.task),
            "decision": np.int64(self.decision),
            "sim_unstable": bool(unstable),
        }


def _rotation_vector(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Rotation vector (world frame) that turns quaternion `current` into `target` (w, x, y, z)."""
    rel = np.zeros(4)
    conj = current * np.array([1.0, -1.0, -1.0, -1.0])
    mujoco.mju_mulQuat(rel, target, conj)
    if rel[0] < 0:
        rel = -rel
    out = np.zeros(3)
    mujoco.mju_quat2Vel(out, rel, 1.0)
    return out


# ---- sources: generators of flat primitive actions -------------------------------------------------
Script = Callable[[object], Iterator[np.ndarray]]


def kitchen_chain(rng: np.random.Generator) -> tuple[tuple[str, ...], Script]:
    """A random order of 2-4 distinct Kitchen subtasks, with a release and a back-off between them."""
    from raps.scripted import kitchen

    k = int(rng.integers(2, 5))
    chain = tuple(str(s) for s in rng.choice(KITCHEN_SUBTASKS, size=k, replace=False))
    parts = []
    for i, name in enumerate(chain):
        if i:
            parts += [kitchen.let_go, kitchen.back_off]
        parts.append(kitchen.SOLUTIONS[f"kitchen-{name}"])
    return chain, kitchen._chain(*parts)


def noisy(u, action: np.ndarray, rng: np.random.Generator, noise: float) -> np.ndarray:
    """The action with Gaussian noise on its primitive's physical args (`noise` x the arg's range)."""
    if noise <= 0:
        return np.asarray(action, dtype=np.float64)
    name, args = u.decode_action(action)
    spec = u.primitives[u.codec.index(name)]
    low, high = np.asarray(spec.low, float), np.asarray(spec.high, float)
    args = np.asarray(args) + rng.normal(0.0, noise, len(args)) * (high - low) / 2
    return u.encode_action(name, *np.clip(args, low, high))


# ---- one episode -----------------------------------------------------------------------------------
def run_episode(
    task: str,
    targets: tuple[str, ...],
    actions: Callable[[object, np.ndarray], Iterator[np.ndarray]],
    *,
    seed: int,
    options: dict,
    task_seed: int,
    layouts: tuple[str, ...],
    noise_rng: np.random.Generator,
    arg_noise: float,
    horizon: int = PRIMITIVE_HORIZON,
    obs: str = "state",
) -> Episode:
    """Run one episode of decisions from `actions(env, obs)` (a generator of flat primitive actions that
    is resumed after each step) in the primitive env, and, where the raw layout is asked for, the same
    decisions as raw actions in a raw env from the same start."""
    ep = Episode(seed=seed, options=options)
    names = subtask_names(task)
    prim = make_env(task, "primitives", task_seed, horizon, obs)
    raw = make_env(task, "raw", task_seed, 10**7, obs) if "raw" in layouts else None
    try:
        obs, _ = prim.reset(seed=seed, options=_reset_options(options))
        u = prim.unwrapped
        runner = None
        if raw is not None:
            runner = RawRunner(raw, task, targets, ep)
            runner.reset(seed, _reset_options(options))
        ep.prim_obs.append(obs)
        ep.prim_infos.append(_prim_info(u, None, completed_mask(prim, task)))
        done: set[str] = set()
        phases: list[tuple] = []
        start_phase = u.arm.start_phase

        def recording_start_phase(target_pos, target_quat, gripper_cmd, steps):
            phases.append((np.array(target_pos, dtype=np.float64), target_quat, float(gripper_cmd), steps))
            start_phase(target_pos, target_quat, gripper_cmd, steps)

        u.arm.start_phase = recording_start_phase  # this env's arm only: the phases each primitive ran
        latest = [obs]  # the policy source reads the latest observation (its state) here
        for action in actions(prim, latest):
            phases.clear()
            action = noisy(u, action, noise_rng, arg_noise)
            obs, _, _, truncated, info = prim.step(action)
            mask = completed_mask(prim, task)
            if not task.startswith("kitchen-"):
                mask |= bool(info["success"])  # success at any probed step of the primitive
            newly = {n for n, m in zip(names, mask) if m and n in targets} - done
            done |= newly
            latest[0] = obs
            ep.prim_obs.append(obs)
            ep.prim_actions.append(np.asarray(action, dtype=np.float32))
            ep.prim_rewards.append(float(len(newly)))
            ep.prim_infos.append(_prim_info(u, info, mask))
            if runner is not None:
                runner.run(list(phases))
            if truncated:
                break
        ep.prim_completed = sorted(done)
        ep.raw_completed = sorted(runner.done) if runner is not None else []
    finally:
        prim.close()
        if raw is not None:
            raw.close()
    return ep


def _reset_options(options: dict) -> dict | None:
    offset = options.get("start_offset")
    return None if offset is None else {"start_offset": np.asarray(offset, dtype=np.float64)}


def _prim_info(u, info: dict | None, mask: np.ndarray) -> dict:
    """The primitive layout's fixed-shape info (the env's contract less its strings and lists)."""
    size = u._info_args_size
    if info is None:  # the reset row
        return {
            "primitive_index": np.int64(-1),
            "low_level_steps": np.int64(0),
            "success": False,
            "args": np.zeros(size),
            "num_args": np.int64(0),
            "pos_error": 0.0,
            "sim_unstable": False,
            "completed": mask,
        }
    return {
        "primitive_index": np.int64(info["primitive_index"]),
        "low_level_steps": np.int64(info["low_level_steps"]),
        "success": bool(info["success"]),
        "args": np.asarray(info["args"], dtype=np.float64),
        "num_args": np.int64(info["num_args"]),
        "pos_error": float(info["pos_error"]),
        "sim_unstable": bool(info["sim_unstable"]),
        "completed": mask,
    }
