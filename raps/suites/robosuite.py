"""robosuite 1.5: Lift and Door on any single-arm robosuite robot, OSC position control + gripper.

Task ids are `robosuite-lift` and `robosuite-door`; `robot=` picks the arm (default Panda). The
environments are robosuite's own (`robosuite.make`), composed, never patched, with the paper's settings:
OSC_POSITION control (3-DOF, no orientation) + the robot's default gripper, goals in the world frame,
Lift's controller at 40 Hz (robosuite's default is 20), Door's largest delta per OSC iteration 0.1 m
(default 0.05), robosuite's initial-state randomization on (object placement and the robot's joint
noise), `hard_reset=False` so that the MuJoCo model stays the same object across resets.

Controller (`controller=`): "lean" (default) computes robosuite's OSC_POSITION torques itself from
MuJoCo's functions (`raps.arms.lean_osc`: the same torques as robosuite's controller to 1e-9, several
times robosuite's `env.step` speed) on robosuite's model, grippers and success checks; "robosuite"
runs robosuite's own controller objects. VICES's variable impedance always runs on robosuite's.

Seeding: robosuite draws every reset from one generator (`env.rng`), which its placement sampler and
robots hold by reference. `seed()` re-seeds that generator in place, so `reset(seed=s)` gives the same
initial state every time, and two envs built with the same seed are the same MDP step for step.

Observations: pixels come from our `FastRenderer` on robosuite's MjModel/MjData, rendered only when an
observation is due (robosuite's camera observations would render at every control step); the state is
robot-agnostic (end effector, gripper opening, task objects), so a policy sees the same layout on
every arm.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import mujoco
import numpy as np
from gymnasium import spaces

from raps.arms.base import clip_to_workspace
from raps.arms.lean_osc import LeanOscArm
from raps.arms.osc import OscArm
from raps.arms.osc_impedance import VariableImpedanceOscArm
from raps.primitives import SHARED_PRIMITIVES
from raps.render import CameraSpec
from raps.suites.base import SuiteDefaults, Task

if importlib.util.find_spec("robosuite") is None:  # the suite registry turns this into an install hint
    raise ImportError("robosuite is not installed", name="robosuite")

#: The nine shared primitives, then this suite's own (Table 5).
PRIMITIVES = (*SHARED_PRIMITIVES, "top_z_grasp")
#: The single-arm robots (robosuite 1.5 ships no xArm6), the default first; all get the same
#: primitives, with no per-robot code.
ROBOTS = ("Panda", "XArm7", "Sawyer", "UR5e", "IIWA", "Jaco", "Kinova3")
#: Who computes the arm's OSC torques (`controller=`): "lean" (`raps.arms.lean_osc`: robosuite's
#: OSC_POSITION law on MuJoCo's functions, robosuite's model, grippers and success checks) or
#: "robosuite" (robosuite's own controller objects, as its `env.step` runs them). The default first.
CONTROLLERS = ("lean", "robosuite")
#: Lift: robosuite's own `agentview` camera (the one its image observations use by default). Door: a free
#: camera beside the door (agentview looks at the door edge-on, mostly at the robot's base).
LIFT_CAMERA = CameraSpec(name="agentview")
DOOR_CAMERA = CameraSpec(lookat=(-0.2, -0.2, 1.0), distance=1.4, azimuth=200.0, elevation=-25.0)


def _steps(move: int, top_z_grasp: int) -> dict[str, int]:
    """Low-level steps (OSC iterations) per primitive: robosuite grasp 150, release 300 (REFERENCE)."""
    moves = ("lift", "drop", "push", "pull", "shift_right", "shift_left", "move_delta_ee_pose")
    return {"grasp": 150, "release": 300, **dict.fromkeys(moves, move), "top_z_grasp": top_z_grasp}


@dataclass(frozen=True)
class TaskSpec:
    """What one robosuite task needs from us: robosuite's env name and settings, our workspace box."""

    env_name: str
    control_freq: int
    max_delta: float  # OSC output_max: largest move per OSC iteration (m)
    workspace: tuple[tuple[float, float, float], tuple[float, float, float]]
    low_level_steps: dict[str, int]
    move_range: float
    camera: CameraSpec
    env_kwargs: dict = field(default_factory=dict)


