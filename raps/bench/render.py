"""Rendering: 64x64 frames/s of `FastRenderer` (configured as the env's observation renderer, including
the suite's geometry detail) vs MuJoCo's `Renderer` with the model's default settings, on the same
scene, in the same run."""

from __future__ import annotations

import copy
import time

import mujoco

import raps
from raps.bench.common import append_report
from raps.render import FastRenderer


def _fps(render, data, seconds: float) -> float:
    render(data)  # warm-up
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        render(data)
        n += 1
    return n / (time.perf_counter() - t0)


def _default_render(baseline: mujoco.Renderer, camera):
    """MuJoCo's Renderer from the suite's free camera."""
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:], cam.distance, cam.azimuth, cam.elevation = (
        camera.lookat,
        camera.distance,
        camera.azimuth,
        camera.elevation,
    )

    def render_default(data):
        baseline.update_scene(data, camera=cam)
        return baseline.render()

    return render_default


def _report(task_id, size, vis, detail, default_fps, fast_fps, full_detail_fps) -> None:
    append_report(
        f"Rendering {size}x{size} ({task_id})",
        f"raps bench render --task {task_id}",
        [
            f"- MuJoCo Renderer, model defaults ({vis.global_.offwidth}x{vis.global_.offheight} buffer, "
            f"{vis.quality.offsamples}x MSAA, {vis.quality.shadowsize} shadow map): "
            f"{default_fps:.1f} frames/s",
            f"- raps FastRenderer (buffer = frame, no MSAA/shadows/reflections{_detail_text(detail)}): "
            f"{fast_fps:.1f} frames/s",
            *(
                [f"- same settings with the full geometry: {full_detail_fps:.1f} frames/s"]
                if full_detail_fps is not None
                else []
            ),
            f"- speed-up: **{fast_fps / default_fps:.1f}x** (targets >= 10x and >= 80 frames/s)",
        ],
    )


def run(
    task_id: str = "metaworld-drawer-close", size: int = 64, seconds: float = 3.0, write: bool = True
) -> dict:
    env = raps.make(task_id, obs="state")
    task = env.unwrapped.task
    camera = task.defaults.camera
    # The baseline renders an untouched copy of the model as loaded (a state env never creates a
    # renderer, so its visual settings are still the model's own), from the same free camera.
    baseline_model = copy.deepcopy(task.model)
    baseline = mujoco.Renderer(baseline_model, size, size)
    render_default = _default_render(baseline, camera)

    detail = task.defaults.geometry_detail
    fast = FastRenderer(task.model, size, size, camera, detail=detail)
    # Where the suite simplifies geometry, also show what the cheap settings alone give.
    full_detail = FastRenderer(task.model, size, size, camera) if detail is not None else None
    mujoco.mj_forward(task.model, task.data)
    default_fps = _fps(render_default, task.data, seconds)
    fast_fps = _fps(fast.render, task.data, seconds)
    full_detail_fps = _fps(full_detail.render, task.data, seconds) if full_detail is not None else None
    default_fps = 0.5 * (default_fps + _fps(render_default, task.data, seconds))  # bracket the fast run
    speedup = fast_fps / default_fps
    if write:
        _report(task_id, size, baseline_model.vis, detail, default_fps, fast_fps, full_detail_fps)
    for renderer in (baseline, fast, full_detail):
        if renderer is not None:
            renderer.close()
    return {
        "default_fps": default_fps,
        "fast_fps": fast_fps,
        "full_detail_fps": full_detail_fps,
        "speedup": speedup,
    }


def _detail_text(detail) -> str:
    if detail is None:
        return ""
    return (
        f"; meshes over {detail.max_mesh_faces} faces clustered on a {detail.mesh_cell * 100:g} cm grid, "
        f"builtin shapes {detail.numslices}x{detail.numstacks} segments"
    )
