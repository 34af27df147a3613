"""Point sampling: deterministic farthest point sampling, resampling, unit-sphere normalisation."""

from __future__ import annotations

import numpy as np

FPS_METHODS = ("fast", "exact")


def farthest_point_sample(points: np.ndarray, n: int, method: str = "fast") -> np.ndarray:
    """Indices (n,) int64 of ``n`` points chosen by farthest point sampling; deterministic.

    ``"exact"``: plain FPS in numpy starting at index 0 (each next point is the one farthest
    from those chosen; ties go to the lowest index). ``"fast"``: the bucket/KD-tree FPS of the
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
    return _exact_fps(points, n)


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


def _exact_fps(points: np.ndarray, n: int) -> np.ndarray:
    idx = np.zeros(n, dtype=np.int64)
    dist = np.full(points.shape[0], np.inf)
    last = 0
    for i in range(1, n):
        diff = points - points[last]
        dist = np.minimum(dist, np.einsum("ij,ij->i", diff, diff))
        last = int(dist.argmax())
        idx[i] = last
    return idx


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


def normalize_cloud(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre a cloud on its mean (in float64) and scale it into the unit sphere:
    ``(points, centre, scale)``, with ``original = points * scale + centre`` (a single point or
    empty cloud gets scale 1). NaN or infinite coordinates are a ValueError."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"normalize_cloud: points must be (N, 3), got {pts.shape}")
    if pts.shape[0] == 0:
        return pts.copy(), np.zeros(3), 1.0
    finite = np.isfinite(pts).all(1)
    if not finite.all():
        raise ValueError(f"normalize_cloud: {int((~finite).sum())} of {len(pts)} points have NaN or infinite coordinates")
    centre = pts.mean(axis=0)
    shifted = pts - centre
    scale = float(np.sqrt((shifted ** 2).sum(axis=1).max()))
    if scale <= 1e-12:
        scale = 1.0
    return shifted / scale, centre, scale
