"""The lean OSC (`raps.arms.lean_osc`) against robosuite's own OSC_POSITION controller on every arm:
the same torques at the same state, the same end-effector paths for the same goals, raw control equal to
robosuite's env.step; the suite option and what the lean controller does not cover."""

import mujoco
import numpy as np
import pytest

pytest.importorskip("robosuite")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import raps  # noqa: E402
from raps.arms.lean_osc import LeanOscArm, NotCovered  # noqa: E402
from raps.scripted import run_solution  # noqa: E402
from raps.suites.robosuite import ROBOTS, RobosuiteTask, make_robosuite_env  # noqa: E402

#: Largest RMS distance (m) between the two controllers' end-effector paths over a primitive. Measured:
#: 0 to 1e-5 mm on the 7-DOF arms, up to ~0.06 mm on UR5e and Kinova3 (rounding in the null-space
#: term), so 2 mm leaves the margin the issue asks for and still catches any change of the law.
PATH_RMS_TOL = 2e-3

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _get_state(m, d) -> np.ndarray:
    state = np.empty(mujoco.mj_stateSize(m, _STATE))
    mujoco.mj_getState(m, d, state, _STATE)
    return state


def _torques_equal(task) -> None:
    """robosuite's controller and the lean one, each run for one simulator step from the same saved
    state with the same action, write the same actuator values (arm torques and gripper)."""
    m, d, rb = task.model, task.data, task.env.robots[0]
    arm = task.arm
    lean = LeanOscArm(task.env.sim, rb, arm.workspace_low, arm.workspace_high, arm.substeps)
    gripper = rb.gripper["right"]
    rng = np.random.default_rng(0)
    for _ in range(4):
        action = rng.uniform(-1, 1, 4)
        arm.control(action)  # somewhere else, moving
        state, ramp = _get_state(m, d), np.copy(getattr(gripper, "current_action", 0.0))
        mujoco.mj_step1(m, d)
        rb.control(action, policy_step=True)
        expected = d.ctrl.copy()
        mujoco.mj_setState(m, d, state, _STATE)
        gripper.current_action = ramp.copy()
        lean._sync()
        mujoco.mj_step1(m, d)
        lean._set_goal(action)
        lean._apply_torques()
        np.testing.assert_allclose(d.ctrl, expected, rtol=1e-9, atol=1e-9)
        # The numpy fallback (no numba, singular systems) computes the same torques.
        kernel = lean._tau.copy()
        lean._torques_numpy()
        np.testing.assert_allclose(lean._tau, kernel, rtol=1e-9, atol=1e-9)
        mujoco.mj_setState(m, d, state, _STATE)
        gripper.current_action = ramp


def _paths(task, goals) -> list[np.ndarray]:
    """End-effector path (one point per OSC iteration) of each phase (target offset, gripper, steps)
    from the task's seeded reset."""
    task.seed(2)
    task.reset()
    arm = task.arm
    start = arm.ee_pos()
    paths = []
    for offset, grip, steps in goals:
        arm.start_phase(start + offset, None, grip, steps)
        path = []
        for _ in range(steps):
            arm.step(1)
            path.append(arm.ee_pos())
        paths.append(np.array(path))
    return paths


# CI checks a 7-DOF and a 6-DOF arm; `make test-slow` the other five (~1 CPU minute).
CI_ARMS = ("Panda", "UR5e")


@pytest.mark.parametrize(
    "robot", [r if r in CI_ARMS else pytest.param(r, marks=pytest.mark.slow) for r in ROBOTS]
)
def test_same_torques_and_paths_as_robosuites_controller(robot):
    theirs = RobosuiteTask("lift", seed=2, robot=robot, controller="robosuite")
    ours = RobosuiteTask("lift", seed=2, robot=robot, controller="lean")
    # Three phases as primitives give them: a move with the gripper open, a drop while closing, a move up.
    goals = [([0.08, -0.06, 0.0], -1.0, 25), ([0.0, 0.0, -0.08], 1.0, 20), ([-0.05, 0.05, 0.1], 1.0, 20)]
    ours_paths, their_paths = _paths(ours, goals), _paths(theirs, goals)
    for a, b in zip(ours_paths, their_paths):
        rms = np.sqrt((np.linalg.norm(a - b, axis=1) ** 2).mean())
        assert rms < PATH_RMS_TOL, f"{robot}: RMS {rms * 1e3:.3f} mm"
    assert np.linalg.norm(ours_paths[0][-1] - ours_paths[0][0]) > 0.05  # it did move
    _torques_equal(theirs)
    ours.close()
    theirs.close()


@pytest.mark.parametrize("robot", ["Panda", "XArm7", "UR5e"])
def test_raw_control_equals_robosuites_env_step(robot):
    """One OSC iteration of the lean arm with robosuite's normalized action, against robosuite's own
    env.step with its controller and the same action, from the same seeded reset."""
    lean = RobosuiteTask("door", seed=4, robot=robot, controller="lean")
    lean.reset()
    rs_env = make_robosuite_env("door", robot, seed=4)
    rs_env.rng.bit_generator.state = np.random.default_rng(4).bit_generator.state
    rs_env.reset()
    np.testing.assert_allclose(lean.data.qpos, rs_env.sim.data.qpos, atol=1e-12)  # the same initial state
    site = rs_env.robots[0].eef_site_id["right"]
    rng = np.random.default_rng(3)
    dist = []
    for _ in range(15):
        action = rng.uniform(-1, 1, 4)
        lean.arm.control(action)
        rs_env.step(action)
        dist.append(np.linalg.norm(lean.arm.ee_pos() - rs_env.sim.data.site_xpos[site]))
    assert np.sqrt(np.mean(np.square(dist))) < PATH_RMS_TOL
    assert lean.success() == bool(rs_env._check_success())
    lean.close()
    rs_env.close()