TASKS: dict[str, TaskSpec] = {
    # Workspace: the original (0, -0.2, 0.6)-(0.3, 0.2, 1.0) with x from -0.25 instead of 0: robosuite
    # 1.5 places the cube at x in [-0.03, 0.03] and the arms' hands start at x -0.08 .. -0.22, which a
    # box from x = 0 would cut off.
    "lift": TaskSpec(
        "Lift", 40, 0.05, ((-0.25, -0.2, 0.6), (0.3, 0.2, 1.0)), _steps(100, 250), 0.3, LIFT_CAMERA
    ),
    "door": TaskSpec(
        "Door", 20, 0.1, ((-0.3, -0.4, 0.8), (0.0, 0.2, 1.3)), _steps(40, 190), 0.3, DOOR_CAMERA
    ),
    # Beyond the paper: Lift's settings; cubes are placed in x, y in [-0.08, 0.08].
    "stack": TaskSpec(
        "Stack", 40, 0.05, ((-0.25, -0.25, 0.6), (0.3, 0.25, 1.0)), _steps(100, 250), 0.3, LIFT_CAMERA
    ),
    # Beyond the paper: Lift's settings; the box spans both bins (bin 1 at y -0.25, bin 2 at y 0.28),
    # and a move reaches 0.4 m, so that two moves carry the can from anywhere in bin 1 to bin 2.
    "pick-place-can": TaskSpec(
        "PickPlaceCan",
        40,
        0.05,
        ((-0.25, -0.5, 0.8), (0.35, 0.55, 1.15)),
        _steps(100, 250),
        0.4,
        CameraSpec(lookat=(0.1, 0.0, 0.85), distance=1.5, azimuth=180.0, elevation=-45.0),
    ),
}


def task_names() -> list[str]:
    return list(TASKS)


#: robosuite's own `logging` logger (`robosuite.utils.log_utils.ROBOSUITE_DEFAULT_LOGGER`).
ROBOSUITE_LOGGER = "robosuite_logs"


