"""The perception step: a depth frame of the object and a goal in, an :class:`AffordanceView` out.

Pipeline (docs/architecture.md): the zoomed depth frame comes with the per-pixel geom ids; the
object's pixels are back-projected to points (the crop by segmentation). Then, cheapest first:

1. **Reject early.** A goal no finger can reach, or one whose ground-truth region the camera
   sees fewer than ``MIN_VISIBLE_GOAL_PIXELS`` pixels of, makes the drawn episode unobservable.
   The ground truth is labelled once per pixel for that check (the object library's labelling
   function); the detector is not run for a draw that is rejected.
2. **Sample once.** Farthest point sampling picks the points to score: ``num_points`` for the
   oracle, and for the detector as many as its network takes (``model.cfg.npoints``, or
   ``num_points`` if more), whose first ``num_points`` (FPS order: a ``num_points`` FPS sample
   themselves) are the observation's cloud.
3. **Score exactly those points**: the detector on their world coordinates (when the cloud is
   larger than the network's input, the network takes its first ``npoints``, an FPS sample
   themselves, and the rest take their nearest scored point's probabilities), or, for the
   ``oracle`` ablation, the ground-truth labels of step 1 (no second labelling).
4. Normals from the depth image at the kept points only (oriented toward the camera).

Points and normals are kept in the **object frame**, so the env can track them while the object
moves and re-perceive only after it moved more than a threshold. Per-pixel scores
(:attr:`AffordanceView.pixel_scores`, for mask-quality benches) are filled in on demand, from
the nearest scored point, never on the reset path.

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

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from openad_gym.envs.success import REGION_THRESHOLD, goal_scores
from openad_gym.objects.base import ObjectInstance
from openad_gym.perception.camera import DepthFrame
from openad_gym.perception.pointcloud import depth_to_points
from openad_gym.perception.sampling import farthest_point_sample, nearest_indices, sample_indices
from openad_gym.transforms import camera_to_world, world_to_object
from openad_gym.vocabulary import NONE_LABEL, TRAIN_LABELS

PERCEPTION_MODES = ("detector", "oracle")
MIN_VIEW_PIXELS = 16  # fewer object pixels than this is no view (the detector needs >= 16 points)
MIN_VISIBLE_GOAL_PIXELS = 8  # ground-truth goal pixels the reset view must hold (zoomed 96 x 96 view)
LABEL_SETS = ("goal+none", "goal+train+none")


def goal_label_set(goal: str, label_set: str) -> list[str]:
    """The detector's labels for ``goal``; the goal is always index 0."""
    if label_set == "goal+none":
        return [goal, NONE_LABEL] if goal != NONE_LABEL else [goal]
    if label_set == "goal+train+none":
        return [goal] + [lab for lab in TRAIN_LABELS if lab != goal]
    raise ValueError(f"unknown label_set {label_set!r}; use one of {LABEL_SETS}")


@dataclass(frozen=True)
class PerceptionFrame:
    """What the camera gave: a depth frame with geom ids, and which geoms and pose are the object's."""

    depth: DepthFrame
    object_geoms: np.ndarray  # geom ids of the object
    obj_pos: np.ndarray  # object pose at the capture
    obj_mat: np.ndarray


@dataclass(frozen=True)
class PerceptionGoal:
    """What to look for: the goal phrase (all the detector gets), and for the ground truth the
    affordance and the object instance; ``reachable``: some finger can reach the region."""

    phrase: str
    affordance: str
    obj: ObjectInstance
    reachable: bool = True


