"""Observation spaces and builders for the three ``obs_mode`` values.

Every mode is a flat ``gymnasium.spaces.Dict`` of ``Box`` entries, so Stable-Baselines3's
``MultiInputPolicy`` works as it is. Vectors are in the **gripper frame** (the tool-centre site's
axes, origin at the tool centre), which is what a policy needs to move toward a target.

``"state"`` (all float32):

- ``tcp_pos`` (3,): tool-centre position, world frame, relative to the table-top centre.
- ``tcp_vel`` (3,): tool-centre linear velocity, world frame (m/s).
- ``tcp_yaw`` (2,): cos and sin of the gripper's yaw about the vertical.
- ``gripper`` (3,): opening width / max width, left pad touching, right pad touching (0/1).
- ``joint_pos`` (7,): arm joint angles (rad).
- ``region_centroid`` (3,): score-weighted centroid of the predicted goal region.
- ``region_extent`` (3,): standard deviation of the region's points along the gripper axes.
- ``region_normal`` (3,): unit outward normal estimate of the region (toward the camera side).
- ``region_points`` (3K,): the K best-scored region points, flattened x0 y0 z0 x1 ...;
  ``region_scores`` (K,) their scores.
- ``region_size`` (1,): fraction of the object's cloud in the predicted region (0: nothing found).
- ``object_pos`` (3,): the object's bounding-box centre.
- ``goal_embedding`` (D,): the goal phrase's text embedding (only with ``goal_embedding=True``).
- ``tcp_command`` (3,): the controller's commanded tool-centre target minus the tool centre
  (only with ``command_obs=True``; :func:`command_entry`). Actions move that target, not the
  tool (envs/control.py), so without it the policy acts on a state it cannot see.

``"depth"`` adds ``depth`` and ``affordance_mask``: (1, H, W) uint8 images aligned pixel for
pixel, channel-first for SB3's ``NatureCNN``. Depth maps ``depth_range`` linearly to 1..255 (0 = no
reading); the mask is the goal score of the object pixel (0..255, 0 off the object).

``"pointcloud"`` adds ``points`` (N, 3): the object's cloud in the gripper frame, and
``point_scores`` (N,): each point's goal score.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from gymnasium import spaces

from openad_gym.control.robot import MAX_OPENING
from openad_gym.perception.noise import apply_depth_noise
from openad_gym.transforms import object_to_world

OBS_MODES = ("state", "depth", "pointcloud")
BIG = np.float32(10.0)  # bound of the metric entries (m, m/s): far beyond any reachable value


@dataclass(frozen=True)
class ObservationConfig:
    """What the observation holds: mode, K region points, cloud size, image size, embedding size."""

    obs_mode: str = "state"
    top_k: int = 16
    num_points: int = 2048
    image_width: int = 64
    image_height: int = 48
    depth_range: tuple[float, float] = (0.2, 2.0)
    goal_embedding_dim: int = 0

    def __post_init__(self) -> None:
        if self.obs_mode not in OBS_MODES:
            raise ValueError(f"unknown obs_mode {self.obs_mode!r}; use one of {OBS_MODES}")
        if self.top_k < 1:
            raise ValueError(f"top_k must be >= 1, got {self.top_k}")
        if self.num_points < 16:
            raise ValueError(f"num_points must be >= 16, got {self.num_points}")
        if self.image_width < 36 or self.image_height < 36:
            raise ValueError(
                f"depth images must be at least 36 x 36 for SB3's CNN, got {self.image_width} x {self.image_height}"
            )


def _box(*shape: int, low: float = -BIG, high: float = BIG) -> spaces.Box:
    return spaces.Box(low=np.float32(low), high=np.float32(high), shape=shape, dtype=np.float32)


def command_space() -> dict[str, spaces.Box]:
    """The ``tcp_command`` entry (``command_obs=True``)."""
    return {"tcp_command": _box(3)}


def command_entry(command: np.ndarray, tcp_pos: np.ndarray, tcp_mat: np.ndarray) -> dict[str, np.ndarray]:
    """``tcp_command``: the commanded tool-centre target (world) minus the tool centre, gripper frame."""
    offset = np.asarray(tcp_mat).T @ (np.asarray(command, dtype=float) - np.asarray(tcp_pos, dtype=float))
    return {"tcp_command": np.clip(offset, -BIG, BIG).astype(np.float32)}


def observation_space(cfg: ObservationConfig) -> spaces.Dict:
    """The ``Dict`` space of ``cfg.obs_mode``."""
    entries: dict[str, spaces.Space] = {
        "tcp_pos": _box(3),
        "tcp_vel": _box(3),
        "tcp_yaw": _box(2, low=-1.0, high=1.0),
        "gripper": _box(3, low=0.0, high=1.0),
        "joint_pos": _box(7, low=-np.pi, high=np.pi),
        "region_centroid": _box(3),
        "region_extent": _box(3, low=0.0),
        "region_normal": _box(3, low=-1.0, high=1.0),
        "region_points": _box(3 * cfg.top_k),
        "region_scores": _box(cfg.top_k, low=0.0, high=1.0),
        "region_size": _box(1, low=0.0, high=1.0),
        "object_pos": _box(3),
    }
    if cfg.goal_embedding_dim:
        entries["goal_embedding"] = _box(cfg.goal_embedding_dim)
    if cfg.obs_mode == "depth":
        img = (1, cfg.image_height, cfg.image_width)
        entries["depth"] = spaces.Box(0, 255, img, dtype=np.uint8)
        entries["affordance_mask"] = spaces.Box(0, 255, img, dtype=np.uint8)
    elif cfg.obs_mode == "pointcloud":
        entries["points"] = _box(cfg.num_points, 3)
        entries["point_scores"] = _box(cfg.num_points, low=0.0, high=1.0)
    return spaces.Dict(entries)


@dataclass
class Proprio:
    """The robot's own state at one step (world frame)."""

    tcp_pos: np.ndarray
    tcp_mat: np.ndarray
    tcp_vel: np.ndarray
    yaw: float
    gripper_width: float  # normalised to [0, 1]
    pad_contacts: np.ndarray  # (2,) 0/1
    joint_pos: np.ndarray  # (7,)


