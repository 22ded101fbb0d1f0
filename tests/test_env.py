import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import raps

TASK = "metaworld-drawer-close"


@pytest.mark.parametrize("control", ["primitives", "raw"])
@pytest.mark.parametrize("obs", ["state", "pixels", "both"])
def test_check_env(control, obs):
    env = raps.make(TASK, control=control, obs=obs)
    check_env(env, skip_render_check=True)


def test_spaces_and_info_contract():
    env = raps.make(TASK, obs="state")
    assert env.action_space == gym.spaces.Box(-1, 1, (25,), np.float32)
    assert raps.make(TASK, control="raw", obs="state").action_space.shape == (4,)
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert {"primitive", "primitive_index", "low_level_steps", "success"} <= set(info)
    assert info["primitive"] == env.unwrapped.primitives[info["primitive_index"]].name
    assert reward == float(info["success"]) and not terminated


def test_pixels_are_64x64_uint8_and_change_with_motion():
    env = raps.make(TASK, obs="pixels")
    o0, _ = env.reset(seed=0)
    assert o0.shape == (64, 64, 3) and o0.dtype == np.uint8
    o1, *_ = env.step(env.unwrapped.encode_action("lift", 0.2))
    assert np.abs(o1.astype(int) - o0.astype(int)).sum() > 1000


def rollout(env, actions):
    out = [env.reset(seed=3)[0]]
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        out.append((obs, r, te, tr, {k: v for k, v in info.items() if k != "args"}, info["args"]))
    return out


def _equal(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, tuple):
        return all(_equal(x, y) for x, y in zip(a, b))
    return np.array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("obs", ["state", "pixels"])
def test_determinism_bit_identical(obs):
    actions = np.random.default_rng(0).uniform(-1, 1, (5, 25)).astype(np.float32)
    a = rollout(raps.make(TASK, obs=obs, seed=3), actions)
    b = rollout(raps.make(TASK, obs=obs, seed=3), actions)
    assert all(_equal(x, y) for x, y in zip(a, b))
    # ... and a reset of the same env replays the episode exactly.
    env = raps.make(TASK, obs=obs, seed=3)
    first, second = rollout(env, actions), rollout(env, actions)
    assert all(_equal(x, y) for x, y in zip(first, second))


def test_seed_fixes_the_task():
    s0 = raps.make("metaworld-reach", obs="state", seed=0).unwrapped.task.goal_pos()
    s1 = raps.make("metaworld-reach", obs="state", seed=1).unwrapped.task.goal_pos()
    again = raps.make("metaworld-reach", obs="state", seed=0).unwrapped.task.goal_pos()
    assert np.array_equal(s0, again) and not np.allclose(s0, s1)


def test_reset_option_start_offset_moves_the_hand():
    env = raps.make(TASK, obs="state", seed=0)
    home = env.reset()[0][:3]
    moved = env.reset(options={"start_offset": [0.05, -0.04, 0.03]})[0][:3]
    assert np.allclose(moved - home, [0.05, -0.04, 0.03], atol=0.01)
    # The option holds for that reset only.
    assert np.allclose(env.reset()[0][:3], home, atol=1e-6)
    with pytest.raises(ValueError, match="start_offset must be 3 finite numbers"):
        env.reset(options={"start_offset": [0.1, np.nan, 0.0]})
    with pytest.raises(ValueError, match="unknown reset option.*start_offset"):
        env.reset(options={"offset": [0.0, 0.0, 0.0]})


@pytest.mark.parametrize("control,dim", [("primitives", 25), ("raw", 4)])
def test_bad_actions_raise(control, dim):
    env = raps.make(TASK, control=control, obs="state")
    for bad in (
        np.full(dim, np.nan),
        np.r_[np.zeros(dim - 1), np.inf],
        np.zeros(dim + 1),
        np.zeros((1, dim)),
    ):
        with pytest.raises(ValueError):
            env.step(bad)
    with pytest.raises(ValueError):
        env.step(["a"] * dim)


def test_out_of_range_values_clip():
    a, b = raps.make(TASK, obs="state"), raps.make(TASK, obs="state")
    action = a.unwrapped.encode_action("push", 0.3)
    big = action * 5.0
    oa, *_ = a.step(action)
    ob, *_ = b.step(big)
    assert np.array_equal(oa, ob)