def test_controller_option_is_checked_and_passed():
    with pytest.raises(
        ValueError, match=r"unknown controller 'fast'.*allowed controllers: \['lean', 'robosuite'\]"
    ):
        raps.make("robosuite-lift", obs="state", controller="fast")
    with pytest.raises(ValueError, match="controller= applies to robosuite tasks only"):
        raps.make("metaworld-drawer-close", obs="state", controller="lean")
    default = raps.make("robosuite-lift", obs="state")
    assert isinstance(default.unwrapped.arm, LeanOscArm)  # the default, after the fidelity above
    theirs = raps.make("robosuite-lift", obs="state", controller="robosuite")
    assert type(theirs.unwrapped.arm).__name__ == "OscArm"
    assert theirs.spec.kwargs["controller"] == "robosuite"


def test_what_it_does_not_cover_is_named():
    """Variable impedance (VICES's setting) is robosuite's controller's: the lean one names it; the
    VICES control still builds (on robosuite's controller) with the default."""
    env = make_robosuite_env("lift", "Panda", seed=0, impedance={"impedance_mode": "variable"})
    with pytest.raises(NotCovered, match=r"impedance_mode='variable'.*controller='robosuite'"):
        LeanOscArm(env.sim, env.robots[0], (-1, -1, 0), (1, 1, 2), substeps=12)
    env.close()
    vices = raps.make("robosuite-lift", obs="state", control="vices")
    assert type(vices.unwrapped.arm).__name__ == "VariableImpedanceOscArm"
    assert vices.unwrapped.task.controller == "robosuite"
    with pytest.raises(NotCovered, match="does not cover VICES's variable impedance"):
        raps.make("robosuite-lift", obs="state", control="vices", controller="lean")


@pytest.mark.parametrize("control", ["primitives", "raw"])
def test_check_env_and_determinism_with_the_lean_controller(control):
    env = raps.make("robosuite-door", obs="state", control=control, controller="lean")
    check_env(env, skip_render_check=True)
    actions = np.random.default_rng(0).uniform(-1, 1, (3, env.action_space.shape[0])).astype(np.float32)

    def run():
        out = [env.reset(seed=5)[0]]
        out += [env.step(a)[0] for a in actions]
        return np.array(out)

    np.testing.assert_array_equal(run(), run())


#: Arms whose scripted Lift succeeds on every seed with robosuite's controller (docs/benchmarks.md: all
#: but Jaco, which succeeds on 3 of 20).
LIFT_ARMS = tuple(r for r in ROBOTS if r != "Jaco")


@pytest.mark.parametrize("robot", LIFT_ARMS)
def test_scripted_lift_through_the_lean_controller(robot):
    env = raps.make("robosuite-lift", obs="state", robot=robot, controller="lean")
    env.reset(seed=0)
    assert run_solution(env, "robosuite-lift")[0], robot


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize(
    "task", ["robosuite-lift", "robosuite-door", "robosuite-stack", "robosuite-pick-place-can"]
)
def test_scripted_outcomes_agree_with_robosuites_controller(task, robot):
    """Per seed, the scripted solution succeeds through the lean controller exactly when it does
    through robosuite's (3 seeds per arm and task)."""
    envs = {c: raps.make(task, obs="state", robot=robot, controller=c) for c in ("lean", "robosuite")}
    for seed in range(3):
        outcomes = {}
        for c, env in envs.items():
            env.reset(seed=seed)
            outcomes[c] = run_solution(env, task)[0]
        assert outcomes["lean"] == outcomes["robosuite"], f"{robot} {task} seed {seed}: {outcomes}"


def test_raps_train_takes_the_controller(tmp_path):
    """TrainConfig.controller reaches the env (raps train --controller); other suites refuse it."""
    from raps.agents.common import make_env
    from raps.agents.config import TrainConfig
    from raps.train import config_from_json, derive, validate

    cfg = TrainConfig(
        task="robosuite-lift", algo="sac", obs="state", controller="robosuite", run_dir=str(tmp_path / "r")
    )
    validate(cfg)
    env = make_env(cfg, derive(cfg), seed=0)
    assert env.unwrapped.task.controller == "robosuite"
    env.close()
    default = make_env(TrainConfig(task="robosuite-lift", algo="sac", obs="state"), derive(cfg), seed=0)
    assert default.unwrapped.task.controller == "lean"
    default.close()
    with pytest.raises(ValueError, match="controller= applies to robosuite tasks only"):
        validate(TrainConfig(task="metaworld-reach", controller="lean", run_dir=str(tmp_path / "m")))
    with pytest.raises(ValueError, match="unknown controller 'osc'"):
        validate(TrainConfig(task="robosuite-lift", controller="osc", run_dir=str(tmp_path / "o")))
    # A robosuite run saved before the field existed ran on robosuite's controller, and resumes so.
    assert config_from_json({"config": {"task": "robosuite-lift", "algo": "sac"}}).controller == "robosuite"
    assert config_from_json({"config": {"task": "metaworld-reach", "algo": "sac"}}).controller is None
    assert config_from_json({"config": {"task": "robosuite-lift", "controller": "lean"}}).controller == "lean"
