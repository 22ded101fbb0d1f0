"""Fast offscreen rendering of small frames, headless with MUJOCO_GL=egl.

MuJoCo's defaults are tuned for screenshots: a 4096 shadow map, 4x multisampling and a 640x480
offscreen buffer. For 64x64 policy inputs they cost ~10x more than the picture needs. `FastRenderer`
sizes the offscreen buffer to the frame and turns off shadows, reflections and multisampling. This is
an image-quality choice, documented in the README, and every method we compare sees the same frames.

A suite whose scene carries far more geometry than a small frame can show (the Kitchen Franka's visual
meshes: 134k triangles, one pixel of a 64x64 frame covers ~2 cm) also gives a `GeometryDetail`: the
renderer then draws a private copy of the model with big meshes simplified by vertex clustering and
coarser builtin shapes. The software rasterizer's cost is per vertex, so this is where its time goes.
The simulation's model is never changed.
"""

from __future__ import annotations

import atexit
import copy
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


@dataclass(frozen=True)
class GeometryDetail:
    """How much geometry a small frame is rendered with (see the module docstring)."""

    #: Meshes with more faces than this are simplified (smaller ones cost little and could vanish).
    max_mesh_faces: int = 1000
    #: Vertex-clustering grid (m): all vertices of a cell merge into one at their mean.
    mesh_cell: float = 0.01
    #: Segments of builtin cylinders, capsules and spheres (MuJoCo's defaults: 28 and 16).
    numslices: int = 12
    numstacks: int = 6


def simplified_model(model: mujoco.MjModel, detail: GeometryDetail) -> mujoco.MjModel:
    """A copy of `model` for rendering only, with `detail` applied."""
    out = copy.deepcopy(model)
    out.vis.quality.numslices = detail.numslices
    out.vis.quality.numstacks = detail.numstacks
    for mesh in range(out.nmesh):
        # Textured meshes keep their faces: their texture coordinates are indexed per face.
        if out.mesh_facenum[mesh] > detail.max_mesh_faces and out.mesh_texcoordadr[mesh] < 0:
            cluster_mesh_vertices(out, mesh, detail.mesh_cell)
    return out


def cluster_mesh_vertices(model: mujoco.MjModel, mesh: int, cell: float) -> None:
    """Simplify one compiled mesh in place by vertex clustering: each grid cell's vertices merge into its
    first vertex, moved to their mean (normals: their normalized mean); faces that collapse or repeat are
    dropped and the rest are written to the front of the mesh's face block. Vertices stay in the mesh's
    frame, so the model's geom poses still place it."""
    vert_adr, vert_num = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    face_adr, face_num = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
    normal_adr = model.mesh_normaladr[mesh]
    vertices = model.mesh_vert[vert_adr : vert_adr + vert_num]
    faces = model.mesh_face[face_adr : face_adr + face_num]
    if model.mesh_normalnum[mesh] != vert_num or not np.array_equal(
        model.mesh_facenormal[face_adr : face_adr + face_num], faces
    ):
        return  # normals not one per vertex: left as it is
    normals = model.mesh_normal[normal_adr : normal_adr + vert_num]
    _, first, cluster, counts = np.unique(
        np.floor(vertices / cell).astype(np.int64),
        axis=0,
        return_index=True,
        return_inverse=True,
        return_counts=True,
    )
    cluster = cluster.ravel()
    mean = np.zeros((len(counts), 3))
    np.add.at(mean, cluster, vertices)
    mean /= counts[:, None]
    normal = np.zeros((len(counts), 3))
    np.add.at(normal, cluster, normals)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    tri = cluster[faces]
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    _, unique_rows = np.unique(np.sort(tri, axis=1), axis=0, return_index=True)
    tri = first[tri[np.sort(unique_rows)]]
    vertices[first] = mean
    normals[first] = normal
    model.mesh_face[face_adr : face_adr + len(tri)] = tri
    model.mesh_facenormal[face_adr : face_adr + len(tri)] = tri
    model.mesh_facenum[mesh] = len(tri)


def configure_fast(model: mujoco.MjModel, width: int, height: int) -> None:
    """Size the model's offscreen buffer to (width, height) and drop multisampling and shadow maps."""
    model.vis.global_.offwidth = int(width)
    model.vis.global_.offheight = int(height)
    model.vis.quality.offsamples = 0
    model.vis.quality.shadowsize = 0


_LIVE: weakref.WeakSet = weakref.WeakSet()
_EXIT_HOOK = False
#: The process that made this module's first GL context. Offscreen GL does not survive fork: a child
#: forked after its parent made a context (e.g. by `AsyncVectorEnv`'s default "fork" start method, after
#: the parent built a pixel env to read its spaces) hangs in Mesa's rasterizer threads at its first frame.
_GL_PID: int | None = None


def _check_gl_not_inherited() -> None:
    global _GL_PID
    if _GL_PID is None:
        _GL_PID = os.getpid()
    elif _GL_PID != os.getpid():
        raise RuntimeError(
            "rendering in a process forked after its parent rendered hangs (offscreen GL does not survive "
            "fork); start such processes with 'spawn' or 'forkserver', e.g. gymnasium.make_vec(..., "
            "vectorization_mode='async', vector_kwargs={'context': 'spawn'}) or "
            "AsyncVectorEnv(env_fns, context='spawn')"
        )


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

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int,
        height: int,
        camera: CameraSpec,
        fast: bool = True,
        detail: GeometryDetail | None = None,
    ):
        # Each GL context allocates its offscreen buffer from the model's settings at creation, so
        # several renderers of different sizes can share one model.
        if detail is not None:
            model = simplified_model(model, detail)
        if fast:
            configure_fast(model, width, height)
        else:
            model.vis.global_.offwidth = max(int(width), int(model.vis.global_.offwidth))
            model.vis.global_.offheight = max(int(height), int(model.vis.global_.offheight))
        _check_gl_not_inherited()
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

    @property
    def model(self) -> mujoco.MjModel:
        """The model drawn: the one given, or its simplified copy when a `GeometryDetail` was given."""
        return self._renderer.model

    def render(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.update_scene(data, camera=self._camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
