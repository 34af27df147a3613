"""What the robot perceives of the goal at reset: depth -> object cloud -> goal scores -> mask.

Pipeline (design.md section 2): capture a depth frame with the per-pixel geom ids, back-project
the object's pixels to world points (the crop by segmentation), score every object pixel for
the goal (the detector on the camera's cloud, or the ground-truth labelling function for the
``oracle`` ablation), pick ``num_points`` of them by deterministic farthest point sampling for the
observation, and estimate per-pixel surface normals from the depth image (oriented toward the
camera). Points and normals are kept in the **object frame**, so the env can track them while the
object moves and re-perceive only after it moved more than a threshold.

Label set (``label_set``): the detector is a softmax over a label set, so the goal's score
depends on what it competes with.

- ``"goal+none"`` (default): ``[goal, "none"]``. The goal competes only with background; a
  synonym the detector never saw is not beaten by its own training word (e.g. ``grab`` vs
  ``grasp``).
- ``"goal+train+none"``: the goal, the 18 training labels (minus an exact repeat of the goal) and
  ``none``, as OpenAD evaluates. Sharper borders between neighbouring affordances, but a synonym
  loses its points to the training word it stands for.

A point is in the predicted region when the goal wins the argmax (OpenAD's rule); its score is
the goal's probability. ``bench/bench_mask_quality.py`` measures both label sets. Measured with an
early detector checkpoint (step 200 of its training run), 200 resets each, IoU of the predicted
region with the ground truth on the object's pixels, mean over episodes / pooled over all pixels:
training labels 0.34 / 0.38 (``goal+none``) vs 0.34 / 0.48 (``goal+train+none``); synonyms
0.23 / 0.28 vs 0.0002 / 0.0005: with the training words in the set, a synonym loses its points to
its own training word. Hence the default ``goal+none`` (rerun the bench on the shipped model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openad_gym.envs.success import REGION_THRESHOLD, world_to_object
from openad_gym.objects.base import ObjectInstance
from openad_gym.perception.camera import DepthFrame
from openad_gym.perception.pointcloud import depth_to_points
from openad_gym.perception.sampling import sample_indices
from openad_gym.vocabulary import AFFORDANCES, NONE_LABEL, TRAIN_LABELS

PERCEPTION_MODES = ("detector", "oracle")
MIN_VIEW_PIXELS = 16  # fewer object pixels than this is no view (the detector needs >= 16 points)
LABEL_SETS = ("goal+none", "goal+train+none")


def goal_label_set(goal: str, label_set: str) -> list[str]:
    """The detector's labels for ``goal``; the goal is always index 0."""
    if label_set == "goal+none":
        return [goal, NONE_LABEL] if goal != NONE_LABEL else [goal]
    if label_set == "goal+train+none":
        return [goal] + [lab for lab in TRAIN_LABELS if lab != goal]
    raise ValueError(f"unknown label_set {label_set!r}; use one of {LABEL_SETS}")


@dataclass
class AffordanceView:
    """One perception result, in the object frame of the pose it was taken at."""

    points: np.ndarray  # (N, 3) sampled cloud, object frame
    scores: np.ndarray  # (N,) goal score in [0, 1]
    in_region: np.ndarray  # (N,) bool, the predicted goal region
    normals: np.ndarray  # (N, 3) estimated normals, object frame
    pixel_index: np.ndarray  # (P,) flat indices of every object pixel of the frame
    pixel_scores: np.ndarray  # (P,) goal score per object pixel
    pixel_in_region: np.ndarray  # (P,) bool
    pixel_points: np.ndarray  # (P, 3) object frame
    obj_pos: np.ndarray  # object pose when perceived
    obj_mat: np.ndarray
    resampled: bool  # fewer object pixels than num_points (some repeated)
    visible: bool  # the camera saw the object at all

    @property
    def num_pixels(self) -> int:
        return int(len(self.pixel_index))


def estimate_normals(frame: DepthFrame, pixel_index: np.ndarray, on_object: np.ndarray) -> np.ndarray:
    """World-frame unit normals at ``pixel_index`` from the depth image, facing the camera.

    Tangents by differences to the row and column neighbours, central where both neighbours are
    on the object, one-sided otherwise; a pixel with no usable neighbour faces the camera.
    """
    h, w = frame.depth.shape
    pts, _ = depth_to_points(frame.depth, frame.intrinsics, valid_only=False)  # camera frame
    pts = pts.reshape(h, w, 3)
    obj = on_object.reshape(h, w)
    r, c = np.divmod(pixel_index, w)

    def tangent(dr: int, dc: int) -> tuple[np.ndarray, np.ndarray]:
        rp, cp = np.clip(r + dr, 0, h - 1), np.clip(c + dc, 0, w - 1)
        rm, cm = np.clip(r - dr, 0, h - 1), np.clip(c - dc, 0, w - 1)
        okp = obj[rp, cp] & ((rp != r) | (cp != c))
        okm = obj[rm, cm] & ((rm != r) | (cm != c))
        hi = np.where(okp[:, None], pts[rp, cp], pts[r, c])
        lo = np.where(okm[:, None], pts[rm, cm], pts[r, c])
        return hi - lo, okp | okm

    tu, oku = tangent(0, 1)
    tv, okv = tangent(1, 0)
    n = np.cross(tv, tu)
    centre = pts[r, c]
    flip = np.einsum("ij,ij->i", n, centre) > 0  # must face the camera: n . (0 - p) > 0
    n[flip] *= -1
    norm = np.linalg.norm(n, axis=1)
    good = oku & okv & (norm > 1e-12)
    n = np.where(good[:, None], n / np.maximum(norm, 1e-12)[:, None], 0.0)
    toward = -centre / np.maximum(np.linalg.norm(centre, axis=1, keepdims=True), 1e-12)
    n = np.where(good[:, None], n, toward)
    return n @ frame.cam_mat.T  # camera -> world (directions)


