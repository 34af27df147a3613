"""Simulated depth cameras: one pinhole model, two back-ends with identical output.

Conventions (shared by both back-ends and by :mod:`openad_gym.perception.pointcloud`):

* Camera frame is MuJoCo's: x right, y up, the camera looks along **-z**. ``cam_mat`` (3, 3)
  holds the camera axes as columns in the world frame (``data.cam_xmat`` reshaped).
* Image row 0 is the top of the picture; pixel ``(row i, col j)`` has its centre at
  ``u = j + 0.5``, ``v = i + 0.5``; the principal point ``(cx, cy)`` is in the same units.
* ``depth[i, j]`` is the metric distance **along the optical axis** (not along the ray), in
  metres, float32. A pixel with no hit (or a reading outside ``depth_range``) is **0.0**, as a
  RealSense reports invalid depth.
* ``geom_id[i, j]`` is the id of the geom seen at the pixel (int32), -1 where nothing is hit.

Back-ends: :class:`RenderDepthCamera` (``mujoco.Renderer`` depth + segmentation through
``MUJOCO_GL=egl`` or ``osmesa``) and :class:`RayCastDepthCamera` (GL-free, ``mj_multiRay``).
:func:`make_depth_camera` picks one; ``backend="auto"`` tries GL and falls back to ray casting
with a one-line warning when no GL context can be made.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from functools import lru_cache

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"  # headless by default; must be set before mujoco is imported

import mujoco
import numpy as np

BACKENDS = ("auto", "gl", "raycast")

_gl_failure: str | None = None
"""Why the first GL context failed in this process; later GL attempts are refused at once
(a second failed context creation can abort the process inside MuJoCo)."""


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a ``width`` x ``height`` image with vertical field of view ``fovy`` (deg).

    ``fx, fy`` in pixels, ``(cx, cy)`` the principal point in pixel units (see module doc).
    MuJoCo's fovy cameras have square pixels (``fx == fy``) and the centre at ``(W/2, H/2)``.
    """

    width: int
    height: int
    fovy: float
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy: float) -> CameraIntrinsics:
        """Intrinsics of a MuJoCo fovy camera rendered at ``width`` x ``height``."""
        if int(width) <= 0 or int(height) <= 0:
            raise ValueError(f"CameraIntrinsics: width and height must be > 0, got {width} x {height}")
        if not 0.0 < float(fovy) < 180.0:
            raise ValueError(f"CameraIntrinsics: fovy must be in (0, 180) degrees, got {fovy}")
        f = 0.5 * int(height) / math.tan(math.radians(float(fovy)) / 2.0)
        return cls(int(width), int(height), float(fovy), f, f, int(width) / 2.0, int(height) / 2.0)

    @classmethod
    def from_model(cls, model: mujoco.MjModel, camera: int | str, width: int, height: int) -> CameraIntrinsics:
        """Intrinsics of camera ``camera`` (id or name) of ``model`` at the given resolution."""
        cam_id = camera_id(model, camera)
        if np.any(model.cam_sensorsize[cam_id] > 0):
            raise ValueError(
                f"camera {camera!r} uses sensorsize/focal intrinsics; only fovy cameras are supported"
            )
        return cls.from_fovy(width, height, float(model.cam_fovy[cam_id]))

    @property
    def fovx(self) -> float:
        """Horizontal field of view in degrees."""
        return math.degrees(2.0 * math.atan(0.5 * self.width / self.fx))

    def pixel_rays(self) -> np.ndarray:
        """(H*W, 3) ray directions in the camera frame, row-major pixels, scaled to z = -1.

        A point at optical-axis depth ``d`` along pixel ``k``'s ray is ``d * pixel_rays()[k]``.
        """
        return _ray_table(self).rays.copy()


@dataclass(frozen=True)
class _RayTable:
    """Read-only per-intrinsics ray arrays (computed once, shared by every camera and back-projection)."""

    rays: np.ndarray
    """(H*W, 3) camera-frame directions scaled to z = -1."""
    norm: np.ndarray
    """(H*W,) their lengths."""
    unit: np.ndarray
    """(H*W, 3) the unit directions."""


@lru_cache(maxsize=8)  # the base resolution stays; finer re-casts vary (each up to a few MB)
def _ray_table(intrinsics: CameraIntrinsics) -> _RayTable:
    u = (np.arange(intrinsics.width) + 0.5 - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height) + 0.5 - intrinsics.cy) / intrinsics.fy
    uu, vv = np.meshgrid(u, v)  # (H, W)
    rays = np.stack([uu, -vv, -np.ones_like(uu)], axis=-1).reshape(-1, 3)
    norm = np.linalg.norm(rays, axis=1)
    unit = rays / norm[:, None]
    for a in (rays, norm, unit):
        a.flags.writeable = False
    return _RayTable(rays, norm, unit)


