"""The ground-truth goal region of the episode's object, for dense rewards and scripted policies.

Surface points sampled on the object (object frame), scored by the one labelling function; the
ones at or above the region threshold make the region. Points of the faces resting on the table
(low and facing down, out of the gripper's reach) are left out. The policy never sees this.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openad_gym.envs.success import REGION_THRESHOLD, goal_scores
from openad_gym.transforms import object_to_world
from openad_gym.objects.base import ObjectInstance

MAX_POINTS = 192
"""At most this many region points are kept (evenly spread over the sampled ones)."""

UNDERSIDE_Z = 0.004
"""Object-frame height (m) under which a surface point counts as resting on the table."""


@dataclass
class GroundTruthRegion:
    """Points (object frame) of the goal region with their outward normals and scores."""

    points: np.ndarray  # (M, 3)
    normals: np.ndarray  # (M, 3)
    scores: np.ndarray  # (M,)
    outside: np.ndarray  # (L, 3) usable surface points outside the region (for its borders)
    outside_normals: np.ndarray  # (L, 3)

    @classmethod
    def build(cls, obj: ObjectInstance, affordance: str, rng: np.random.Generator,
              n_samples: int = 512) -> "GroundTruthRegion":
        """Sample the object's surface and keep the goal region (the best-scored points if it is tiny)."""
        if affordance not in obj.affordances:
            raise ValueError(f"{obj.category} has no affordance {affordance!r}; it has {obj.affordances}")
        pts, nrm = obj.sample_surface(n_samples, rng)
        scores = goal_scores(obj, affordance, pts, nrm)
        usable = (pts[:, 2] > UNDERSIDE_Z) | (nrm[:, 2] > -0.5)  # not the face resting on the table
        keep = usable & (scores >= REGION_THRESHOLD)
        if keep.sum() < 4:  # a sliver of a region: fall back to its best usable points
            order = np.argsort(-np.where(usable, scores, -1.0))
            keep = np.zeros(len(pts), dtype=bool)
            keep[order[:8]] = True
        keep = np.flatnonzero(keep)
        if len(keep) > MAX_POINTS:  # an even subset: the per-step distance stays cheap
            keep = keep[np.linspace(0, len(keep) - 1, MAX_POINTS).round().astype(int)]
        out = np.flatnonzero(usable & (scores < REGION_THRESHOLD))
        return cls(points=pts[keep], normals=nrm[keep], scores=scores[keep], outside=pts[out],
                   outside_normals=nrm[out])

    def interior_depth(self, cap: float = 0.05) -> np.ndarray:
        """(M,) distance from each region point to the region's border, capped at ``cap``.

        The border is the nearest outside point on the same side of the surface (normals less
        than ~70 degrees apart), so the far side of a thin wall does not count as a border.
        """
        if len(self.outside) == 0:
            return np.full(len(self.points), cap)
        d2 = ((self.points[:, None, :] - self.outside[None, :, :]) ** 2).sum(-1)
        same_side = self.normals @ self.outside_normals.T > 0.3
        d2 = np.where(same_side, d2, np.inf)
        return np.minimum(np.sqrt(d2.min(axis=1)), cap)

    def distance(self, point_obj: np.ndarray) -> float:
        """Distance (m) from an object-frame point to the nearest region point."""
        d = self.points - point_obj
        return float(np.sqrt(np.min(np.einsum("ij,ij->i", d, d))))

    def distance_many(self, points_obj: np.ndarray) -> float:
        """Smallest distance (m) from any of some object-frame points (K, 3) to the region."""
        d = self.points[:, None, :] - points_obj
        return float(np.sqrt(np.einsum("ijk,ijk->ij", d, d).min()))

    def nearest(self, point_obj: np.ndarray) -> int:
        """Index of the region point nearest to an object-frame point."""
        d = self.points - point_obj
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def world(self, obj_pos: np.ndarray, obj_mat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Region points and normals in the world frame for the object's current pose."""
        return object_to_world(self.points, obj_pos, obj_mat), self.normals @ obj_mat.T

    @property
    def centroid(self) -> np.ndarray:
        return self.points.mean(axis=0)

    def reachable(self, model, data, object_geoms, obj_pos: np.ndarray, obj_mat: np.ndarray,
                  max_points: int = 48) -> np.ndarray:
        """Indices of region points a top-down fingertip can get to, for the object as it stands.

        A point counts when it does not face down and a finger-sized column (five vertical rays
        1.2 x 2.2 cm apart, MuJoCo's ``mj_ray``) rises free of the object from just off the
        surface (off along the normal for side faces) to above the object: the inside of a narrow
        neck or under a hat's crown fails, a rim or a handle passes. Up to ``max_points`` points.
        """
        import mujoco

        idx = np.flatnonzero(self.normals[:, 2] > -0.3)
        if len(idx) > max_points:
            idx = idx[np.linspace(0, len(idx) - 1, max_points).round().astype(int)]
        pts, nrm = self.world(obj_pos, obj_mat)
        is_obj = np.zeros(model.ngeom, dtype=bool)
        is_obj[np.asarray(object_geoms, dtype=np.int64)] = True
        offsets = np.array([[0, 0, 0], [0.006, 0.011, 0], [-0.006, 0.011, 0], [0.006, -0.011, 0], [-0.006, -0.011, 0]])
        up = np.array([0.0, 0.0, 1.0])
        geom = np.zeros(1, dtype=np.int32)
        ok = []
        for k in idx:
            n = nrm[k]
            start = pts[k] + (0.006 if n[2] > 0.7 else 0.012) * n
            free = True
            for off in offsets:
                d = mujoco.mj_ray(model, data, start + off, up, None, 1, -1, geom)
                if d >= 0 and is_obj[geom[0]]:
                    free = False
                    break
            if free:
                ok.append(k)
        return np.asarray(ok, dtype=np.int64)