class AffordancePerceiver:
    """Runs the perception pipeline for one goal on one depth frame."""

    def __init__(self, mode: str = "detector", detector=None, label_set: str = "goal+none",
                 num_points: int = 2048) -> None:
        if mode not in PERCEPTION_MODES:
            raise ValueError(f"unknown perception {mode!r}; use one of {PERCEPTION_MODES}")
        if label_set not in LABEL_SETS:
            raise ValueError(f"unknown label_set {label_set!r}; use one of {LABEL_SETS}")
        if mode == "detector" and detector is None:
            raise ValueError("perception='detector' needs a detector (AffordanceDetector)")
        self.mode = mode
        self.detector = detector
        self.label_set = label_set
        self.num_points = int(num_points)

    def perceive(self, frame: DepthFrame, object_geoms: list[int], obj: ObjectInstance, obj_pos: np.ndarray,
                 obj_mat: np.ndarray, goal: str, affordance: str) -> AffordanceView:
        """Score the object's pixels of ``frame`` for ``goal`` (``affordance`` only for the oracle)."""
        on_object = frame.mask_of(np.asarray(object_geoms)).reshape(-1)
        pix = np.flatnonzero(on_object)
        if len(pix) < MIN_VIEW_PIXELS:  # object (nearly) out of view: an empty view; the env reports it
            return self._empty(obj_pos, obj_mat)
        flat = frame.depth.reshape(-1).astype(np.float64)
        cam_pts = frame.intrinsics.pixel_rays()[pix] * flat[pix, None]
        world = cam_pts @ frame.cam_mat.T + frame.cam_pos
        local = world_to_object(world, obj_pos, obj_mat)
        normals = estimate_normals(frame, pix, on_object) @ obj_mat  # world -> object frame
        scores, in_region = self._score(world, local, obj, goal, affordance)
        idx, resampled = sample_indices(world, self.num_points, rng=np.random.default_rng(0))
        return AffordanceView(
            points=local[idx], scores=scores[idx], in_region=in_region[idx], normals=normals[idx],
            pixel_index=pix, pixel_scores=scores, pixel_in_region=in_region, pixel_points=local,
            obj_pos=np.array(obj_pos), obj_mat=np.array(obj_mat), resampled=resampled, visible=True,
        )

    def _score(self, world: np.ndarray, local: np.ndarray, obj: ObjectInstance, goal: str,
               affordance: str) -> tuple[np.ndarray, np.ndarray]:
        if self.mode == "oracle":
            s = obj.soft_labels(local, obj.normals_at(local))[:, AFFORDANCES.index(affordance)]
            return s, s >= REGION_THRESHOLD
        labels = goal_label_set(goal, self.label_set)
        probs = np.asarray(self.detector.predict(world.astype(np.float32), labels), dtype=np.float64)
        return probs[:, 0], probs.argmax(axis=1) == 0

    def _empty(self, obj_pos: np.ndarray, obj_mat: np.ndarray) -> AffordanceView:
        n = self.num_points
        z = np.zeros((n, 3))
        return AffordanceView(
            points=z, scores=np.zeros(n), in_region=np.zeros(n, bool), normals=np.tile([0.0, 0.0, 1.0], (n, 1)),
            pixel_index=np.zeros(0, np.int64), pixel_scores=np.zeros(0), pixel_in_region=np.zeros(0, bool),
            pixel_points=np.zeros((0, 3)), obj_pos=np.array(obj_pos), obj_mat=np.array(obj_mat),
            resampled=True, visible=False,
        )


def moved_since(view: AffordanceView, obj_pos: np.ndarray, obj_mat: np.ndarray, distance: float,
                angle: float) -> bool:
    """True when the object moved more than ``distance`` m or turned more than ``angle`` rad."""
    d = obj_pos - view.obj_pos
    if d @ d > distance * distance:
        return True
    cos = (float(np.einsum("ij,ij->", view.obj_mat, obj_mat)) - 1.0) / 2.0  # trace(R0^T R)
    return cos < np.cos(angle)


def ground_truth_in_region(view: AffordanceView, obj: ObjectInstance, affordance: str) -> np.ndarray:
    """Ground-truth region membership of the view's object pixels (for mask-quality IoU)."""
    if view.num_pixels == 0:
        return np.zeros(0, dtype=bool)
    pts = view.pixel_points
    return obj.soft_labels(pts, obj.normals_at(pts))[:, AFFORDANCES.index(affordance)] >= REGION_THRESHOLD


