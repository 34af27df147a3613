"""Point sampling: deterministic farthest point sampling, resampling, unit-sphere normalisation.

:func:`normalize_cloud` (with :func:`cloud_frame` and :func:`inlier_mask`) is the one
normalisation of the package: the data readers, the training data and the detector's input all
go through it, so a cloud is normalised the same way wherever it comes from.
"""

from __future__ import annotations

import numpy as np

FPS_METHODS = ("fast", "exact")


def farthest_point_sample(points: np.ndarray, n: int, method: str = "fast") -> np.ndarray:
    """Indices (n,) int64 of ``n`` points chosen by farthest point sampling; deterministic.

    ``"exact"``: plain FPS starting at index 0 (:func:`exact_fps`). ``"fast"``: the bucket/KD-tree FPS of the
    ``fpsample`` package (QuickFPS), about 50x faster and of the same coverage; the same input
    always gives the same indices, but its start point is the library's (it does not honour a
    start index), so the set differs slightly from ``"exact"``. Needs ``len(points) >= n``.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"farthest_point_sample: points must be (N, 3), got {points.shape}")
    if method not in FPS_METHODS:
        raise ValueError(f"unknown FPS method {method!r}; use one of {FPS_METHODS}")
    total = points.shape[0]
    if n <= 0 or n > total:
        raise ValueError(f"farthest_point_sample: need 0 < n <= {total} points, got n={n}")
    if n == total:
        return np.arange(total, dtype=np.int64)
    if method == "fast" and total >= 64:
        idx = _bucket_fps(points, n)
        if idx is not None:
            return idx
    return exact_fps(points, n)


def _bucket_fps(points: np.ndarray, n: int) -> np.ndarray | None:
    """fpsample's QuickFPS; None when it yields a repeated index (duplicate input points)."""
    import fpsample

    height = int(np.clip(np.log2(max(points.shape[0], 2) / 32.0), 1, 9))
    idx = np.asarray(fpsample.bucket_fps_kdline_sampling(points, n, height, start_idx=0), dtype=np.int64)
    seen = np.zeros(points.shape[0], dtype=bool)
    seen[idx] = True
    if np.count_nonzero(seen) != n:  # as many distinct indices as picks, without sorting them
        return None
    return idx


def exact_fps(points: np.ndarray, n: int) -> np.ndarray:
    """Plain farthest point sampling from index 0 (fpsample's compiled kernel, in the points' own
    dtype): each next point is the one farthest from those chosen. The one exact FPS of the
    package: the env's fallback and the backbones' centres on the CPU
    (:func:`openad_gym.affordance.pointops.farthest_point_sample`)."""
    import fpsample

    return np.asarray(fpsample.fps_sampling(points, n, start_idx=0), dtype=np.int64)


def nearest_indices(reference: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """For each of ``queries`` (M, 3), the index of the nearest of ``reference`` (N, 3): how a
    point that was not scored takes the score of the nearest one that was (scipy's KD-tree)."""
    from scipy.spatial import cKDTree

    return cKDTree(reference).query(queries, k=1)[1]


def sample_indices(
    points: np.ndarray, n: int, rng: np.random.Generator | None = None, method: str = "fast"
) -> tuple[np.ndarray, bool]:
    """``(indices, resampled)``: FPS to ``n`` when there are enough points, otherwise every point
    once plus ``n - N`` drawn with replacement from ``rng`` (seed 0 when None), ``resampled=True``."""
    points = np.asarray(points)
    total = points.shape[0]
    if n <= 0:
        raise ValueError(f"sample_indices: n must be > 0, got {n}")
    if total == 0:
        raise ValueError("sample_indices: the cloud is empty")
    if total >= n:
        return farthest_point_sample(points, n, method=method), False
    rng = np.random.default_rng(0) if rng is None else rng
    extra = rng.integers(0, total, size=n - total)
    return np.concatenate([np.arange(total, dtype=np.int64), extra.astype(np.int64)]), True


OUTLIER_PERCENTILE = 95.0
OUTLIER_FACTOR = 3.0
"""A point is an outlier when its distance from the cloud's median exceeds ``OUTLIER_FACTOR`` times
the ``OUTLIER_PERCENTILE``-th percentile of those distances (clean object clouds stay below 1.8)."""


def _cloud(points: np.ndarray, who: str) -> np.ndarray:
    """``points`` as a finite (N, 3) array, N >= 1: float32 stays float32, the rest is float64."""
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 3 or not np.issubdtype(pts.dtype, np.number) or np.iscomplexobj(pts):
        raise ValueError(f"{who}: points must be a numeric (N, 3) array, got shape {pts.shape}, dtype {pts.dtype}")
    if pts.shape[0] == 0:
        raise ValueError(f"{who}: the cloud is empty")
    pts = pts.astype(np.float32 if pts.dtype == np.float32 else np.float64, copy=False)
    finite = np.isfinite(pts).all(1)
    if not finite.all():
        raise ValueError(f"{who}: {int((~finite).sum())} of {len(pts)} points have NaN or infinite coordinates")
    return pts


def inlier_mask(points: np.ndarray) -> np.ndarray:
    """(N,) bool, False for outliers: points farther from the cloud's (per-axis) median than
    ``OUTLIER_FACTOR`` x the 95th percentile of the distances. All True for clean clouds."""
    return _inliers(_cloud(points, "inlier_mask"))


def _inliers(pts: np.ndarray) -> np.ndarray:
    pts = pts.astype(np.float64, copy=False)
    dist = np.sqrt(((pts - np.median(pts, 0)) ** 2).sum(1))
    ref = float(np.percentile(dist, OUTLIER_PERCENTILE))
    if ref <= 0:  # most points coincide: no spread to judge outliers by
        return np.ones(len(pts), dtype=bool)
    return dist <= OUTLIER_FACTOR * ref


def cloud_frame(points: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """``(centre, scale, inliers)`` a cloud is normalised with, in the cloud's own precision
    (float32 stays float32, as the training data were; anything else is float64).

    ``centre`` is the mean of the inliers and ``scale`` the largest inlier distance from it;
    for a clean cloud (every point an inlier) that is the mean and the farthest point, as in
    OpenAD's loader. Outliers (see :func:`inlier_mask`) move neither. A cloud whose points all
    coincide has no extent: a ValueError.
    """
    pts = _cloud(points, "cloud_frame")
    inliers = _inliers(pts)
    core = pts[inliers]
    centre = core.mean(0)
    scale = float(np.sqrt(((core - centre) ** 2).sum(1)).max())
    if not scale > 0:
        raise ValueError("cloud_frame: all points coincide; the cloud has no extent")
    return centre, scale, inliers


def normalize_cloud(points: np.ndarray) -> np.ndarray:
    """Float32 ``(points - centre) / scale`` with :func:`cloud_frame`'s centre and scale: the
    inliers fill the unit sphere (outliers land outside it). A float32 cloud is centred in
    float32; any other dtype in float64, before the cast (a far-away cloud keeps its detail).
    ``original = out * scale + centre`` with ``centre, scale, _ = cloud_frame(points)``."""
    pts = _cloud(points, "normalize_cloud")
    centre, scale, _ = cloud_frame(pts)
    return ((pts - centre) / scale).astype(np.float32)
