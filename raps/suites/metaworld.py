"""Meta-World v3: all 50 tasks, single-task mode, Sawyer driven through its mocap weld.

Task ids are `metaworld-<name>` (Meta-World's name without `-v3`). Single-task mode: the task
parameters (object and goal positions, Meta-World's `rand_vec`) are drawn once, from the env's seed,
out of the task's own random-reset space, and then stay fixed for every reset, as in the paper. Two
envs with the same seed are the same MDP; a different seed gives a different fixed goal.

We compose Meta-World, never patch it: the env object is used as Meta-World ships it. Our layer adds
what it lacks: deterministic resets (the simulation data is cleared before Meta-World's own reset),
the mocap-arm adapter for primitives, and a success probe that reuses Meta-World's `evaluate_state`.
"""

from __future__ import annotations

import pickle
from functools import cache

import mujoco
import numpy as np
from gymnasium import spaces

from raps.arms.impedance import TorqueArmConfig, TorqueImpedance
from raps.arms.mocap import MocapArm, MocapArmConfig
from raps.primitives import SHARED_PRIMITIVES
from raps.render import CameraSpec
from raps.suites.base import MOCAP_LOW_LEVEL_STEPS, GoalCondition, SuiteDefaults, Task

#: The nine shared primitives, then this suite's own (Table 5).
PRIMITIVES = (*SHARED_PRIMITIVES, "top_grasp")

#: Low-level steps (one mocap update + one 2.5 ms `mj_step` each): the original code's Metaworld numbers.
LOW_LEVEL_STEPS = dict(MOCAP_LOW_LEVEL_STEPS)

#: A view from the front-right corner, above the table, that keeps the whole arm, the objects and the
#: goal region in frame at 64x64 (Meta-World's named corner cameras render upside down in v3 and crop
#: the arm).
CAMERA = CameraSpec(lookat=(0.0, 0.65, 0.12), distance=1.35, azimuth=140.0, elevation=-30.0)

DEFAULTS = SuiteDefaults(
    primitive_set=PRIMITIVES,
    low_level_steps=LOW_LEVEL_STEPS,
    move_range=0.3,
    horizon=5,
    raw_horizon=500,
    camera=CAMERA,
)


@cache
def _env_classes() -> dict[str, type]:
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS

    return {name.removesuffix("-v3"): cls for name, cls in ALL_V3_ENVIRONMENTS.items()}


#: Meta-World v3's 50 tasks (MT50), as data so that listing them (`raps.list_tasks`, registering the
#: Gymnasium ids at `import raps`) does not import Meta-World's 50 env modules (~0.4 s); a test keeps it
#: equal to Meta-World's own `ALL_V3_ENVIRONMENTS`.
TASK_NAMES = (
    "assembly", "basketball", "bin-picking", "box-close", "button-press", "button-press-topdown",
    "button-press-topdown-wall", "button-press-wall", "coffee-button", "coffee-pull", "coffee-push",
    "dial-turn", "disassemble", "door-close", "door-lock", "door-open", "door-unlock", "drawer-close",
    "drawer-open", "faucet-close", "faucet-open", "hammer", "hand-insert", "handle-press",
    "handle-press-side", "handle-pull", "handle-pull-side", "lever-pull", "peg-insert-side",
    "peg-unplug-side", "pick-out-of-hole", "pick-place", "pick-place-wall", "plate-slide",
    "plate-slide-back", "plate-slide-back-side", "plate-slide-side", "push", "push-back", "push-wall",
    "reach", "reach-wall", "shelf-place", "soccer", "stick-pull", "stick-push", "sweep", "sweep-into",
    "window-close", "window-open",
)  # fmt: skip


def task_names() -> list[str]:
    return list(TASK_NAMES)


def sawyer_arm_config(env) -> MocapArmConfig:
    """The mocap-arm adapter data for Meta-World's Sawyer (finger pads measure the opening like
    Meta-World's own observation does; its two finger actuators take (+c, -c))."""
    return MocapArmConfig(
        mocap_body="mocap",
        hand_body="hand",
        ee_sites=("rightEndEffector", "leftEndEffector"),
        gripper_actuators=(0, 1),
        gripper_open_ctrl=(-1.0, 1.0),
        gripper_closed_ctrl=(1.0, -1.0),
        finger_bodies=("rightpad", "leftpad"),
        finger_open_distance=0.1,
        mocap_low=tuple(env.mocap_low),
        mocap_high=tuple(env.mocap_high),
    )


#: control="vices": the Sawyer's seven arm joints by torque, at the real Sawyer's torque limits (N m, as
#: robosuite's Sawyer motors), in place of Meta-World's mocap weld.
SAWYER_TORQUE = TorqueArmConfig(
    joints=tuple(f"right_j{i}" for i in range(7)), torque_limits=(80.0, 80.0, 40.0, 40.0, 9.0, 9.0, 9.0)
)


#: Tasks whose Meta-World success is "object within r of the goal" (read from each task's
#: `evaluate_state`): compared coordinates and r. The object is state[4:7], the goal state[36:39].
#: These tasks also offer reward="progress" (its distances mean something only where success does).
_GOAL_SUCCESS = {
    "sweep-into": ((0, 1), 0.05),  # the target takes the object's own height: an xy distance
    "hand-insert": ((0, 1, 2), 0.05),
}


