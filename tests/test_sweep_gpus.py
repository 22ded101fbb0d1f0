"""Several GPUs on one node: a trial that holds a GPU renders on it (MUJOCO_EGL_DEVICE_ID of its
`raps train` / `raps eval` processes is the GPU Ray assigned), checked with assignments a CPU machine
can make: a faked Ray, and a local Ray that declares GPUs it does not have."""

import sys
from types import SimpleNamespace

import pytest

from raps.sweep import trial


def _fake_ray(monkeypatch, gpu_ids, initialized=True):
    fake = SimpleNamespace(is_initialized=lambda: initialized, get_gpu_ids=lambda: list(gpu_ids))
    monkeypatch.setitem(sys.modules, "ray", fake)


@pytest.mark.parametrize(
    "gpu_ids,device", [([2], "2"), ([1, 3], "1"), (["0"], "0"), ([], None), (["GPU-7f3a-uuid"], None)]
)
def test_a_trial_renders_on_the_gpu_ray_assigned(gpu_ids, device, monkeypatch):
    monkeypatch.delenv("MUJOCO_EGL_DEVICE_ID", raising=False)
    _fake_ray(monkeypatch, gpu_ids)
    assert trial.child_env(2).get("MUJOCO_EGL_DEVICE_ID") == device


def test_the_assigned_gpu_wins_over_the_drivers_setting(monkeypatch):
    monkeypatch.setenv("MUJOCO_EGL_DEVICE_ID", "0")  # inherited from the shell that started Ray
    _fake_ray(monkeypatch, [5])
    assert trial.child_env(1)["MUJOCO_EGL_DEVICE_ID"] == "5"


def test_outside_ray_nothing_is_set(monkeypatch):
    monkeypatch.delenv("MUJOCO_EGL_DEVICE_ID", raising=False)
    _fake_ray(monkeypatch, [1], initialized=False)
    assert "MUJOCO_EGL_DEVICE_ID" not in trial.child_env(1)
    monkeypatch.delitem(sys.modules, "ray")
    assert "MUJOCO_EGL_DEVICE_ID" not in trial.child_env(1)


@pytest.mark.xdist_group("ray")
def test_two_trials_holding_a_gpu_each_render_on_different_gpus(monkeypatch):
    ray = pytest.importorskip("ray")
    monkeypatch.delenv("MUJOCO_EGL_DEVICE_ID", raising=False)
    # A local Ray that hands out two GPUs this machine does not need to have: Ray assigns the ids.
    ray.init(address="local", num_cpus=2, num_gpus=2, include_dashboard=False, logging_level="error")
    try:

        @ray.remote(num_cpus=0, num_gpus=1)
        class Trial:
            def render_env(self):
                from raps.sweep.trial import child_env

                env = child_env(1)
                return env.get("MUJOCO_EGL_DEVICE_ID"), env.get("CUDA_VISIBLE_DEVICES")

        trials = [Trial.remote(), Trial.remote()]  # alive together: each holds its own GPU
        seen = ray.get([t.render_env.remote() for t in trials], timeout=120)
    finally:
        ray.shutdown()
    assert sorted(device for device, _ in seen) == ["0", "1"]
    assert all(device == cuda for device, cuda in seen)  # the GPU torch sees is the one rendered on