@dataclass
class DepthFrame:
    """One capture: depth (H, W) float32 metres (0 = no reading), geom ids (H, W) int32 (-1 = none),
    and the camera pose and intrinsics it was taken with."""

    depth: np.ndarray
    geom_id: np.ndarray
    cam_pos: np.ndarray
    cam_mat: np.ndarray
    intrinsics: CameraIntrinsics
    normal: np.ndarray | None = None
    """(H, W, 3) world-frame surface normals of the hits (ray-cast back-end with ``normals=True``)."""

    def mask_of(self, geom_ids: np.ndarray | list[int] | set[int]) -> np.ndarray:
        """(H, W) bool: pixels with a valid depth that see one of ``geom_ids``."""
        ids = np.fromiter(geom_ids, dtype=np.int64) if not isinstance(geom_ids, np.ndarray) else geom_ids
        return np.isin(self.geom_id, ids) & (self.depth > 0)


def camera_id(model: mujoco.MjModel, camera: int | str) -> int:
    """Id of a camera given by name or id; a clear error naming it otherwise."""
    if isinstance(camera, str):
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam_id < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ValueError(f"unknown camera {camera!r}; the model has: {names}")
        return cam_id
    if not 0 <= int(camera) < model.ncam:
        raise ValueError(f"camera id {camera} out of range; the model has {model.ncam} cameras")
    return int(camera)


def _default_geomgroup() -> np.ndarray:
    """The geom groups a default ``mjvOption`` renders (0, 1, 2), as mj_multiRay's mask."""
    return np.asarray(mujoco.MjvOption().geomgroup, dtype=np.uint8)


