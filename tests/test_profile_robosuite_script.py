"""scripts/profile_robosuite_step.py times robosuite's `env.step` part by part: its loop must be
robosuite's loop, or the shares in docs/benchmarks.md describe some other computation."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("robosuite")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import profile_robosuite_step as profile  # noqa: E402


def _state(env) -> np.ndarray:
    data = env.sim.data._data
    return np.concatenate([data.qpos, data.qvel, data.qfrc_applied, data.ctrl, [env.cur_time, env.timestep]])


def test_part_by_part_loop_is_env_step():
    """The same iterations run by env.step and by the timed part-by-part loop leave the same state."""
    env_a = profile.robosuite_env("lift", "Panda")
    env_b = profile.robosuite_env("lift", "Panda")
    np.testing.assert_array_equal(_state(env_a), _state(env_b))
    profile.time_whole_step(env_a, 4)
    parts, tail, substeps = profile.time_parts(env_b, 4)
    np.testing.assert_array_equal(_state(env_a), _state(env_b))
    assert substeps == 12  # Lift's controller at 40 Hz over robosuite's 2 ms simulator step
    assert set(parts) == set(profile.PARTS) and all(v > 0 for v in parts.values()) and tail > 0


def test_mujoco_alone_timings_are_positive():
    env = profile.robosuite_env("door", "Panda")
    physics, jacobian = profile.time_mujoco_alone(env, 10)
    assert physics > 0 and jacobian > 0
