"""Franka Kitchen (gymnasium-robotics' D4RL/adept scene) with end-effector control through a mocap weld.

The shipped model drives the arm with joint position servos and has no mocap body. At load time we
compile our own copy of the scene with `mujoco.MjSpec` (installed files are never edited): a mocap body
welded to the hand (`panda0_link7`, weld data set explicitly: anchor 0, identity relative pose, the
mocap placed at the hand's initial pose), gravity compensation on the arm links, and the seven arm
servos' gains set to zero so they do not fight the weld; the two finger servos stay and form the gripper.

Tasks: `kitchen-<subtask>` for the seven subtasks (single task: sparse reward, horizon 5) and
`kitchen-multitask-1/2` (+1 per newly completed subtask, max 4, horizon 15). Success of a subtask: the
L2 distance between its object joint state and its goal is < 0.3 (the paper's rule); the joint indices
and goal values are gymnasium-robotics' `OBS_ELEMENT_INDICES` / `OBS_ELEMENT_GOALS`, read from the
installed package. The initial state is the scene's own (`KitchenEnv`'s init_qpos), without the
observation and object noise that gymnasium-robotics adds, so resets are deterministic.

`control="joint_velocity"` is the scene's native 9-D actuation as FrankaKitchen-v1 has it: 7 arm joint
velocities + 2 finger velocities in [-1, 1], scaled by gymnasium-robotics' `act_mid`/`act_rng` (2 rad/s,
m/s per unit), clipped to its velocity bounds, integrated over one action (`dt`, 40 sim steps) into a
joint position target, clipped to its position bounds and sent to the scene's own position servos. The
scaling numbers are read from the installed `FrankaRobot`. In this mode the weld is deactivated and the
arm servos and gravity get their native values back, so the robot behaves as in the native env; unlike
FrankaKitchen-v1 the target integrates from the true joint positions, not a noisy observation of them.
"""

from __future__ import annotations

import contextlib
import copy
import importlib.util
import io
import os
import sys
from functools import cache
from typing import NamedTuple

import mujoco
import numpy as np
from gymnasium import spaces

from raps.arms.impedance import TorqueArmConfig, TorqueImpedance
from raps.arms.mocap import MocapArm, MocapArmConfig
from raps.arms.rotations import normalize, quat_mul, rpy_quat
from raps.primitives import SHARED_PRIMITIVES
from raps.render import CameraSpec, GeometryDetail
from raps.suites.base import MOCAP_LOW_LEVEL_STEPS, LowLevelControl, SuiteDefaults, Task

if (
    importlib.util.find_spec("gymnasium_robotics") is None
):  # the suite registry turns this into an install hint
    raise ImportError("gymnasium_robotics is not installed", name="gymnasium_robotics")

#: The nine shared primitives, then this suite's own (Table 5).
PRIMITIVES = (*SHARED_PRIMITIVES, "x_twist", "y_twist", "angled_forward_grasp")
#: Low-level steps (one mocap update + one 2 ms `mj_step` each): the original code's Kitchen numbers.
LOW_LEVEL_STEPS = {**MOCAP_LOW_LEVEL_STEPS, "grasp": 200}
#: The paper's Kitchen camera.
CAMERA = CameraSpec(lookat=(-0.2, 0.5, 2.0), distance=2.2, azimuth=70.0, elevation=-35.0)
#: The original workspace clip for the hand target (world frame, m).
WORKSPACE = ((-0.9, 0.0, 1.5), (0.7, 1.5, 3.25))

SUBTASKS = {
    "slide-cabinet": "slide cabinet",
    "microwave": "microwave",
    "kettle": "kettle",
    "hinge-cabinet": "hinge cabinet",
    "top-left-burner": "top burner",
    "bottom-left-burner": "bottom burner",
    "light-switch": "light switch",
}
MULTITASKS = {
    "multitask-1": ("microwave", "kettle", "light-switch", "top-left-burner"),
    "multitask-2": ("hinge-cabinet", "slide-cabinet", "bottom-left-burner", "light-switch"),
}
SUCCESS_THRESHOLD = 0.3
#: Name of the equality that welds the hand to the mocap body.
WELD = "raps_weld"
#: Raw control: per step, at most this hand translation (m) and rotation (rad); 40 sim steps per action.
RAW_POS_SCALE, RAW_ROT_SCALE, RAW_FRAME_SKIP = 0.02, 0.05, 40