@dataclass
class AffordanceView:
    """One perception result, in the object frame of the pose it was taken at."""

    points: np.ndarray  # (N, 3) sampled cloud, object frame
    scores: np.ndarray  # (N,) goal score in [0, 1]
    in_region: np.ndarray  # (N,) bool, the predicted goal region
    normals: np.ndarray  # (N, 3) estimated normals, object frame
    pixel_index: np.ndarray  # (P,) flat indices of every object pixel of the frame
    pixel_points: np.ndarray  # (P, 3) object frame
    obj_pos: np.ndarray  # object pose when perceived
    obj_mat: np.ndarray
    resampled: bool  # fewer object pixels than num_points (some repeated)
    visible: bool  # the camera saw the object at all
    affordance: str = ""  # the affordance of the ground truth below
    truth_scores: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (P,) ground-truth score per pixel
    observable: bool = False  # reachable, and the camera sees >= MIN_VISIBLE_GOAL_PIXELS of the true region
    scored: bool = True  # False: rejected before scoring (points/scores hold nothing)
    oracle: bool = False  # scores are the ground truth
    scored_points: np.ndarray | None = None  # (M, 3) every scored point (M >= N, the first N are ``points``)
    scored_scores: np.ndarray | None = None
    scored_in_region: np.ndarray | None = None

    @property
    def num_pixels(self) -> int:
        return int(len(self.pixel_index))

    @property
    def truth_in_region(self) -> np.ndarray:
        """(P,) bool: the object pixels in the ground-truth goal region."""
        return self.truth_scores >= REGION_THRESHOLD

    @property
    def visible_goal_pixels(self) -> int:
        return int(np.count_nonzero(self.truth_in_region))

    @cached_property
    def _pixel_pick(self) -> np.ndarray:
        """For each object pixel, the scored point nearest to it (on demand, never at reset)."""
        pts = self.points if self.scored_points is None else self.scored_points
        return nearest_indices(pts, self.pixel_points)

    @property
    def pixel_scores(self) -> np.ndarray:
        """(P,) goal score per object pixel: the ground truth's for the oracle, else the nearest
        scored point's (for mask-quality benches and tests)."""
        if self.oracle:
            return self.truth_scores
        if self.num_pixels == 0:
            return np.zeros(0)
        s = self.scores if self.scored_scores is None else self.scored_scores
        return s[self._pixel_pick]

    @property
    def pixel_in_region(self) -> np.ndarray:
        """(P,) bool, the predicted region per object pixel (see :attr:`pixel_scores`)."""
        if self.oracle:
            return self.truth_in_region
        if self.num_pixels == 0:
            return np.zeros(0, dtype=bool)
        r = self.in_region if self.scored_in_region is None else self.scored_in_region
        return r[self._pixel_pick]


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


@dataclass(frozen=True)
class ScoreRequest:
    """What the detector is asked for one view: ``points`` (M, 3) float32, world frame, in FPS
    order (exactly the network's input), scored over ``labels`` (the goal first)."""

    points: np.ndarray
    labels: tuple[str, ...]


@dataclass(frozen=True)
class _Unscored:
    """A sampled view waiting for its scores (object frame, FPS order)."""

    points: np.ndarray  # (M', 3) world: every sampled point, M' >= M
    local: np.ndarray  # (M', 3) the same points in the object frame
    normals: np.ndarray  # (num_points, 3) object frame
    resampled: bool
    common: dict


@dataclass(frozen=True)
class PendingView:
    """The perception step stopped before the detector (:meth:`AffordancePerceiver.prepare`):
    either a finished ``view`` (no ``request``), or a ``request`` to score first."""

    view: AffordanceView | None
    request: ScoreRequest | None = None
    part: _Unscored | None = None

    @property
    def observable(self) -> bool:
        """Whether the goal is observable (decided before any scoring)."""
        return bool(self.view.observable if self.view is not None else self.part.common["observable"])