@dataclass
class RegionSummary:
    """The predicted goal region, prepared once per perception run; every field is in the
    **object frame** (the observation maps it into the gripper frame each step)."""

    region: np.ndarray  # (M, 3) object-frame points in the region (or the best points)
    weights: np.ndarray  # (M,) their scores
    top_points: np.ndarray  # (K, 3) object frame
    top_scores: np.ndarray  # (K,)
    normal: np.ndarray  # (3,) object frame, unit
    size: float

    @classmethod
    def from_cloud(cls, points: np.ndarray, scores: np.ndarray, in_region: np.ndarray, normals: np.ndarray,
                   top_k: int) -> "RegionSummary":
        """Summarise a scored cloud (object frame): the region, its K best points, its normal."""
        n = len(points)
        order = np.argsort(-scores, kind="stable")
        if in_region.sum() >= 3:
            idx = np.flatnonzero(in_region)
        else:  # nothing (or almost nothing) predicted: the best-scored points stand for the region
            idx = order[: min(top_k, n)]
        top = order[: min(top_k, n)]
        if len(top) < top_k:  # a tiny cloud: repeat the best points
            top = np.resize(top, top_k)
        w = np.maximum(scores[idx], 1e-6)
        nrm = (normals[idx] * w[:, None]).sum(axis=0)
        norm = float(np.linalg.norm(nrm))
        nrm = nrm / norm if norm > 1e-9 else np.array([0.0, 0.0, 1.0])
        out = cls(region=points[idx], weights=w, top_points=points[top], top_scores=scores[top],
                  normal=nrm, size=float(in_region.sum()) / max(n, 1))
        wn = w / w.sum()
        out.centroid = wn @ out.region
        dev = out.region - out.centroid
        out.cov = (dev * wn[:, None]).T @ dev  # weighted covariance, object frame
        out.scores32 = np.clip(out.top_scores, 0.0, 1.0).astype(np.float32)
        out.size32 = np.array([out.size], dtype=np.float32)
        return out