def defaults(horizon: int) -> SuiteDefaults:
    return SuiteDefaults(
        primitive_set=PRIMITIVES,
        low_level_steps=LOW_LEVEL_STEPS,
        move_range=0.5,
        horizon=horizon,
        raw_horizon=280,
        camera=CAMERA,
        # The Franka's visual meshes (134k triangles) cost 2/3 of a 64x64 frame; 1 cm clustering is
        # below the ~2 cm a pixel covers (mean absolute frame difference ~0.8 of 255, tested < 1.5).
        geometry_detail=GeometryDetail(),
    )


def task_names() -> list[str]:
    return [*SUBTASKS, *MULTITASKS]


class JointVelocityScaling(NamedTuple):
    """gymnasium-robotics' `FrankaRobot` numbers for its 9-D joint-velocity action."""

    mid: np.ndarray  # action -> velocity: mid + action * rng
    rng: np.ndarray
    velocity_bounds: np.ndarray  # (9, 2)
    position_bounds: np.ndarray  # (9, 2)
    dt: float  # seconds one action lasts (timestep * frame_skip)
    frame_skip: int


class Scene(NamedTuple):
    path: str
    init_qpos: np.ndarray
    element_indices: dict
    element_goals: dict
    joint_velocity: JointVelocityScaling


def _import_gymnasium_robotics():
    """Import gymnasium_robotics without the notice that its `__init__` prints to stderr at every import
    (farama_notifications' message on the Adroit hand tasks' rewards, tasks raps never builds). It is a
    print, not a warning, so the import's stderr is captured and passed on without exactly that text:
    anything else the import writes there (warnings included) still shows."""
    if "gymnasium_robotics" in sys.modules:
        return sys.modules["gymnasium_robotics"]
    captured = io.StringIO()
    try:
        with contextlib.redirect_stderr(captured):
            import gymnasium_robotics
    finally:
        sys.stderr.write(_without_adroit_notice(captured.getvalue()))
    return gymnasium_robotics


def _without_adroit_notice(text: str) -> str:
    try:
        from farama_notifications import notifications
    except ImportError:
        return text
    for notice in notifications.get("gymnasium_robotics", {}).values():
        if "Adroit" in notice:
            text = text.replace(f"{notice}\n", "")
    return text


@cache
def _scene() -> Scene:
    gymnasium_robotics = _import_gymnasium_robotics()
    from gymnasium_robotics.envs.franka_kitchen import kitchen_env

    path = os.path.join(
        os.path.dirname(gymnasium_robotics.__file__),
        "envs/assets/kitchen_franka/kitchen_assets/kitchen_env_model.xml",
    )
    native = kitchen_env.KitchenEnv()
    robot = native.robot_env
    scaling = JointVelocityScaling(
        mid=np.array(robot.act_mid, dtype=np.float64),
        rng=np.array(robot.act_rng, dtype=np.float64),
        velocity_bounds=np.array(robot.robot_vel_bound[:9], dtype=np.float64),
        position_bounds=np.array(robot.robot_pos_bound[:9], dtype=np.float64),
        dt=float(robot.dt),
        frame_skip=int(robot.frame_skip),
    )
    init = np.array(robot.init_qpos, dtype=np.float64)
    native.close()
    return Scene(path, init, kitchen_env.OBS_ELEMENT_INDICES, kitchen_env.OBS_ELEMENT_GOALS, scaling)


@cache
def _native_model() -> mujoco.MjModel:
    """The scene as shipped (no weld, native servo gains, no gravity compensation); read-only here."""
    return mujoco.MjModel.from_xml_path(_scene().path)


