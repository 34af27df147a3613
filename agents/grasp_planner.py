"""Top-down grasp and touch planning on a scored point cloud (the env's perceived cloud).

Given the object's cloud in world coordinates and each point's goal score (from the detector,
or the ground truth for the oracle ablation), choose where a two-finger gripper pointing
straight down should go:

- :func:`plan_grasp`: a centre, a yaw and a height such that the part between the pads fits the
  stroke, nothing blocks the fingers on the way down, and the points each pad will meet are in
  the predicted region. Candidates are region points x yaws x heights; the best feasible one wins.
- :func:`plan_touch`: a region point with a clear way in along its normal (the one touch planner
  on a perceived cloud; ``envs/scripted.py: plan_ground_truth_touch`` is the ground-truth
  solvability check's, which also plans the gripper's collision-free path).

Gripper geometry (``assets/gripper.xml``): the fingers close along the tool y axis, which at yaw
``t`` is world ``(-sin t, cos t, 0)`` (:func:`openad_gym.transforms.closing_axis`); the pads are 2.2 cm wide (tool x), 3.5 cm tall, centred
on the tool centre; fully open they stand 8.5 cm apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openad_gym.transforms import closing_axis


@dataclass(frozen=True)
class GripperGeometry:
    """The few gripper dimensions planning needs (m)."""

    max_opening: float = 0.085
    pad_half_width: float = 0.011     # along tool x
    pad_half_height: float = 0.0175   # along the tool axis (vertical here)
    finger_thickness: float = 0.015   # pad + finger link, outside the inner face
    clearance: float = 0.004          # extra room kept around the fingers


@dataclass(frozen=True)
class GraspPlan:
    """A top-down grasp: tool-centre position (world), yaw (rad), width of the part, score."""

    centre: np.ndarray
    yaw: float
    width: float
    region_score: float
    feasible: bool




def _candidates(points: np.ndarray, scores: np.ndarray, limit: int, rng: np.random.Generator) -> np.ndarray:
    region = np.flatnonzero(scores >= 0.5)
    if len(region) < 3:
        region = np.argsort(-scores)[: max(3, min(16, len(scores)))]
    if len(region) > limit:
        region = rng.choice(region, limit, replace=False)
    return points[region]


def evaluate_grasp(points: np.ndarray, scores: np.ndarray, centre: np.ndarray, yaw: float,
                   table_z: float, geom: GripperGeometry = GripperGeometry()) -> GraspPlan:
    """How good a top-down grasp at ``centre`` (tool-centre position) and ``yaw`` would be."""
    u = closing_axis(yaw)
    v = np.array([u[1], -u[0], 0.0])
    rel = points - centre
    s, t, dz = rel @ u, rel @ v, rel[:, 2]
    half_open = geom.max_opening / 2
    in_width = np.abs(t) < geom.pad_half_width + geom.clearance
    pad_band = np.abs(dz) < geom.pad_half_height
    squeezed = in_width & pad_band & (np.abs(s) < half_open - geom.clearance)
    # the fingers come down outside the squeezed part: nothing may stand there above the pad tips
    finger_band = (np.abs(s) >= half_open - geom.clearance) & (np.abs(s) <= half_open + geom.finger_thickness)
    blockers = in_width & finger_band & (dz > -geom.pad_half_height - geom.clearance)
    low_ok = centre[2] - geom.pad_half_height > table_z + 0.004
    if squeezed.sum() < 3 or blockers.sum() > 1 or not low_ok:
        return GraspPlan(centre, yaw, 0.0, 0.0, False)
    s_in = s[squeezed]
    lo, hi = float(s_in.min()), float(s_in.max())
    width = hi - lo
    near_lo = squeezed & (s <= lo + 0.006)
    near_hi = squeezed & (s >= hi - 0.006)
    region_score = float(min(np.mean(scores[near_lo] >= 0.5), np.mean(scores[near_hi] >= 0.5)))
    centred = centre + u * (lo + hi) / 2  # the coupled fingers centre the part between them
    fits = width < geom.max_opening - 2 * geom.clearance
    return GraspPlan(centred, yaw, width, region_score, bool(fits))


def complete_by_symmetry(points: np.ndarray, scores: np.ndarray, centre: np.ndarray,
                         view_dir: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cloud plus its mirror image through the vertical plane across the view at ``centre``.

    One camera sees only the front of an object; planning on the front alone sends the far
    finger through the unseen back. Most table-top objects are near-symmetric front to back,
    so the mirror image stands in for the back (with the scores of the points it mirrors).
    """
    v = np.array([view_dir[0], view_dir[1], 0.0])
    v /= np.linalg.norm(v) or 1.0
    depth = (points - centre) @ v
    mirrored = points - 2.0 * np.outer(depth, v)
    return np.concatenate([points, mirrored]), np.concatenate([scores, scores])


