"""Gymnasium vector envs over raps envs: every info key has one type and shape per env and control mode
(DESIGN.md section 2), so `SyncVectorEnv`, `AsyncVectorEnv` and `gymnasium.make_vec` stack infos."""

import multiprocessing
from contextlib import contextmanager
from functools import partial

import gymnasium as gym
import numpy as np
import pytest

import raps

STEP_KEYS = {
    "primitive",
    "primitive_index",
    "low_level_steps",
    "success",
    "args",
    "num_args",
    "pos_error",
    "sim_unstable",
}
#: Length of info["args"]: the most args of any primitive (Meta-World top_grasp, Kitchen
#: angled_forward_grasp: 4; robosuite move_delta_ee_pose: 3), or the low-level action's size.
ARGS_SIZE = {
    ("metaworld-drawer-close", "primitives"): 4,
    ("metaworld-drawer-close", "raw"): 4,
    ("kitchen-microwave", "primitives"): 4,
    ("kitchen-microwave", "raw"): 7,
    ("kitchen-microwave", "joint_velocity"): 9,
    ("kitchen-multitask-1", "primitives"): 4,
    ("robosuite-lift", "primitives"): 3,
    ("robosuite-lift", "raw"): 4,
}
MULTITASK_1 = {"microwave", "kettle", "light-switch", "top-left-burner"}


def signature(info: dict) -> dict:
    """Each info value's type, and dtype and shape for arrays."""
    return {
        k: (type(v), v.dtype, v.shape) if isinstance(v, np.ndarray) else (type(v),) for k, v in info.items()
    }


def midpoint_action(env, spec) -> np.ndarray:
    return env.unwrapped.encode_action(spec.name, *(0.5 * (spec.low + spec.high)))


@pytest.mark.parametrize(
    "task,other_controls",
    [("metaworld-drawer-close", ["raw"]), ("kitchen-microwave", ["raw", "joint_velocity"])],
)
def test_every_primitive_and_control_reports_the_same_info_types(task, other_controls):
    env = raps.make(task, obs="state", horizon=50)
    u = env.unwrapped
    signatures = []
    for spec in u.primitives:
        *_, info = env.step(midpoint_action(env, spec))
        assert set(info) == STEP_KEYS and info["primitive"] == spec.name
        assert np.allclose(info["args"][: info["num_args"]], 0.5 * (spec.low + spec.high))
        assert info["num_args"] == spec.num_args and not info["args"][spec.num_args :].any()
        signatures.append(signature(info))
    assert all(s == signatures[0] for s in signatures), "info types differ between primitives"
    expected = {
        "primitive": (str,),
        "primitive_index": (int,),
        "low_level_steps": (int,),
        "success": (bool,),
        "args": (np.ndarray, np.dtype(np.float64), (ARGS_SIZE[task, "primitives"],)),
        "num_args": (int,),
        "pos_error": (float,),
        "sim_unstable": (bool,),
    }
    assert signatures[0] == expected
    for control in other_controls:
        low = raps.make(task, obs="state", control=control)
        action = low.action_space.sample()
        *_, info = low.step(action)
        size = ARGS_SIZE[task, control]
        assert signature(info) == {**expected, "args": (np.ndarray, np.dtype(np.float64), (size,))}
        assert info["primitive"] == control and info["num_args"] == size
        assert np.array_equal(info["args"], np.clip(action, low.action_space.low, low.action_space.high))


def test_multitask_info_adds_the_completed_task_list():
    env = raps.make("kitchen-multitask-1", obs="state")
    *_, info = env.step(env.action_space.sample())
    assert set(info) == STEP_KEYS | {"completed_tasks"} and isinstance(info["completed_tasks"], list)


def build_vector_env(mode: str, task: str, num_envs: int, **kwargs) -> gym.vector.VectorEnv:
    kwargs = {"obs": "state", **kwargs}
    if mode in ("SyncVectorEnv", "AsyncVectorEnv"):
        fns = [partial(raps.make, task, seed=i, **kwargs) for i in range(num_envs)]
        return getattr(gym.vector, mode)(fns)
    vectorization_mode = mode.removeprefix("make_vec-")
    return gym.make_vec(f"raps/{task}-v0", num_envs=num_envs, vectorization_mode=vectorization_mode, **kwargs)


@contextmanager
def closing(envs: gym.vector.VectorEnv):
    """Close `envs`; after a failure, terminate async workers: Gymnasium's `AsyncVectorEnv.close` would
    otherwise wait forever for the step whose info stacking raised."""
    try:
        yield envs
    except BaseException:
        envs.close(**({"terminate": True} if isinstance(envs, gym.vector.AsyncVectorEnv) else {}))
        raise
    envs.close()