def restore_native_actuation(model: mujoco.MjModel) -> None:
    """Undo `build_model`'s arm changes in place: native servo gains and gravity, weld inactive."""
    native = _native_model()
    model.actuator_gainprm[:] = native.actuator_gainprm
    model.actuator_biasprm[:] = native.actuator_biasprm
    # The mocap body is appended to the world's children, so the scene's bodies keep their ids.
    model.body_gravcomp[: native.nbody] = native.body_gravcomp
    model.eq_active0[model.equality(WELD).id] = 0


def build_model() -> tuple[mujoco.MjModel, np.ndarray]:
    """The kitchen scene with the mocap weld (see the module docstring) and the initial qpos: a private
    copy of the compiled model, so a task may change its own (e.g. `restore_native_actuation`)."""
    model, init = _compiled_model()
    return copy.deepcopy(model), init.copy()


@cache
def _compiled_model() -> tuple[mujoco.MjModel, np.ndarray]:
    # Compiling the scene takes ~0.8 s; every task of a process shares this one, read-only.
    path, init = _scene().path, _scene().init_qpos
    spec = mujoco.MjSpec.from_file(path)
    probe = spec.compile()
    data = mujoco.MjData(probe)
    data.qpos[:] = init
    mujoco.mj_forward(probe, data)
    hand = probe.body("panda0_link7").id
    for actuator in spec.actuators[:7]:  # the arm servos; the finger servos stay
        actuator.gainprm[0] = 0.0
        actuator.biasprm[1] = 0.0
        actuator.biasprm[2] = 0.0
    for body in spec.bodies:
        if body.name.startswith("panda0_"):
            body.gravcomp = 1.0
    spec.worldbody.add_body(name="raps_mocap", mocap=True, pos=data.xpos[hand], quat=data.xquat[hand])
    weld = spec.add_equality(
        name=WELD,
        type=mujoco.mjtEq.mjEQ_WELD,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        name1="raps_mocap",
        name2="panda0_link7",
    )
    # torquescale 5 (as Meta-World's weld): with 1 the hand lags its orientation target by ~10 degrees.
    weld.data[:] = np.array([0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 5.0])
    return spec.compile(), init


FRANKA = MocapArmConfig(
    mocap_body="raps_mocap",
    hand_body="panda0_link7",
    ee_sites=("end_effector",),
    gripper_actuators=("r_gripper_finger_joint", "l_gripper_finger_joint"),
    gripper_open_ctrl=(0.04, 0.04),
    gripper_closed_ctrl=(0.0, 0.0),
    finger_bodies=("panda0_leftfinger", "panda0_rightfinger"),
    finger_open_distance=0.08,
    mocap_low=WORKSPACE[0],
    mocap_high=WORKSPACE[1],
    bounds_frame="ee",
)


#: control="vices": the Franka's seven arm joints by torque, within the scene's own actuator force
#: ranges (N m); the weld goes off, the zeroed arm servos stay idle, gravity compensation stays on.
FRANKA_TORQUE = TorqueArmConfig(
    joints=tuple(f"robot:panda0_joint{i}" for i in range(1, 8)),
    torque_limits=(87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0),
    weld=WELD,
)