class _ErrorsOnly(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.ERROR


@contextlib.contextmanager
def quiet_robosuite() -> Iterator[None]:
    """robosuite's logger passes only errors while robosuite is imported and its envs are built here.
    Its INFO and WARNING lines there (no private macro file, robosuite_models or the mink IK not
    installed, the controller file read at every build) concern none of the single-arm OSC tasks, and
    would fill the demo's, `raps train`'s and every sweep trial's output. A filter on the logger, not its
    level: robosuite sets the level (to its macros' INFO) itself when it is first imported, which the
    filter outlives; the logger is as robosuite left it once the block ends."""
    logger, errors_only = logging.getLogger(ROBOSUITE_LOGGER), _ErrorsOnly()
    logger.addFilter(errors_only)
    try:
        yield
    finally:
        logger.removeFilter(errors_only)


def controller_config(robot: str, max_delta: float, impedance: dict | None = None) -> dict:
    """robosuite's BASIC composite controller for `robot` with its arm part replaced by OSC_POSITION
    (world-frame deltas, `max_delta` metres per iteration); the robot's default gripper controller stays.
    `impedance`: further OSC settings (control="vices": impedance_mode "variable" and its gain limits)."""
    with quiet_robosuite():
        from robosuite import load_composite_controller_config
        from robosuite.controllers import load_part_controller_config

        config = load_composite_controller_config(controller="BASIC", robot=robot)
        arm = load_part_controller_config(default_controller="OSC_POSITION")
    arm.update(
        input_ref_frame="world",
        output_max=[max_delta] * 3,
        output_min=[-max_delta] * 3,
        gripper=config["body_parts"]["right"].get("gripper", {"type": "GRIP"}),
        **(impedance or {}),
    )
    # Only the arm: the BASIC template also configures torso, head, base and legs, which single-arm
    # robots lack (robosuite warns once per part otherwise).
    config["body_parts"] = {"right": arm}
    return config


def make_robosuite_env(name: str, robot: str, seed: int, impedance: dict | None = None):
    """robosuite's own environment for task `name` on `robot`, as `RobosuiteTask` uses it."""
    with quiet_robosuite():
        import robosuite

        spec = TASKS[name]
        return robosuite.make(
            spec.env_name,
            robots=robot,
            controller_configs=controller_config(robot, spec.max_delta, impedance),
            has_renderer=False,
            has_offscreen_renderer=False,
            use_camera_obs=False,
            control_freq=spec.control_freq,
            hard_reset=False,
            ignore_done=True,
            horizon=10**9,
            reward_shaping=False,
            seed=seed,
            **spec.env_kwargs,
        )


def _lift_state(env) -> np.ndarray:
    """Cube position (3), quaternion (w, x, y, z) (4)."""
    d = env.sim.data._data
    return np.concatenate([d.xpos[env.cube_body_id], d.xquat[env.cube_body_id]])


def _door_state(env) -> np.ndarray:
    """Door body position (3), handle position (3), hinge angle (1), handle angle (1)."""
    d = env.sim.data._data
    handle_q = d.qpos[env.handle_qpos_addr] if env.use_latch else 0.0
    return np.concatenate(
        [
            d.xpos[env.object_body_ids["door"]],
            d.site_xpos[env.door_handle_site_id],
            [d.qpos[env.hinge_qpos_addr], handle_q],
        ]
    )


def _stack_state(env) -> np.ndarray:
    """Cube A (the one to stack) position (3), quaternion (4); cube B position (3), quaternion (4)."""
    d = env.sim.data._data
    a, b = env.cubeA_body_id, env.cubeB_body_id
    return np.concatenate([d.xpos[a], d.xquat[a], d.xpos[b], d.xquat[b]])


def _pick_place_state(env) -> np.ndarray:
    """The object's position (3), quaternion (4), and the centre of its target quarter of bin 2 (3)."""
    d = env.sim.data._data
    body = env.obj_body_id[env.objects[env.object_id].name]
    return np.concatenate([d.xpos[body], d.xquat[body], env.target_bin_placements[env.object_id]])


#: Task -> (object-state function, its size, index of the key point (the object the hand works on)).
_OBJECT_STATE: dict[str, tuple[Callable, int, int]] = {
    "lift": (_lift_state, 7, 0),
    "door": (_door_state, 8, 3),
    "stack": (_stack_state, 14, 0),
    "pick-place-can": (_pick_place_state, 10, 0),
}


class RobosuiteTask(Task):
    """One robosuite task on one robot. Success is robosuite's own `_check_success` (Lift: cube more
    than 4 cm above the table; Door: hinge opened more than 0.3 rad)."""

    suite = "robosuite"
    rewards = ("sparse", "dense")
    robots = ROBOTS
    controllers = CONTROLLERS
    turns_hand = False  # OSC position control holds the hand's orientation

    @classmethod
    def defaults_for(cls, name: str) -> SuiteDefaults:
        spec = TASKS[name]
        return SuiteDefaults(
            primitive_set=PRIMITIVES,
            low_level_steps=spec.low_level_steps,
            move_range=spec.move_range,
            horizon=5,
            raw_horizon=500,
            camera=spec.camera,
        )

    def __init__(self, name: str, seed: int = 0, robot: str = ROBOTS[0], controller: str | None = None):
        if name not in TASKS:
            raise ValueError(f"unknown robosuite task {name!r}; known: {task_names()}")
        if robot not in ROBOTS:
            raise ValueError(f"unknown robot {robot!r} for robosuite tasks; allowed robots: {list(ROBOTS)}")
        self._controller_named = controller is not None  # named by the caller, not the default
        controller = CONTROLLERS[0] if controller is None else controller
        if controller not in CONTROLLERS:
            allowed = list(CONTROLLERS)
            raise ValueError(
                f"unknown controller {controller!r} for robosuite tasks; allowed controllers: {allowed}"
            )
        self.name, self.robot, self.spec = name, robot, TASKS[name]
        self.controller = controller
        self.defaults = self.defaults_for(name)
        self._seed = seed
        self._build(LeanOscArm if controller == "lean" else OscArm)
        self._object_state, n_obj, self._key = _OBJECT_STATE[name]
        self.raw_action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.state_space = spaces.Box(-np.inf, np.inf, (7 + n_obj,), np.float32)
        self.raw_low_level_steps = 1
        self.raw_translation = float(self.arm.max_delta[0])
        self.seed(seed)

    def _build(self, arm_class: type[OscArm], impedance: dict | None = None) -> None:
        """robosuite's env and the arm over it (`impedance`: see `controller_config`)."""
        self.env = make_robosuite_env(self.name, self.robot, self._seed, impedance)
        sim = self.env.sim
        self.model, self.data = sim.model._model, sim.data._data
        substeps = int(self.env.control_timestep / self.env.model_timestep)
        self.arm = arm_class(sim, self.env.robots[0], *self.spec.workspace, substeps=substeps)
        self.arm.calibrate_gripper()

    def vices_driver(self) -> VariableImpedanceOscArm:
        """Rebuilds robosuite's env with its OSC in variable-impedance mode, VICES's gain ranges as its
        limits (robosuite's own controller runs VICES's law: the lean OSC covers fixed impedance only,
        so a `controller="lean"` named by the caller is refused); the new arm is the driver."""
        from raps.arms.lean_osc import NotCovered
        from raps.controls.vices import DAMPING_RATIO, STIFFNESS

        if self._controller_named and self.controller == "lean":
            raise NotCovered(
                "the lean OSC does not cover VICES's variable impedance (impedance_mode='variable'); "
                "control='vices' runs on robosuite's controller: use controller='robosuite' or leave it unset"
            )

        shaping = self.env.reward_shaping  # set by use_reward, before the control is chosen
        self.env.close()
        limits = {"kp_limits": [STIFFNESS.low, STIFFNESS.high]}
        limits["damping_ratio_limits"] = [DAMPING_RATIO.low, DAMPING_RATIO.high]
        self._build(VariableImpedanceOscArm, {"impedance_mode": "variable", **limits})
        self.controller = "robosuite"
        self.env.reward_shaping = shaping
        self.seed(self._seed)
        return self.arm

    def seed(self, seed: int) -> None:
        """Re-seed robosuite's reset generator in place (its sampler and robot hold it by reference)."""
        self.env.rng.bit_generator.state = np.random.default_rng(seed).bit_generator.state

    def rng_state(self):
        return self.env.rng.bit_generator.state

    def set_rng_state(self, state) -> None:
        if state is not None:
            self.env.rng.bit_generator.state = state

    def reset(self) -> None:
        self.env.reset()
        self.arm.reset()

    def state(self) -> np.ndarray:
        """End effector position (3), gripper opening 0..1 (1), end effector minus the task's key point
        (cube / handle) (3), then the task's object state (see `_lift_state`, `_door_state`)."""
        mujoco.mj_forward(self.model, self.data)
        ee = self.arm.ee_pos()
        obj = self._object_state(self.env)
        key = obj[self._key : self._key + 3]
        return np.concatenate([ee, [self.arm.gripper()], ee - key, obj]).astype(np.float32)

    def success(self) -> bool:
        return bool(self.env._check_success())

    def use_reward(self, reward: str) -> None:
        # robosuite's own switch between its sparse and staged (shaped) reward; read by `env.reward`.
        self.env.reward_shaping = reward == "dense"

    def shaped_reward(self) -> float:
        """robosuite's shaped reward with `reward_shaping=True` (0..1; 1 on success)."""
        return float(self.env.reward(None))

    def raw_step(self, action: np.ndarray) -> bool:
        """One OSC iteration: (dx, dy, dz) in [-1, 1] of the task's largest delta, gripper in [-1, 1].
        The goal is clipped to the workspace, as the primitives' targets are."""
        arm = self.arm
        ee = arm.ee_pos()
        goal = clip_to_workspace(arm, ee + np.asarray(action[:3], dtype=np.float64) * arm.max_delta)
        arm.gripper_cmd = float(action[3])
        arm.control(np.r_[(goal - ee) / arm.max_delta, arm.gripper_cmd])
        return self.success()

    # Privileged state for scripted solutions and tests (not part of the observation contract).
    def object_pos(self) -> np.ndarray:
        """The object the hand works on (Lift: the cube; Door: the handle site; Stack: cube A), world
        frame, m."""
        return self._object_state(self.env)[self._key : self._key + 3].copy()

    def target_pos(self) -> np.ndarray:
        """Where the object goes (Stack: the centre of cube B; PickPlaceCan: the centre of the can's
        quarter of bin 2 at the bin's floor), world frame, m."""
        offsets = {"stack": 7, "pick-place-can": 7}
        if self.name not in offsets:
            raise ValueError(f"robosuite-{self.name} has no placement target")
        return self._object_state(self.env)[offsets[self.name] : offsets[self.name] + 3].copy()

    def latch_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """Door only: the lever's (latch body's) position and rotation matrix, world frame. In that
        frame the lever points along +x, the door is at +y and the lever turns down about +y."""
        body = self.env.object_body_ids["latch"]
        return self.data.xpos[body].copy(), self.data.xmat[body].reshape(3, 3).copy()

    def close(self) -> None:
        self.env.close()