@dataclass(frozen=True)
class ScoredCloud:
    """A view's cloud prepared once per perception for the ``pointcloud`` entries."""

    points_t: np.ndarray  # (3, N) object-frame points, one row per axis
    scores32: np.ndarray  # (N,) float32 goal scores clipped to [0, 1]

    @classmethod
    def of(cls, points: np.ndarray, scores: np.ndarray) -> "ScoredCloud":
        """From a view's points (N, 3) and scores (N,)."""
        return cls(np.ascontiguousarray(np.asarray(points, dtype=np.float64).T),
                   np.clip(scores, 0.0, 1.0).astype(np.float32))


def object_centre(obj_pos: np.ndarray, obj_mat: np.ndarray, centre_local: np.ndarray) -> np.ndarray:
    """World position of the object's bounding-box centre."""
    return obj_pos + obj_mat @ centre_local


class ObservationBuilder:
    """Turns the robot state, the tracked region and (for depth) the current image into an obs."""

    def __init__(self, cfg: ObservationConfig, table_centre: np.ndarray) -> None:
        self.cfg = cfg
        self.space = observation_space(cfg)
        self.table_centre = np.asarray(table_centre, dtype=np.float64)
        # bounds of the joint angles (7) and the region normal (3) in the state's small block
        self._small_lo = np.array([-np.pi] * 7 + [-1.0] * 3)
        self._small_hi = np.array([np.pi] * 7 + [1.0] * 3)

    def state(self, proprio: Proprio, region: RegionSummary, obj_pos: np.ndarray, obj_mat: np.ndarray,
              centre_local: np.ndarray, goal_embedding: np.ndarray | None) -> dict[str, np.ndarray]:
        """The ``state`` entries (shared by every mode)."""
        tcp, rt = proprio.tcp_pos, proprio.tcp_mat
        # object frame -> gripper frame in one affine map: R_g^T (R_o p + t_o - tcp)
        rot = rt.T @ obj_mat
        off = rt.T @ (obj_pos - tcp)
        # the metric vectors in one block: tcp, vel, centroid, extent, object centre, K points
        k = len(region.top_points)
        block = np.empty(15 + 3 * k)
        block[0:3] = tcp - self.table_centre
        block[3:6] = proprio.tcp_vel
        block[6:9] = rot @ region.centroid + off
        block[9:12] = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", rot, region.cov, rot), 0.0))
        block[12:15] = rot @ centre_local + off
        block[15:] = (region.top_points @ rot.T + off).ravel()
        # np.clip's values, as two ufunc calls without np.clip's Python wrapper (NaN propagates alike)
        np.minimum(np.maximum(block, -BIG, out=block), BIG, out=block)
        block = block.astype(np.float32)
        small = np.empty(15)
        small[0], small[1] = np.cos(proprio.yaw), np.sin(proprio.yaw)
        small[2] = min(max(proprio.gripper_width, 0.0), 1.0)
        small[3:5] = proprio.pad_contacts
        small[5:12] = proprio.joint_pos
        small[12:15] = rot @ region.normal
        np.minimum(np.maximum(small[5:15], self._small_lo, out=small[5:15]), self._small_hi, out=small[5:15])
        small = small.astype(np.float32)
        obs = {
            "tcp_pos": block[0:3],
            "tcp_vel": block[3:6],
            "tcp_yaw": small[0:2],
            "gripper": small[2:5],
            "joint_pos": small[5:12],
            "region_centroid": block[6:9],
            "region_extent": block[9:12],
            "region_normal": small[12:15],
            "region_points": block[15:],
            "region_scores": region.scores32.copy(),
            "region_size": region.size32.copy(),
            "object_pos": block[12:15],
        }
        if self.cfg.goal_embedding_dim:
            obs["goal_embedding"] = np.clip(np.asarray(goal_embedding, dtype=np.float32), -BIG, BIG)
        return obs

    def pointcloud(self, proprio: Proprio, cloud: ScoredCloud, obj_pos: np.ndarray,
                   obj_mat: np.ndarray) -> dict[str, np.ndarray]:
        """The ``pointcloud`` entries: the object's cloud in the gripper frame and its goal scores."""
        rt = proprio.tcp_mat
        rot = rt.T @ obj_mat
        off = rt.T @ (obj_pos - proprio.tcp_pos)
        points = rot @ cloud.points_t  # (3, N): BLAS is far quicker on one wide product than on (N, 3) @ (3, 3)
        points += off[:, None]
        return {
            "points": np.clip(points.T, -BIG, BIG).astype(np.float32, order="C"),
            "point_scores": cloud.scores32.copy(),
        }

    def depth_image(self, depth: np.ndarray) -> np.ndarray:
        """(1, H, W) uint8 depth: ``depth_range`` mapped to 1..255, 0 where there is no reading."""
        lo, hi = self.cfg.depth_range
        scaled = 1.0 + 254.0 * np.clip((depth - lo) / (hi - lo), 0.0, 1.0)
        return np.where(depth > 0, scaled, 0.0).astype(np.uint8)[None]