def plan_grasp(points: np.ndarray, scores: np.ndarray, table_z: float, yaws: np.ndarray,
               max_candidates: int = 48, seed: int = 0, n_seen: int | None = None,
               geom: GripperGeometry = GripperGeometry(), exclude: list[np.ndarray] | None = None,
               exclusion: float = 0.02) -> GraspPlan:
    """The best top-down grasp on the region of a scored cloud (world frame), over ``yaws``.

    Grasp centres are drawn from the first ``n_seen`` points (the ones the camera saw; the rest,
    e.g. a mirrored back, only count as obstacles and as part width). Centres within
    ``exclusion`` (m, horizontally) of a point of ``exclude`` (grasps already tried) are skipped.
    """
    points = np.asarray(points, dtype=float)
    scores = np.asarray(scores, dtype=float)
    n_seen = len(points) if n_seen is None else n_seen
    rng = np.random.default_rng(seed)
    best: GraspPlan | None = None
    best_key = (-1.0,)
    tried = np.asarray(exclude, dtype=float).reshape(-1, 3) if exclude else np.zeros((0, 3))
    for c in _candidates(points[:n_seen], scores[:n_seen], max_candidates, rng):
        if len(tried) and np.min(np.linalg.norm(tried[:, :2] - c[:2], axis=1)) < exclusion:
            continue
        column = np.linalg.norm(points[:, :2] - c[:2], axis=1) < 0.015
        top = float(points[column, 2].max()) if column.any() else float(c[2])
        for depth in (0.012, 0.024):
            z = max(top - depth, table_z + geom.pad_half_height + 0.006)
            for yaw in yaws:
                plan = evaluate_grasp(points, scores, np.array([c[0], c[1], z]), float(yaw), table_z, geom)
                if not plan.feasible:
                    continue
                # region contacts first, then a snug part (less sliding when closing), then height
                key = (plan.region_score, -abs(plan.width - 0.03), z)
                if key > best_key:
                    best, best_key = plan, key
    if best is None:  # nothing feasible: go for the best region point itself
        c = points[int(np.argmax(scores))]
        return GraspPlan(np.array([c[0], c[1], max(c[2] - 0.012, table_z + 0.024)]), float(yaws[0]), 0.0, 0.0, False)
    return best


def plan_touch(points: np.ndarray, scores: np.ndarray, normals: np.ndarray | None = None,
               max_candidates: int = 64, radius: float = 0.015, reach: float = 0.10,
               seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A region point to touch and the direction to come from (its outward normal).

    Best first: nothing of the object in the way along the normal (a ``radius`` cylinder out to
    ``reach``), a normal that does not face down (the tool comes from above or the side), a high
    score, close to the region's centroid. Without normals every point is approached from above.
    """
    points = np.asarray(points, dtype=float)
    scores = np.asarray(scores, dtype=float)
    up = np.array([0.0, 0.0, 1.0])
    normals = np.tile(up, (len(points), 1)) if normals is None else np.asarray(normals, dtype=float)
    region = np.flatnonzero(scores >= 0.5)
    if len(region) < 3:
        region = np.argsort(-scores)[: max(3, min(16, len(scores)))]
    centroid = np.average(points[region], axis=0, weights=np.maximum(scores[region], 1e-6))
    rng = np.random.default_rng(seed)
    if len(region) > max_candidates:
        region = rng.choice(region, max_candidates, replace=False)
    best_key, best = None, (points[region[0]], up)
    for i in region:
        p, n = points[i], normals[i] / (np.linalg.norm(normals[i]) or 1.0)
        if n[2] < -0.3:  # facing down: come from the side instead
            n = np.array([n[0], n[1], 0.0]) / (np.linalg.norm(n[:2]) or 1.0)
        rel = points - p
        along = rel @ n
        perp = np.linalg.norm(rel - np.outer(along, n), axis=1)
        clear = not np.any((along > 0.008) & (along < reach) & (perp < radius))
        key = (clear, n[2] > -0.3, round(float(scores[i]), 1), -float(np.linalg.norm(p - centroid)))
        if best_key is None or key > best_key:
            best_key, best = key, (p, n)
    return best
