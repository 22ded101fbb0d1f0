"""Gymnasium conventions (issue 27, item 7): the ids' horizon in `spec.max_episode_steps` without a second
time limit, RecordVideo's moviepy in an extra, no gymnasium-robotics Adroit notice on importing Kitchen."""

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import raps

ROOT = Path(__file__).resolve().parents[1]


def wrappers(env) -> list[str]:
    names = []
    while isinstance(env, gym.Wrapper):
        names.append(type(env).__name__)
        env = env.env
    return names


def steps_to_truncation(env, limit: int) -> int:
    env.reset(seed=0)
    env.action_space.seed(0)
    for t in range(1, limit + 1):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        if truncated:
            return t
    raise AssertionError(f"no truncation within {limit} steps")


@pytest.mark.parametrize(
    "task,kwargs,horizon",
    [
        ("metaworld-drawer-close", {}, 5),
        ("metaworld-drawer-close", {"control": "raw"}, 500),
        ("metaworld-drawer-close", {"control": "raw", "horizon": 40}, 40),
        ("metaworld-drawer-close", {"horizon": 7}, 7),
        ("kitchen-multitask-1", {}, 15),
    ],
)
def test_gymnasium_ids_report_the_horizon_they_truncate_at(task, kwargs, horizon):
    if task not in raps.list_tasks():
        pytest.skip(f"{task} is not installed")
    env = gym.make(f"raps/{task}-v0", obs="state", **kwargs)
    assert env.spec.max_episode_steps == horizon == env.unwrapped.horizon
    # No TimeLimit over the env's own truncation: control= and horizon= change the horizon at make time,
    # which a TimeLimit from a registered max_episode_steps would not follow.
    assert "TimeLimit" not in wrappers(env)
    if horizon <= 40:
        assert steps_to_truncation(env, horizon + 1) == horizon
    direct = raps.make(task, obs="state", **kwargs)
    assert direct.spec.max_episode_steps == horizon and direct.spec.id == f"raps/{task}-v0"


def test_max_episode_steps_given_to_gymnasium_make_is_its_time_limit():
    env = gym.make("raps/metaworld-drawer-close-v0", obs="state", max_episode_steps=3)
    assert env.spec.max_episode_steps == 3 and wrappers(env)[0] == "TimeLimit"
    assert steps_to_truncation(env, 5) == 3


def test_gymnasium_made_env_steps_as_raps_make():
    a = gym.make("raps/metaworld-drawer-close-v0", obs="state", control="raw", horizon=6)
    b = raps.make("metaworld-drawer-close", obs="state", control="raw", horizon=6)
    for env in (a, b):
        env.action_space.seed(1)
    obs_a, _ = a.reset(seed=3)
    obs_b, _ = b.reset(seed=3)
    assert np.array_equal(obs_a, obs_b)
    for _ in range(6):
        action = a.action_space.sample()
        b.action_space.sample()
        out_a, out_b = a.step(action), b.step(action)
        assert np.array_equal(out_a[0], out_b[0]) and out_a[1:4] == out_b[1:4]
    assert out_a[3] is True


def test_record_video_has_an_extra_with_moviepy():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(req.startswith("moviepy") for req in extras["video"])
    assert "video" in extras["all"][0]


def test_record_video_writes_an_episode(tmp_path):
    pytest.importorskip("moviepy", reason="the video extra (moviepy) is not installed")
    env = gym.make("raps/metaworld-drawer-close-v0", obs="state", render_mode="rgb_array", render_size=64)
    env = gym.wrappers.RecordVideo(env, str(tmp_path), episode_trigger=lambda episode: True)
    env.reset(seed=0)
    truncated = False
    while not truncated:
        *_, truncated, _ = env.step(env.action_space.sample())
    env.close()
    assert [p.suffix for p in tmp_path.iterdir()] == [".mp4"]


def test_importing_kitchen_prints_no_adroit_notice():
    if "kitchen-microwave" not in raps.list_tasks():
        pytest.skip("kitchen is not installed")
    code = "import raps; raps.make('kitchen-microwave', obs='state'); print('built')"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "built"
    assert "Adroit" not in out.stderr, out.stderr


def test_only_the_adroit_notice_is_dropped():
    pytest.importorskip("gymnasium_robotics")
    from farama_notifications import notifications

    from raps.suites.kitchen import _without_adroit_notice

    notice = next(n for n in notifications["gymnasium_robotics"].values() if "Adroit" in n)
    text = f"UserWarning: something else\n{notice}\nmore\n"
    assert _without_adroit_notice(text) == "UserWarning: something else\nmore\n"
    assert _without_adroit_notice("nothing to drop\n") == "nothing to drop\n"