@dataclass(frozen=True)
class PointSplat:
    """Where scored points land in an image: each in-view point's flat pixel index, its depth along
    the optical axis and its score, sorted by pixel and then by score (geometry only, no depth test)."""

    shape: tuple[int, int]  # (H, W)
    pixel: np.ndarray  # (M,) flat pixel index v * W + u
    z: np.ndarray  # (M,) depth along the optical axis
    scores: np.ndarray  # (M,)

    @classmethod
    def project(cls, points_world: np.ndarray, scores: np.ndarray, shape: tuple[int, int], cam_pos: np.ndarray,
                cam_mat: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> "PointSplat":
        """Project world points through a pinhole camera (``cam_mat`` columns: camera axes)."""
        h, w = shape
        local = (points_world - cam_pos) @ cam_mat  # camera frame: x right, y up, looking along -z
        z = -local[:, 2]
        front = z > 1e-6
        u = np.floor(fx * local[:, 0] / np.where(front, z, 1.0) + cx).astype(np.int64)
        v = np.floor(-fy * local[:, 1] / np.where(front, z, 1.0) + cy).astype(np.int64)
        ok = front & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        pixel, z, s = v[ok] * w + u[ok], z[ok], scores[ok]
        order = np.lexsort((s, pixel))
        return cls((h, w), pixel[order], z[order], s[order])

    def mask(self, depth: np.ndarray, tolerance: float = 0.015) -> np.ndarray:
        """(1, H, W) uint8: per pixel the highest score (0..255) of the points visible there, i.e.
        whose depth is within ``tolerance`` of the rendered ``depth`` (H, W)."""
        h, w = self.shape
        d = depth.reshape(-1)[self.pixel]
        vis = (d > 0) & (np.abs(d - self.z) <= tolerance)
        pixel, s = self.pixel[vis], self.scores[vis]
        best = np.ones(len(pixel), dtype=bool)  # the last point of each pixel holds its highest score
        best[:-1] = pixel[1:] != pixel[:-1]
        out = np.zeros(h * w, dtype=np.uint8)
        out[pixel[best]] = np.round(255.0 * np.clip(s[best], 0.0, 1.0))
        return out.reshape(1, h, w)


def project_scores(points_world: np.ndarray, scores: np.ndarray, depth: np.ndarray, cam_pos: np.ndarray,
                   cam_mat: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                   tolerance: float = 0.015) -> np.ndarray:
    """(1, H, W) uint8 affordance mask aligned with ``depth``: scored points splatted onto pixels.

    A point marks its pixel only if it is visible there (its depth within ``tolerance`` of the
    rendered depth), so the arm in front of the object hides the mask as it hides the object.
    Each pixel keeps the highest score that lands on it (0..255).
    """
    splat = PointSplat.project(points_world, scores, depth.shape, cam_pos, cam_mat, fx, fy, cx, cy)
    return splat.mask(depth, tolerance)


class ScoreProjector:
    """:func:`project_scores` for a view along an episode: the view's points are projected again
    only when the view, the object's pose or the camera (pose, intrinsics, image size) changed."""

    def __init__(self) -> None:
        self._view = None
        self._key: tuple | None = None
        self._splat: PointSplat | None = None

    def mask(self, view, obj_pos: np.ndarray, obj_mat: np.ndarray, depth: np.ndarray, cam_pos: np.ndarray,
             cam_mat: np.ndarray, intrinsics) -> np.ndarray:
        """The (1, H, W) affordance mask of ``view`` (object frame) for the object at ``obj_pos``, ``obj_mat``."""
        k = intrinsics
        key = (obj_pos.tobytes(), obj_mat.tobytes(), cam_pos.tobytes(), cam_mat.tobytes(), depth.shape,
               k.fx, k.fy, k.cx, k.cy)
        if view is not self._view or key != self._key:
            self._splat = PointSplat.project(object_to_world(view.points, obj_pos, obj_mat), view.scores,
                                             depth.shape, cam_pos, cam_mat, k.fx, k.fy, k.cx, k.cy)
            self._view, self._key = view, key
        return self._splat.mask(depth)


def read_proprio(scene, pads_touching: np.ndarray) -> Proprio:
    """The robot's own state from the scene (``pads_touching``: (2,) 0/1 per pad)."""
    d, site = scene.data, scene.tcp_site_id
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(scene.model, d, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
    return Proprio(
        tcp_pos=d.site_xpos[site].copy(), tcp_mat=d.site_xmat[site].reshape(3, 3).copy(),
        tcp_vel=vel[3:], yaw=scene.tcp_yaw(), gripper_width=scene.gripper.opening(d) / MAX_OPENING,
        pad_contacts=pads_touching, joint_pos=d.qpos[scene.arm_qpos_adr].copy(),
    )


class EnvObserver:
    """The observation step: robot state + tracked region (+ the depth image or the cloud) -> obs.

    Owns the observation's depth camera (rebound whenever the scene's model was rebuilt) and, with
    ``depth_noise``, draws D435-like noise (:mod:`openad_gym.perception.noise`) on its images
    from the generator it is given (the env's ``np_random``).
    """

    def __init__(self, cfg: ObservationConfig, table_centre: np.ndarray, depth_backend: str = "raycast",
                 depth_noise: bool = False) -> None:
        self.cfg = cfg
        self.builder = ObservationBuilder(cfg, table_centre)
        self.space = self.builder.space
        self.depth_backend = depth_backend
        self.depth_noise = bool(depth_noise)
        self._camera = None
        self._camera_model = None
        self._projector = ScoreProjector()
        self._cloud: tuple[object, ScoredCloud] | None = None

    def observe(self, scene, pads_touching: np.ndarray, obj_pos: np.ndarray, obj_mat: np.ndarray,
                centre_local: np.ndarray, goal_embedding: np.ndarray | None, view, region: RegionSummary,
                rng: np.random.Generator | None = None) -> dict[str, np.ndarray]:
        proprio = read_proprio(scene, pads_touching)
        obs = self.builder.state(proprio, region, obj_pos, obj_mat, centre_local, goal_embedding)
        mode = self.cfg.obs_mode
        if mode == "pointcloud":
            obs.update(self.builder.pointcloud(proprio, self._scored_cloud(view), obj_pos, obj_mat))
        elif mode == "depth":
            frame = self.capture(scene)
            depth = frame.depth
            if self.depth_noise:
                depth = apply_depth_noise(depth, rng if rng is not None else np.random.default_rng())
            obs["depth"] = self.builder.depth_image(depth)
            obs["affordance_mask"] = self._projector.mask(view, obj_pos, obj_mat, depth, frame.cam_pos,
                                                          frame.cam_mat, frame.intrinsics)
        return obs

    def _scored_cloud(self, view) -> ScoredCloud:
        """The :class:`ScoredCloud` of ``view`` (made again only when the view changed)."""
        if self._cloud is None or self._cloud[0] is not view:
            self._cloud = (view, ScoredCloud.of(view.points, view.scores))
        return self._cloud[1]

    def capture(self, scene):
        """A frame of the observation's depth camera (at ``image_size``)."""
        if self._camera_model is not scene.model:
            self.close()
            from openad_gym.perception.camera import make_depth_camera

            self._camera = make_depth_camera(scene.model, scene.camera_name, self.cfg.image_width,
                                             self.cfg.image_height, self.depth_backend)
            self._camera_model = scene.model
        return self._camera.capture(scene.data)

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()
            self._camera = None
            self._camera_model = None
