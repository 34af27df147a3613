"""Farthest point sampling, resampling and unit-sphere normalisation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from openad_gym.perception.sampling import (
    cloud_frame, farthest_point_sample, inlier_mask, nearest_indices, normalize_cloud, sample_indices,
)


def _cloud(n=3000, seed=0):
    return np.random.default_rng(seed).normal(size=(n, 3))


@pytest.mark.parametrize("method", ["fast", "exact"])
def test_fps_deterministic_unique(method):
    pts = _cloud()
    a = farthest_point_sample(pts, 512, method=method)
    b = farthest_point_sample(pts.copy(), 512, method=method)
    assert a.dtype == np.int64 and np.array_equal(a, b)
    assert np.unique(a).size == 512 and a.min() >= 0 and a.max() < len(pts)


def test_exact_fps_starts_at_zero_and_picks_farthest():
    pts = np.array([[0, 0, 0], [1, 0, 0], [10, 0, 0], [5, 0, 0]], dtype=float)
    assert list(farthest_point_sample(pts, 3, method="exact")) == [0, 2, 3]


@pytest.mark.parametrize("method", ["fast", "exact"])
def test_fps_covers_better_than_random(method):
    pts = _cloud(4000, seed=1)
    fps = pts[farthest_point_sample(pts, 256, method=method)]
    rnd = pts[np.random.default_rng(0).choice(len(pts), 256, replace=False)]
    # coverage: the farthest any cloud point is from the sample
    cover_fps = cKDTree(fps).query(pts)[0].max()
    cover_rnd = cKDTree(rnd).query(pts)[0].max()
    assert cover_fps < 0.7 * cover_rnd


def test_fps_with_duplicates_falls_back_to_unique():
    pts = np.repeat(_cloud(100), 2, axis=0)
    idx = farthest_point_sample(pts, 100)
    assert np.unique(idx).size == 100
    # every distinct point chosen once
    assert np.unique(pts[idx], axis=0).shape[0] == 100


def test_fps_errors():
    with pytest.raises(ValueError, match="n <= 10"):
        farthest_point_sample(_cloud(10), 11)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        farthest_point_sample(np.zeros((5, 2)), 2)
    with pytest.raises(ValueError, match="unknown FPS method 'magic'"):
        farthest_point_sample(_cloud(10), 2, method="magic")


def test_sample_indices_resamples_with_flag():
    pts = _cloud(50)
    idx, resampled = sample_indices(pts, 80, np.random.default_rng(3))
    assert resampled and idx.shape == (80,)
    assert set(range(50)) <= set(idx.tolist())  # every visible point kept
    idx2, resampled2 = sample_indices(pts, 40)
    assert not resampled2 and np.unique(idx2).size == 40
    with pytest.raises(ValueError, match="empty"):
        sample_indices(np.zeros((0, 3)), 4)


def test_normalize_cloud():
    pts = _cloud(200) * 3.0 + np.array([1.0, -2.0, 5.0])
    out = normalize_cloud(pts)
    centre, scale, inliers = cloud_frame(pts)
    assert out.dtype == np.float32 and inliers.all()
    assert np.allclose(out.mean(axis=0), 0.0, atol=1e-6)
    assert np.linalg.norm(out, axis=1).max() == pytest.approx(1.0, abs=1e-6)
    assert np.allclose(out.astype(np.float64) * scale + centre, pts, atol=1e-5)
    with pytest.raises(ValueError, match="no extent"):
        normalize_cloud(np.ones((1, 3)))
    with pytest.raises(ValueError, match="empty"):
        normalize_cloud(np.zeros((0, 3)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        normalize_cloud(np.zeros((4, 2)))
    bad = pts.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="1 of 200 points have NaN"):
        normalize_cloud(bad)


def test_normalize_cloud_precision_and_outliers():
    """float64 is centred before the cast; float32 in float32 (as the training data); outliers
    move neither the centre nor the scale."""
    pts = _cloud(500)
    far = normalize_cloud(pts + 1e6)
    np.testing.assert_allclose(far, normalize_cloud(pts), atol=1e-5)
    p32 = pts.astype(np.float32)
    c = p32 - p32.mean(0, keepdims=True)
    np.testing.assert_array_equal(normalize_cloud(p32), (c / float(np.sqrt((c ** 2).sum(1)).max())).astype(np.float32))
    stray = np.vstack([pts, [[50.0, 50.0, 50.0]]])
    mask = inlier_mask(stray)
    assert not mask[-1] and mask[:-1].all()
    np.testing.assert_allclose(normalize_cloud(stray)[:-1], normalize_cloud(pts), atol=1e-6)


def test_nearest_indices_gives_each_query_its_nearest_reference_point():
    ref = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    queries = np.array([[0.9, 0.1, 0.0], [0.1, 1.5, 0.0], [-0.2, 0.0, 0.1]])
    assert nearest_indices(ref, queries).tolist() == [1, 2, 0]