class AffordancePerceiver:
    """The perception step for one goal on one depth frame (see the module doc)."""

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
        net = getattr(getattr(getattr(detector, "model", None), "cfg", None), "npoints", None)
        self.net_points = int(net) if mode == "detector" and isinstance(net, int) else None
        self.score_points = max(self.num_points, self.net_points) if self.net_points else self.num_points

    def perceive(self, frame: PerceptionFrame, goal: PerceptionGoal, must_score: bool = True) -> AffordanceView:
        """The view of ``goal`` in ``frame``. Without ``must_score`` an unobservable goal is
        rejected before the detector runs (``view.scored`` is False, ``view.observable`` False).
        (:meth:`prepare`, the detector on its request, then :meth:`finish`.)"""
        return self.finish(self.prepare(frame, goal, must_score))

    def prepare(self, frame: PerceptionFrame, goal: PerceptionGoal, must_score: bool = True) -> PendingView:
        """Everything of :meth:`perceive` before the detector: rejection, labelling, the one
        sample, normals. Its ``request`` (None when nothing is left to score: rejected, no view,
        or the oracle) is what :meth:`finish` needs the detector's probabilities of."""
        pos, mat = frame.obj_pos, frame.obj_mat
        if not goal.reachable and not must_score:
            return PendingView(self._empty(pos, mat, goal.affordance, scored=False))
        depth = frame.depth
        on_object = depth.mask_of(frame.object_geoms).reshape(-1)
        pix = np.flatnonzero(on_object)
        if len(pix) < MIN_VIEW_PIXELS:  # object (nearly) out of view: an empty view; the env reports it
            return PendingView(self._empty(pos, mat, goal.affordance, scored=True))
        flat = depth.depth.reshape(-1).astype(np.float64)
        world = camera_to_world(depth.intrinsics.pixel_rays()[pix] * flat[pix, None], depth.cam_pos, depth.cam_mat)
        local = world_to_object(world, pos, mat)
        obj = goal.obj
        truth = goal_scores(obj, goal.affordance, local)
        observable = goal.reachable and int(np.count_nonzero(truth >= REGION_THRESHOLD)) >= MIN_VISIBLE_GOAL_PIXELS
        common = dict(pixel_index=pix, pixel_points=local, obj_pos=np.array(pos), obj_mat=np.array(mat),
                      visible=True, affordance=goal.affordance, truth_scores=truth, observable=observable,
                      oracle=self.mode == "oracle")
        if not observable and not must_score:
            n = self.num_points
            return PendingView(AffordanceView(points=np.zeros((n, 3)), scores=np.zeros(n),
                                              in_region=np.zeros(n, bool), normals=np.zeros((n, 3)),
                                              resampled=False, scored=False, **common))
        idx, resampled = self._sample(world)
        keep = idx[: self.num_points]
        normals = estimate_normals(depth, pix[keep], on_object) @ mat  # world -> object frame
        if self.mode == "oracle":
            scores = truth[keep]
            return PendingView(AffordanceView(points=local[keep], scores=scores, in_region=scores >= REGION_THRESHOLD,
                                              normals=normals, resampled=resampled, scored=True, **common))
        points = world[idx]
        net = points if not self.net_points or len(points) <= self.net_points else points[: self.net_points]
        request = ScoreRequest(net.astype(np.float32), tuple(goal_label_set(goal.phrase, self.label_set)))
        return PendingView(None, request, _Unscored(points, local[idx], normals, resampled, common))

    def finish(self, pending: PendingView, probs: np.ndarray | None = None) -> AffordanceView:
        """The view of a :meth:`prepare` result; ``probs``: the detector's (M, m) probabilities of
        its ``request`` (scored here, alone, when None; a batched vector env passes them)."""
        if pending.request is None:
            return pending.view
        req, part = pending.request, pending.part
        if probs is None:
            probs = self.detector.predict(req.points, list(req.labels))
        probs = self._expand(part.points, np.asarray(probs, dtype=np.float64))
        all_scores, all_in = probs[:, 0], probs.argmax(axis=1) == 0
        n = self.num_points
        extra = {}
        if len(part.points) > n:
            extra = dict(scored_points=part.local, scored_scores=all_scores, scored_in_region=all_in)
        return AffordanceView(points=part.local[:n], scores=all_scores[:n], in_region=all_in[:n], normals=part.normals,
                              resampled=part.resampled, scored=True, **part.common, **extra)

    def _expand(self, points: np.ndarray, head: np.ndarray) -> np.ndarray:
        """Probabilities of all ``points`` (FPS order) from those of the network's input (their
        first ``net_points``): points past those take their nearest scored point's, so nothing is
        sampled twice."""
        n = len(head)
        if len(points) == n:
            return head
        return np.concatenate([head, head[nearest_indices(points[:n], points[n:])]])

    def _sample(self, world: np.ndarray) -> tuple[np.ndarray, bool]:
        """Indices of the points to score, in FPS order (the first ``num_points`` are the cloud)."""
        total = len(world)
        if total < self.num_points:  # every pixel once (raster order), then random repeats
            idx, resampled = sample_indices(world, self.num_points, rng=np.random.default_rng(0))
            if self.net_points and total > self.net_points:
                # The network scores only the first net_points: make them an FPS sample of all
                # pixels, not the top rows of the image; the rest follow once, then the repeats.
                first = farthest_point_sample(world, self.net_points)
                rest = np.setdiff1d(np.arange(total), first, assume_unique=True)
                idx = np.concatenate([first, rest, idx[total:]])
            return idx, resampled
        if self.score_points == self.num_points:
            return sample_indices(world, self.num_points, rng=np.random.default_rng(0))
        return farthest_point_sample(world, min(self.score_points, total)), False

    def _empty(self, obj_pos: np.ndarray, obj_mat: np.ndarray, affordance: str, scored: bool) -> AffordanceView:
        n = self.num_points
        return AffordanceView(
            points=np.zeros((n, 3)), scores=np.zeros(n), in_region=np.zeros(n, bool),
            normals=np.tile([0.0, 0.0, 1.0], (n, 1)), pixel_index=np.zeros(0, np.int64),
            pixel_points=np.zeros((0, 3)), obj_pos=np.array(obj_pos), obj_mat=np.array(obj_mat),
            resampled=True, visible=False, affordance=affordance, scored=scored, oracle=self.mode == "oracle",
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
    """Ground-truth region membership of the view's object pixels (for mask-quality IoU); the
    view's own labels when it was labelled for ``affordance`` (no second labelling)."""
    if view.num_pixels == 0:
        return np.zeros(0, dtype=bool)
    if view.affordance == affordance and len(view.truth_scores) == view.num_pixels:
        return view.truth_in_region
    pts = view.pixel_points
    return goal_scores(obj, affordance, pts) >= REGION_THRESHOLD