class MetaworldTask(Task):
    suite = "metaworld"
    defaults = DEFAULTS
    rewards = ("sparse", "dense", "progress")

    @classmethod
    def rewards_for(cls, name: str) -> tuple[str, ...]:
        return cls.rewards if name in _GOAL_SUCCESS else ("sparse", "dense")

    def __init__(self, name: str, seed: int = 0):
        classes = _env_classes()
        if name not in classes:
            raise ValueError(f"unknown Meta-World task {name!r}; known: {sorted(classes)}")
        self.name = name
        self.rewards = self.rewards_for(name)
        cls = classes[name]
        self.env = cls()
        self.env.set_task(_single_task(self.env, cls, f"{name}-v3", seed))
        self.model, self.data = self.env.model, self.env.data
        self.arm = MocapArm(self.model, self.data, sawyer_arm_config(self.env))
        self.raw_action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.state_space = spaces.Box(-np.inf, np.inf, (39,), np.float32)
        self.raw_low_level_steps = int(self.env.frame_skip)
        self.raw_translation = float(self.env.action_scale)  # 1 cm per raw step at |a| = 1
        self._state: np.ndarray | None = None
        self._probe_action = np.zeros(4)
        self._step_reward: float | None = None  # Meta-World's own reward of the last raw step
        self._potential_scale = 1.0  # reward="progress": the distance sum at the latest reset

    def reset(self) -> None:
        # Meta-World's reset leaves solver warm-starts, mocap pose and actuator state from the previous
        # episode in MjData; clearing it first makes every reset of a task bit-identical.
        mujoco.mj_resetData(self.model, self.data)
        obs, _ = self.env.reset()
        self._step_reward = None
        self.env.max_path_length = 10**9  # the episode length is ours (RapsEnv), not Meta-World's
        self._state = obs.astype(np.float32)
        self.arm.reset()
        self._potential_scale = max(self._distances(), 1e-3)

    def start_moved(self) -> None:
        # As Meta-World's reset does: the previous-frame half of the observation equals the current one.
        mujoco.mj_forward(self.model, self.data)
        obs = self.env._get_obs()
        self.env._prev_obs = obs[:18].copy()
        obs[18:36] = self.env._prev_obs
        self._state = obs.astype(np.float32)

    def state(self) -> np.ndarray:
        """Meta-World's 39-D observation: hand, gripper, objects now and at the previous decision, goal."""
        if self._state is None:
            mujoco.mj_forward(self.model, self.data)
            self._state = self.env._get_obs().astype(np.float32)
        state, self._state = self._state, None
        return state

    def _evaluate(self) -> tuple[float, dict]:
        # `_get_obs` advances Meta-World's one-frame stack; a probe must not, so the stack is restored.
        prev = self.env._prev_obs
        obs = self.env._get_obs()
        self.env._prev_obs = prev
        self._probe_action[3] = self.arm.gripper_cmd
        reward, info = self.env.evaluate_state(obs, self._probe_action)
        return float(reward), info

    def success(self) -> bool:
        return bool(self._evaluate()[1]["success"])

    def shaped_reward(self) -> float:
        """Meta-World's shaped reward (0..10): after a raw step the one its `step` returned, after a
        primitive the one of the state the primitive ended in."""
        if self._step_reward is not None:
            reward, self._step_reward = self._step_reward, None
            return reward
        return self._evaluate()[0]

    def _distances(self) -> float:
        """Hand (tool centre) to object plus object to goal, m: what reward="progress" shapes on."""
        obj = self.object_pos()
        return float(np.linalg.norm(self.env.tcp_center - obj) + np.linalg.norm(obj - self.goal_pos()))

    def potential(self) -> float:
        # Positions of the state the step ended in (after `mj_step` they are one integration behind).
        mujoco.mj_forward(self.model, self.data)
        return -self._distances() / self._potential_scale

    @staticmethod
    def goal_tasks() -> list[str]:
        """Tasks with a goal condition (HER) and the progress reward."""
        return sorted(_GOAL_SUCCESS)

    @classmethod
    def goal_condition_for(cls, name: str) -> GoalCondition | None:
        if name not in _GOAL_SUCCESS:
            return None
        axes, radius = _GOAL_SUCCESS[name]
        return GoalCondition(slice(4, 7), slice(36, 39), axes, radius)

    def goal_condition(self) -> GoalCondition | None:
        return self.goal_condition_for(self.name)

    def vices_driver(self) -> TorqueImpedance:
        return TorqueImpedance(self.arm, SAWYER_TORQUE)

    def raw_step(self, action: np.ndarray) -> bool:
        obs, reward, _, _, info = self.env.step(action)
        self._state = np.asarray(obs, dtype=np.float32)
        self._step_reward = float(reward)
        return bool(info["success"])

    # Privileged state for scripted solutions and tests (not part of the observation contract).
    def object_pos(self) -> np.ndarray:
        return np.array(self.env._get_pos_objects()[:3])

    def goal_pos(self) -> np.ndarray:
        return np.array(self.env._target_pos)

    def close(self) -> None:
        self.env.close()


def _single_task(env, cls, env_name: str, seed: int):
    """A Meta-World `Task` whose parameters come from the env's own seeded generator.

    Meta-World's resets reject some draws (e.g. soccer keeps ball and goal apart) and redraw; running
    one reset with `seeded_rand_vec` lets Meta-World apply its own rules while drawing from a generator
    we seeded, and the accepted vector is then frozen through the public `set_task`.
    """
    from metaworld.types import Task as MWTask

    env._freeze_rand_vec = False
    env.seeded_rand_vec = True
    env._set_task_called = True
    env.seed(seed)
    env.reset()
    rand_vec = np.array(env._last_rand_vec)
    data = {"env_cls": cls, "rand_vec": rand_vec, "partially_observable": False}
    return MWTask(env_name=env_name, data=pickle.dumps(data))
