"""Labelled point clouds of one object: the full shape, and partial views seen by the depth camera.

Both kinds are in the object frame (metres) and labelled by the project's one labelling function,
``obj.soft_labels(points, normals)``, with the hard label from ``hard_from_soft``.

* :func:`full_shape_cloud`: area-uniform samples of the exposed surface (oversampled), then
  farthest point sampling to ``n``.
* :func:`partial_view_clouds`: the object alone in a MuJoCo scene (no table or floor), looked at
  by :class:`~openad_gym.perception.camera.RayCastDepthCamera` (the envs' camera code) from random
  viewpoints around and above it; visible hits are back-projected, FPS'd to ``n``, or resampled
  with replacement (``resampled=True``) where fewer are visible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from openad_gym.objects.base import ObjectInstance, hard_from_soft
from openad_gym.perception.camera import RayCastDepthCamera
from openad_gym.perception.pointcloud import frame_points
from openad_gym.perception.sampling import sample_indices
from openad_gym.transforms import look_at_quat

_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
}


@dataclass(frozen=True)
class Cloud:
    """A labelled cloud in the object frame; unpacks as ``points, normals, soft, hard``.

    ``points``/``normals`` (n, 3) float32, ``soft`` (n, 18) float32 in ``AFFORDANCES`` order,
    ``hard`` (n,) int64 into ``TRAIN_LABELS``. For a partial view: ``resampled`` tells whether
    fewer than n points were visible (then some repeat), ``visible`` how many distinct ones were,
    ``cam_pos`` the camera position (object frame).
    """

    points: np.ndarray
    normals: np.ndarray
    soft: np.ndarray
    hard: np.ndarray
    resampled: bool = False
    visible: int = 0
    cam_pos: np.ndarray | None = None

    def __iter__(self):
        return iter((self.points, self.normals, self.soft, self.hard))


@dataclass(frozen=True)
class ViewConfig:
    """How partial views are taken: ray-cast resolution and field of view, the viewpoint range
    (elevation in degrees above the object's centre, azimuth all around) and how much of the
    narrower field of view the object's bounding sphere fills. When fewer than ``n`` points
    are visible the view is cast again at up to ``max_resolution`` pixels a side."""

    resolution: int = 96
    max_resolution: int = 224
    fovy: float = 45.0
    elevation: tuple[float, float] = (5.0, 75.0)
    fill: float = 0.9

    def __post_init__(self) -> None:
        if self.resolution < 8 or self.max_resolution < self.resolution:
            raise ValueError(f"ViewConfig: need 8 <= resolution <= max_resolution, got {self}")
        lo, hi = self.elevation
        if not -90.0 < lo <= hi < 90.0:
            raise ValueError(f"ViewConfig.elevation must lie in (-90, 90) degrees, got {self.elevation}")
        if not 0.0 < self.fill <= 1.0:
            raise ValueError(f"ViewConfig.fill must be in (0, 1], got {self.fill}")


def _labelled(obj: ObjectInstance, points: np.ndarray, normals: np.ndarray, **extra) -> Cloud:
    soft = obj.soft_labels(points, normals).astype(np.float32)
    return Cloud(
        points.astype(np.float32), normals.astype(np.float32), soft, hard_from_soft(soft), **extra
    )


def full_shape_cloud(
    obj: ObjectInstance, n: int = 2048, rng: np.random.Generator | None = None, oversample: float = 2.0
) -> Cloud:
    """``n`` points spread over the exposed surface: ``oversample * n`` area-uniform samples, then FPS."""
    if n <= 0:
        raise ValueError(f"full_shape_cloud: n must be > 0, got {n}")
    rng = np.random.default_rng(0) if rng is None else rng
    points, normals = obj.sample_surface(int(math.ceil(n * oversample)), rng)
    idx, _ = sample_indices(points, n, rng)
    return _labelled(obj, points[idx], normals[idx], visible=len(points))


def object_view_model(obj: ObjectInstance, fovy: float = 45.0) -> mujoco.MjModel:
    """A model with only the object (its parts, or a mesh object's surface; object frame = world
    frame) and one movable camera."""
    spec = mujoco.MjSpec()
    spec.modelname = f"{obj.category}_view"
    body = spec.worldbody.add_body(name="object")
    if obj.shape is not None:  # a mesh object: its surface, as the envs' cameras see it
        shape = obj.shape
        spec.add_mesh(name="object/surface", uservert=shape.vertices.ravel().tolist(),
                      userface=shape.faces.ravel().tolist())
        body.add_geom(name="object/surface", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="object/surface",
                      rgba=[0.7, 0.7, 0.7, 1.0], group=0)
    for i, part in enumerate(obj.parts):
        body.add_geom(
            name=f"object/{i}_{part.name}", type=_GEOM_TYPES[part.kind], size=list(part.size),
            pos=list(part.pos), quat=list(part.quat), rgba=[0.7, 0.7, 0.7, 1.0], group=0,
        )
    spec.worldbody.add_camera(name="view", pos=[0.0, 0.0, 1.0], fovy=float(fovy))
    return spec.compile()


def random_viewpoints(
    obj: ObjectInstance, views: int, rng: np.random.Generator, config: ViewConfig
) -> tuple[np.ndarray, np.ndarray]:
    """(views, 3) camera positions around and above the object, and the point they look at."""
    lo, hi = obj.bounds()
    target = (np.asarray(lo) + np.asarray(hi)) / 2.0
    radius = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)) / 2.0)
    distance = radius / math.sin(math.radians(config.fovy) / 2.0 * config.fill)
    azimuth = rng.uniform(0.0, 2.0 * math.pi, size=views)
    elevation = np.radians(rng.uniform(*config.elevation, size=views))
    direction = np.stack(
        [np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth), np.sin(elevation)], axis=1
    )
    return target + distance * direction, target


def partial_view_clouds(
    obj: ObjectInstance,
    views: int,
    n: int = 2048,
    rng: np.random.Generator | None = None,
    config: ViewConfig | None = None,
) -> list[Cloud]:
    """``views`` partial clouds of ``obj``, each from a random viewpoint (see :class:`ViewConfig`)."""
    if views <= 0:
        raise ValueError(f"partial_view_clouds: views must be > 0, got {views}")
    if n <= 0:
        raise ValueError(f"partial_view_clouds: n must be > 0, got {n}")
    cfg = config or ViewConfig()
    rng = np.random.default_rng(0) if rng is None else rng
    model = object_view_model(obj, cfg.fovy)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    positions, target = random_viewpoints(obj, views, rng, cfg)
    cameras: dict[int, RayCastDepthCamera] = {}
    clouds = []
    res = cfg.resolution
    for pos in positions:
        model.cam_pos[0] = pos
        model.cam_quat[0] = look_at_quat(pos, target)
        mujoco.mj_camlight(model, data)
        while True:  # a thin object: cast again, finer, until n points are seen (the next view starts there)
            if res not in cameras:
                cameras[res] = RayCastDepthCamera(model, 0, res, res, normals=True)
            frame = cameras[res].capture(data)
            points, pixels = frame_points(frame)
            if len(points) >= n or res >= cfg.max_resolution or len(points) == 0:
                break
            res = min(cfg.max_resolution, int(math.ceil(res * math.sqrt(1.3 * n / len(points)))))
        if len(points) == 0:
            raise RuntimeError(f"partial_view_clouds: the {obj.category} is not visible from {pos}")
        idx, resampled = sample_indices(points, n, rng)
        # the hit geom's surface normal: the same as obj.normals_at on the exposed surface, cheaper
        normals = frame.normal.reshape(-1, 3)[pixels[idx]]
        clouds.append(
            _labelled(obj, points[idx], normals, resampled=resampled, visible=len(points),
                      cam_pos=np.asarray(pos, dtype=np.float32))
        )
    return clouds