def check_stacked_info(info: dict, num_envs: int, args_size: int, multitask: bool) -> None:
    keys = STEP_KEYS | ({"completed_tasks"} if multitask else set())
    assert keys | {f"_{k}" for k in keys} == set(info)
    assert all(info[f"_{k}"].all() for k in keys)
    assert info["args"].shape == (num_envs, args_size) and info["args"].dtype == np.float64
    for key, dtype in [
        ("primitive_index", np.int64),
        ("low_level_steps", np.int64),
        ("num_args", np.int64),
        ("success", np.bool_),
        ("sim_unstable", np.bool_),
        ("pos_error", np.float64),
    ]:
        assert info[key].shape == (num_envs,) and info[key].dtype == dtype, key
    assert all(isinstance(p, str) for p in info["primitive"])
    for i in range(num_envs):
        assert not info["args"][i, info["num_args"][i] :].any()  # zero padding past the primitive's args
    if multitask:
        assert all(isinstance(c, list) and set(c) <= MULTITASK_1 for c in info["completed_tasks"])


def run_episode(envs: gym.vector.VectorEnv, args_size: int, multitask: bool = False) -> None:
    """Random actions for a whole episode, then the autoreset step that starts the next one; the infos
    are checked once the episode has run (stacking them is what used to fail)."""
    n = envs.num_envs
    envs.action_space.seed(0)
    envs.reset(seed=0)
    horizon = envs.get_attr("horizon")[0]
    steps = []
    for _ in range(horizon):
        actions = envs.action_space.sample()
        steps.append((actions, *envs.step(actions)))
    obs, _, _, truncated, info = envs.step(envs.action_space.sample())
    assert obs.shape[0] == n and not truncated.any() and "args" not in info  # reset infos are empty
    for t, (actions, _, reward, terminated, truncated, info) in enumerate(steps):
        check_stacked_info(info, n, args_size, multitask)
        assert reward.shape == (n,) and not terminated.any()
        assert truncated.all() == (t == horizon - 1)
        if isinstance(envs, gym.vector.SyncVectorEnv):  # the stacked args are each env's own
            for i, env in enumerate(envs.envs):
                u = env.unwrapped
                if u.codec is None:  # low-level control: the clipped action applied
                    name, args = u.control, np.clip(actions[i], u.action_space.low, u.action_space.high)
                else:
                    name, args = u.decode_action(actions[i])
                assert info["primitive"][i] == name
                assert np.array_equal(info["args"][i, : info["num_args"][i]], args)


MODES = ["SyncVectorEnv", "AsyncVectorEnv", "make_vec-sync", "make_vec-async"]


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("task", ["metaworld-drawer-close", "kitchen-microwave", "kitchen-multitask-1"])
def test_vector_env_runs_primitive_episodes(task, mode):
    num_envs = 3 if mode == "SyncVectorEnv" else 2
    with closing(build_vector_env(mode, task, num_envs)) as envs:
        run_episode(envs, ARGS_SIZE[task, "primitives"], multitask="multitask" in task)


@pytest.mark.parametrize("mode", MODES)
def test_vector_env_runs_robosuite_primitive_episodes(mode):
    with closing(build_vector_env(mode, "robosuite-lift", 2)) as envs:
        run_episode(envs, ARGS_SIZE["robosuite-lift", "primitives"])


@pytest.mark.parametrize(
    "task,control,mode,horizon",
    [
        ("metaworld-drawer-close", "raw", "make_vec-sync", None),
        ("metaworld-drawer-close", "raw", "AsyncVectorEnv", None),
        ("kitchen-microwave", "raw", "SyncVectorEnv", 40),
        ("kitchen-microwave", "joint_velocity", "make_vec-async", 40),
        ("robosuite-lift", "raw", "SyncVectorEnv", 20),
        ("robosuite-lift", "raw", "AsyncVectorEnv", 20),
    ],
)
def test_vector_env_runs_low_level_episodes(task, control, mode, horizon):
    with closing(build_vector_env(mode, task, 2, control=control, horizon=horizon)) as envs:
        run_episode(envs, ARGS_SIZE[task, control])


def test_async_pixel_envs_run_in_spawned_workers():
    envs = gym.make_vec(
        "raps/metaworld-drawer-close-v0",
        num_envs=2,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
        obs="pixels",
    )
    with closing(envs):
        envs.reset(seed=0)
        obs, *_, info = envs.step(envs.action_space.sample())
        assert obs.shape == (2, 64, 64, 3) and obs.dtype == np.uint8 and obs.std() > 10
        assert info["args"].shape == (2, 4)


def _build_pixel_env(queue) -> None:
    try:
        raps.make("metaworld-drawer-close", obs="pixels")
        queue.put("built")
    except RuntimeError as e:
        queue.put(str(e))


def test_pixel_env_forked_after_rendering_fails_fast_instead_of_hanging():
    """AsyncVectorEnv's default start method forks after the parent built (and rendered) an env; offscreen
    GL then hangs in the child, so the child's renderer raises and names the way out."""
    raps.make("metaworld-drawer-close", obs="pixels").close()  # this process renders
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_build_pixel_env, args=(queue,))
    child.start()
    child.join(timeout=30)
    hung = child.is_alive()
    if hung:
        child.terminate()
        child.join()
    assert not hung, "the forked child hung building a pixel env"
    assert "'spawn'" in queue.get(timeout=5)