def test_horizon_truncates_and_terminate_on_success():
    env = raps.make(TASK, obs="state", horizon=2)
    env.reset(seed=0)
    assert not env.step(env.action_space.sample())[3]
    assert env.step(env.action_space.sample())[3]
    assert raps.make(TASK, obs="state", control="raw").unwrapped.horizon == 500


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"task": "metaworld-drawer-shut"}, "unknown task.*metaworld-drawer-close"),
        ({"task": "gibberish"}, "task id must look like"),
        ({"task": "mujoco-ant"}, "unknown suite.*metaworld"),
        ({"control": "joint"}, "control='joint'.*primitives"),
        ({"obs": "rgb"}, "obs='rgb'.*pixels"),
        ({"image_size": 0}, "image_size"),
        ({"horizon": -1}, "horizon"),
        ({"primitive_set": ["grasp", "teleport"]}, "teleport.*known"),
        ({"dummy": "7dof"}, "dummy"),
        ({"stop_tolerance": -0.1}, "stop_tolerance"),
        ({"robot": "Panda"}, "robot= applies"),
        ({"camera": "top"}, "unknown option.*camera.*stop_tolerance"),
        ({"render_mode": "human"}, "render_mode='human'.*rgb_array"),
    ],
)
def test_bad_make_arguments(kwargs, match):
    kwargs = {"task": TASK, "obs": "state", **kwargs}
    with pytest.raises(ValueError, match=match):
        raps.make(kwargs.pop("task"), **kwargs)


def test_gymnasium_id_and_list_tasks():
    tasks = raps.list_tasks()
    assert len([t for t in tasks if t.startswith("metaworld-")]) == 50
    env = gym.make("raps/metaworld-drawer-close-v0", control="primitives", obs="state")
    env.reset(seed=0)
    assert env.action_space.shape == (25,)


def test_low_level_frames_recorded():
    env = raps.make(TASK, obs="state", render_mode="rgb_array_list", render_size=48, record_every=50)
    env.reset(seed=0)
    env.render()
    env.step(env.unwrapped.encode_action("push", 0.1))
    frames = env.render()
    assert len(frames) == 300 // 50 and frames[0].shape == (48, 48, 3)  # the 300th step's frame once
    assert not any(np.array_equal(a, b) for a, b in zip(frames, frames[1:]))
    env.step(env.unwrapped.encode_action("lift", 0.1))  # 300 steps too
    assert len(env.render()) == 300 // 50
    # A low-level control: one frame every record_every steps and the episode's last, never twice.
    raw = raps.make(
        TASK, control="raw", obs="state", render_mode="rgb_array_list", render_size=32, record_every=3
    )
    raw.reset(seed=0)
    assert len(raw.render()) == 1  # the reset's
    action = np.array([0.5, 0.0, 0.0, 0.0], np.float32)
    for _ in range(7):
        raw.step(action)
    assert len(raw.render()) == 2  # after steps 3 and 6
    every = raps.make(
        TASK, control="raw", obs="state", render_mode="rgb_array_list", render_size=32, record_every=1
    )
    every.reset(seed=0)
    for _ in range(5):
        every.step(action)
    moved = every.render()
    assert len(moved) == 1 + 5 and not any(np.array_equal(a, b) for a, b in zip(moved, moved[1:]))
    single = raps.make(TASK, obs="state", render_mode="rgb_array", render_size=32)
    assert single.render().shape == (32, 32, 3)


def test_raw_reports_simulator_steps():
    env = raps.make(TASK, control="raw", obs="state")
    _, _, _, _, info = env.step(np.zeros(4, np.float32))
    assert info["low_level_steps"] == 5 and info["primitive"] == "raw"


