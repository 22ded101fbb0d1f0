"""Fast offscreen rendering of small frames, headless with MUJOCO_GL=egl.

MuJoCo's defaults are tuned for screenshots: a 4096 shadow map, 4x multisampling and a 640x480
offscreen buffer. For 64x64 policy inputs they cost ~10x more than the picture needs. `FastRenderer`
sizes the offscreen buffer to the frame and turns off shadows, reflections and multisampling. This is
an image-quality choice, documented in the README, and every method we compare sees the same frames.
"""

from __future__ import annotations

import atexit
import os
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


@dataclass(frozen=True)
class CameraSpec:
    """A free camera (lookat, distance, azimuth, elevation in degrees) or a named model camera."""

    lookat: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distance: float = 1.0
    azimuth: float = 90.0
    elevation: float = -30.0
    name: str | None = None


def configure_fast(model: mujoco.MjModel, width: int, height: int) -> None:
    """Size the model's offscreen buffer to (width, height) and drop multisampling and shadow maps."""
    model.vis.global_.offwidth = int(width)
    model.vis.global_.offheight = int(height)
    model.vis.quality.offsamples = 0
    model.vis.quality.shadowsize = 0


_LIVE: weakref.WeakSet = weakref.WeakSet()
_EXIT_HOOK = False


def _close_all() -> None:
    # Free GL contexts before MuJoCo's EGL display goes away at interpreter exit (its own atexit hook
    # is registered when the first context is made; ours comes later, so it runs first).
    for renderer in list(_LIVE):
        try:
            renderer.close()
        except Exception:  # noqa: BLE001 - best effort at interpreter exit
            pass


class FastRenderer:
    """Renders (H, W, 3) uint8 frames of `data` from one camera with cheap settings."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, camera: CameraSpec, fast: bool = True):
        # Each GL context allocates its offscreen buffer from the model's settings at creation, so
        # several renderers of different sizes can share one model.
        if fast:
            configure_fast(model, width, height)
        else:
            model.vis.global_.offwidth = max(int(width), int(model.vis.global_.offwidth))
            model.vis.global_.offheight = max(int(height), int(model.vis.global_.offheight))
        self._renderer = mujoco.Renderer(model, height=int(height), width=int(width))
        if fast:
            flags = self._renderer.scene.flags
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
            flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        if camera.name is not None:
            self._camera: mujoco.MjvCamera | str = camera.name
        else:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            cam.lookat[:] = camera.lookat
            cam.distance, cam.azimuth, cam.elevation = camera.distance, camera.azimuth, camera.elevation
            self._camera = cam
        _LIVE.add(self)
        global _EXIT_HOOK
        if not _EXIT_HOOK:
            atexit.register(_close_all)
            _EXIT_HOOK = True

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.update_scene(data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