class KitchenTask(Task):
    controls = ("primitives", "raw", "joint_velocity", "vices", "dmp", "spirl", "parrot")
    suite = "kitchen"
    raw_translation, raw_rotation = RAW_POS_SCALE, RAW_ROT_SCALE

    @classmethod
    def subtasks_for(cls, name: str) -> tuple[str, ...]:
        return MULTITASKS.get(name, ())

    @classmethod
    def defaults_for(cls, name: str) -> SuiteDefaults:
        return defaults(15 if name in MULTITASKS else 5)

    def __init__(self, name: str, seed: int = 0):
        if name not in task_names():
            raise ValueError(f"unknown Kitchen task {name!r}; known: {task_names()}")
        self.name = name
        self.subtasks = self.subtasks_for(name)
        self._targets = self.subtasks or (name,)
        self.defaults = self.defaults_for(name)
        self.model, self._init_qpos = build_model()
        self.data = mujoco.MjData(self.model)
        self.arm = MocapArm(self.model, self.data, FRANKA)
        scene = _scene()
        indices, goals, self._jv = scene.element_indices, scene.element_goals, scene.joint_velocity
        self._goal = {
            t: (np.asarray(indices[SUBTASKS[t]]), np.asarray(goals[SUBTASKS[t]])) for t in self._targets
        }
        self.raw_action_space = spaces.Box(-1.0, 1.0, (7,), np.float32)
        self.state_space = spaces.Box(-np.inf, np.inf, (3 + self.model.nq + 9,), np.float32)
        self.raw_low_level_steps = RAW_FRAME_SKIP
        self._hand = self.model.body("panda0_link7").id
        self._native_actuation = False

    def use_low_level_control(self, control: str, probe=None) -> LowLevelControl:
        if control != "joint_velocity":
            return super().use_low_level_control(control, probe)
        restore_native_actuation(self.model)
        self._native_actuation = True
        self.data.eq_active[self.model.equality(WELD).id] = 0
        return LowLevelControl(
            spaces.Box(-1.0, 1.0, (9,), np.float32),
            self.joint_velocity_step,
            self._jv.frame_skip,
            self.defaults.raw_horizon,
        )

    def vices_driver(self) -> TorqueImpedance:
        return TorqueImpedance(self.arm, FRANKA_TORQUE)

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)  # also copies eq_active0 (weld on or off) into data
        self.data.qpos[:] = self._init_qpos
        mujoco.mj_forward(self.model, self.data)
        self.data.mocap_pos[0] = self.data.xpos[self._hand]
        self.data.mocap_quat[0] = self.data.xquat[self._hand]
        if self._native_actuation:
            # The native env leaves ctrl for its first step to set; holding the initial pose is the same.
            self.data.ctrl[:9] = self._init_qpos[:9]
            return
        self.arm.set_gripper(-1.0)
        self.arm.reset()

    def state(self) -> np.ndarray:
        """End-effector position, all joint positions (robot 9 + objects), robot joint velocities."""
        mujoco.mj_forward(self.model, self.data)
        return np.concatenate([self.arm.ee_pos(), self.data.qpos, self.data.qvel[:9]]).astype(np.float32)

    def distance(self, target: str) -> float:
        idx, goal = self._goal[target]
        return float(np.linalg.norm(self.data.qpos[idx] - goal))

    def completed(self) -> frozenset[str]:
        return frozenset(t for t in self._targets if self.distance(t) < SUCCESS_THRESHOLD)

    def success(self) -> bool:
        return len(self.completed()) == len(self._targets)

    def raw_step(self, action: np.ndarray) -> bool:
        """7-D end-effector delta (dx, dy, dz, droll, dpitch, dyaw in the world frame) + gripper."""
        d = self.data
        d.mocap_pos[0] = np.clip(
            d.mocap_pos[0] + RAW_POS_SCALE * action[:3], self.arm.mocap_low, self.arm.mocap_high
        )
        d.mocap_quat[0] = normalize(quat_mul(rpy_quat(*(RAW_ROT_SCALE * action[3:6])), d.mocap_quat[0]))
        self.arm.set_gripper(float(action[6]))
        done = set()
        for _ in range(RAW_FRAME_SKIP):
            mujoco.mj_step(self.model, d)
        done |= self.completed()
        return len(done) == len(self._targets)

    def joint_velocity_step(self, action: np.ndarray) -> bool:
        """9-D joint velocity (7 arm joints, 2 fingers) in [-1, 1]; see the module docstring."""
        jv, d = self._jv, self.data
        velocity = np.clip(jv.mid + action * jv.rng, jv.velocity_bounds[:, 0], jv.velocity_bounds[:, 1])
        target = d.qpos[:9] + velocity * jv.dt
        d.ctrl[:9] = np.clip(target, jv.position_bounds[:, 0], jv.position_bounds[:, 1])
        mujoco.mj_step(self.model, d, nstep=jv.frame_skip)
        return self.success()