class _DepthCameraBase:
    """Shared state of both back-ends: the model, camera id, intrinsics and valid depth range."""

    backend: str = ""

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: int | str,
        width: int,
        height: int,
        depth_range: tuple[float, float] = (0.0, math.inf),
    ) -> None:
        self.model = model
        self.camera_id = camera_id(model, camera)
        self.intrinsics = CameraIntrinsics.from_model(model, self.camera_id, width, height)
        lo, hi = float(depth_range[0]), float(depth_range[1])
        if not 0.0 <= lo < hi:
            raise ValueError(f"depth_range must satisfy 0 <= near < far, got {depth_range}")
        self.depth_range = (lo, hi)

    def pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Camera position (3,) and axes (3, 3, columns) in the world frame for ``data``."""
        pos = np.array(data.cam_xpos[self.camera_id], dtype=np.float64)
        mat = np.array(data.cam_xmat[self.camera_id], dtype=np.float64).reshape(3, 3)
        return pos, mat

    def _finish(self, depth: np.ndarray, geom: np.ndarray, data: mujoco.MjData) -> DepthFrame:
        lo, hi = self.depth_range
        bad = ~np.isfinite(depth) | (depth <= lo) | (depth > hi)
        depth = np.where(bad, 0.0, depth).astype(np.float32)
        geom = np.where(bad, -1, geom).astype(np.int32)
        pos, mat = self.pose(data)
        return DepthFrame(depth, geom, pos, mat, self.intrinsics)

    def close(self) -> None:
        """Release resources (a GL context for the render back-end)."""


class RayCastDepthCamera(_DepthCameraBase):
    """GL-free depth camera: one ``mj_multiRay`` bundle from the camera centre through every pixel.

    Sees the same geoms a default render shows (geom groups 0-2, geoms with alpha > 0); the hit
    geom ids give the per-pixel segmentation. ``bodyexclude`` skips one body's geoms (-1: none).
    """

    backend = "raycast"

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: int | str,
        width: int,
        height: int,
        depth_range: tuple[float, float] = (0.0, math.inf),
        bodyexclude: int = -1,
        geomgroup: np.ndarray | None = None,
        normals: bool = False,
    ) -> None:
        super().__init__(model, camera, width, height, depth_range)
        self.normals = normals
        table = _ray_table(self.intrinsics)
        rays = table.rays
        self._ray_norm = table.norm
        self._unit_rays = table.unit
        self.bodyexclude = int(bodyexclude)
        self.geomgroup = _default_geomgroup() if geomgroup is None else np.asarray(geomgroup, np.uint8)
        n = rays.shape[0]
        self._geom = np.zeros(n, dtype=np.int32)
        self._dist = np.zeros(n, dtype=np.float64)
        self._normal = np.zeros(3 * n, dtype=np.float64) if normals else None

    def capture(self, data: mujoco.MjData) -> DepthFrame:
        """Cast the rays for the current ``data`` (kinematics must be up to date: mj_forward)."""
        pos, mat = self.pose(data)
        vec = (self._unit_rays @ mat.T).ravel()
        n = self._dist.shape[0]
        mujoco.mj_multiRay(
            self.model, data, pos, vec, self.geomgroup, True, self.bodyexclude,
            self._geom, self._dist, self._normal, n, 1e6,
        )
        dist = self._dist.copy()
        hit = dist >= 0
        depth = np.where(hit, dist / self._ray_norm, 0.0)
        geom = np.where(hit, self._geom, -1)
        h, w = self.intrinsics.height, self.intrinsics.width
        frame = self._finish(depth.reshape(h, w), geom.reshape(h, w), data)
        if self._normal is not None:
            frame.normal = np.where((frame.depth > 0)[..., None], self._normal.reshape(h, w, 3), 0.0)
        return frame


class RenderDepthCamera(_DepthCameraBase):
    """Depth camera through MuJoCo's OpenGL ``Renderer`` (headless via ``MUJOCO_GL=egl|osmesa``).

    Renders depth, then (if ``segmentation``) a segmentation pass for the geom ids. Pixels at the
    far clipping plane read as no hit. Raises ``RuntimeError`` from the constructor when no GL
    context can be made.
    """

    backend = "gl"

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: int | str,
        width: int,
        height: int,
        depth_range: tuple[float, float] = (0.0, math.inf),
        segmentation: bool = True,
    ) -> None:
        super().__init__(model, camera, width, height, depth_range)
        if model.vis.global_.offwidth < width or model.vis.global_.offheight < height:
            raise ValueError(
                f"render size {width} x {height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth} x {model.vis.global_.offheight} (set <visual><global offwidth offheight>)"
            )
        global _gl_failure
        if _gl_failure is not None:
            raise RuntimeError(f"cannot create an OpenGL context for MuJoCo rendering: {_gl_failure}")
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as err:  # no display / EGL / OSMesa
            _gl_failure = f"{type(err).__name__}: {err} (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r})"
            raise RuntimeError(f"cannot create an OpenGL context for MuJoCo rendering: {_gl_failure}") from err
        self.segmentation = segmentation
        self._far = float(model.vis.map.zfar * model.stat.extent)

    def capture(self, data: mujoco.MjData) -> DepthFrame:
        """Render depth (and segmentation) for the current ``data``."""
        r = self._renderer
        r.enable_depth_rendering()
        r.update_scene(data, camera=self.camera_id)
        depth = np.asarray(r.render(), dtype=np.float64)
        r.disable_depth_rendering()
        depth[depth >= self._far * (1.0 - 1e-4)] = 0.0
        if self.segmentation:
            r.enable_segmentation_rendering()
            r.update_scene(data, camera=self.camera_id)
            seg = r.render()
            r.disable_segmentation_rendering()
            geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        else:
            geom = np.full(depth.shape, -1, dtype=np.int32)
        geom = np.where(depth > 0, geom, -1)
        return self._finish(depth, geom, data)

    def close(self) -> None:
        self._renderer.close()


DepthCamera = RayCastDepthCamera | RenderDepthCamera


def make_depth_camera(
    model: mujoco.MjModel,
    camera_name: int | str,
    width: int,
    height: int,
    backend: str = "auto",
    depth_range: tuple[float, float] = (0.0, math.inf),
) -> DepthCamera:
    """A depth camera on ``model``'s camera ``camera_name``.

    ``backend``: ``"gl"`` (MuJoCo Renderer; error if no GL context), ``"raycast"`` (GL-free) or
    ``"auto"`` (GL, falling back to ray casting with a one-line warning).
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown depth backend {backend!r}; use one of {BACKENDS}")
    if backend == "raycast":
        return RayCastDepthCamera(model, camera_name, width, height, depth_range)
    if backend == "gl":
        return RenderDepthCamera(model, camera_name, width, height, depth_range)
    try:
        return RenderDepthCamera(model, camera_name, width, height, depth_range)
    except RuntimeError as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        warnings.warn(f"no GL context ({first}); using the ray-cast depth camera", RuntimeWarning, stacklevel=2)
        return RayCastDepthCamera(model, camera_name, width, height, depth_range)