def test_geometry_detail_simplifies_a_render_copy_only():
    import mujoco

    from raps.render import CameraSpec, FastRenderer, GeometryDetail

    # A fine sphere point cloud: MuJoCo meshes it as its convex hull (thousands of faces).
    rng = np.random.default_rng(0)
    points = rng.normal(size=(2000, 3))
    points = 0.2 * points / np.linalg.norm(points, axis=1, keepdims=True)
    xml = (
        '<mujoco><asset><mesh name="ball" vertex="' + " ".join(f"{v:.6f}" for v in points.ravel()) + '"/>'
        '</asset><worldbody><light pos="0 0 2"/><geom type="mesh" mesh="ball" rgba="0.8 0.3 0.3 1"/>'
        "</worldbody></mujoco>"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    faces = int(model.mesh_facenum[0])
    camera = CameraSpec(distance=1.0)
    coarse = FastRenderer(model, 64, 64, camera, detail=GeometryDetail(mesh_cell=0.05))
    full = FastRenderer(model, 64, 64, camera)
    assert faces > 3000 and model.mesh_facenum[0] == faces  # the given model is untouched
    assert coarse.model.mesh_facenum[0] < faces / 4
    kept = coarse.model.mesh_face[: coarse.model.mesh_facenum[0]].ravel()
    radius = np.linalg.norm(coarse.model.mesh_vert[kept], axis=1)
    assert np.all(np.abs(radius - 0.2) < 0.01)  # merged vertices stay near the surface
    a, b = coarse.render(data).astype(float), full.render(data).astype(float)
    assert b.std() > 10 and np.abs(a - b).mean() < 3.0


def test_dense_reward_is_metaworlds_shaped_reward():
    from raps.scripted import solutions

    rewards, sparse = [], []
    for mode, out in (("dense", rewards), ("sparse", sparse)):
        env = raps.make("metaworld-sweep-into", obs="state", reward=mode, seed=1)
        for action in solutions()["metaworld-sweep-into"](env.unwrapped):
            _, reward, _, _, info = env.step(action)
            out.append((reward, info["success"]))
    # Same actions, same states: only the reward differs. Meta-World pays 10 on success, less before.
    assert [s for _, s in rewards] == [s for _, s in sparse] == [False, True, True]
    assert 0.0 < rewards[0][0] < 10.0 and rewards[1][0] == rewards[2][0] == 10.0
    assert [r for r, _ in sparse] == [0.0, 1.0, 1.0]

    # Raw control: the reward Meta-World's own step returns, state by state.
    env = raps.make("metaworld-sweep-into", control="raw", obs="state", reward="dense", seed=1)
    mw = env.unwrapped.task.env
    for _ in range(3):
        action = env.action_space.sample()
        _, reward, _, _, _ = env.step(action)
        obs = mw._get_obs()  # the state `step` ended in (its previous-frame half is not read here)
        assert reward == pytest.approx(mw.evaluate_state(obs, action)[0], rel=1e-6)


@pytest.mark.parametrize("control", ["primitives", "raw"])
def test_progress_reward_is_success_plus_the_change_of_the_potential(control):
    from raps.scripted import solutions

    env = raps.make("metaworld-sweep-into", control=control, obs="state", reward="progress", seed=2)
    task = env.unwrapped.task
    env.reset()
    # The potential is minus (hand-object + object-goal distance), in units of that sum at the reset.
    assert task.potential() == pytest.approx(-1.0)
    if control == "primitives":
        actions = solutions()["metaworld-sweep-into"](env.unwrapped)  # reads the state as it goes
    else:
        actions = [np.array([-0.5, 0.0, -1.0, -1.0])] * 3 + [np.array([0.0, 1.0, 0.0, -1.0])] * 3

    def distances():  # hand (tool centre) to puck plus puck to goal, read from the simulator directly
        mw = task.env
        puck = mw.data.body("obj").xpos.copy()
        return np.linalg.norm(mw.tcp_center - puck) + np.linalg.norm(puck - mw._target_pos)

    at_reset = distances()
    before = -1.0
    for action in actions:
        _, reward, _, _, info = env.step(action)
        after = -distances() / at_reset
        assert reward == pytest.approx(float(info["success"]) + after - before, abs=1e-6)
        before = after
    if control == "primitives":
        assert info["success"] and task.potential() > -0.4  # puck in the hole, the hand near it


def test_progress_potential_counts_the_hand_and_the_object():
    env = raps.make("metaworld-sweep-into", obs="state", reward="progress", seed=2)
    task = env.unwrapped.task
    env.reset()
    toward = task.object_pos() - env.unwrapped.arm.ee_pos()
    _, reward, _, _, _ = env.step(env.unwrapped.encode_action("move_delta_ee_pose", *(0.5 * toward)))
    assert reward > 0.05  # the hand moved halfway to the puck: positive shaping, no success yet
    env.reset()
    _, reward, _, _, _ = env.step(env.unwrapped.encode_action("lift", 0.2))
    assert reward < -0.05  # away from the puck


def test_reward_option_errors():
    with pytest.raises(ValueError, match="reward='shaped' is not allowed.*sparse.*dense.*progress"):
        raps.make(TASK, obs="state", reward="shaped")
    pytest.importorskip("gymnasium_robotics")
    with pytest.raises(ValueError, match="reward='dense' is not offered.*'sparse'"):
        raps.make("kitchen-microwave", obs="state", reward="dense")
    with pytest.raises(ValueError, match="reward='progress' is not offered.*'sparse'"):
        raps.make("kitchen-microwave", obs="state", reward="progress")
    # Distance shaping only where success is an object-goal distance.
    with pytest.raises(ValueError, match="reward='progress' is not offered.*'dense'"):
        raps.make("metaworld-drawer-close", obs="state", reward="progress")


@pytest.mark.parametrize(
    ("option", "message"),
    [
        ({"primitive_set": "grasp"}, r"primitive_set must be a list of primitive names.*got 'grasp'"),
        ({"dummy": "9dof"}, r"dummy='9dof' is not allowed"),
        ({"obs": "rgb"}, r"obs='rgb' is not allowed"),
        ({"seed": -1}, r"seed must be a non-negative int, got -1"),
        ({"reward": "dense", "control": "raw"}, None),  # allowed: builds
        ({"record_every": 0}, r"record_every must be a positive integer"),
        ({"horizon": True}, r"horizon must be a positive integer or None"),
        ({"render_mode": "human"}, r"render_mode='human' is not allowed"),
    ],
)
def test_make_refuses_bad_options_before_building_anything(option, message, monkeypatch):
    import raps as package

    built = []
    real = package.make_task
    monkeypatch.setattr(package, "make_task", lambda *a, **k: built.append(a) or real(*a, **k))
    if message is None:
        package.make(TASK, **{"obs": "state", **option}).close()
        assert built
        return
    with pytest.raises(ValueError, match=message):
        package.make(TASK, **{"obs": "state", **option})
    assert not built  # refused from the arguments alone: no simulation was built
