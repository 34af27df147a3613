"""Full-shape and partial-view clouds: on the surface, labelled by the one labelling function,
and every partial-view point visible from its camera (checked with independent ray casts)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest
from scipy.spatial import cKDTree

from openad_gym.data.clouds import ViewConfig, full_shape_cloud, object_view_model, partial_view_clouds
from openad_gym.objects.base import hard_from_soft
from openad_gym.objects.geometry import union_sdf
from conftest import toy_object


@pytest.fixture(scope="module")
def obj():
    return toy_object("Mug", np.random.default_rng(7))


def test_full_shape_cloud(obj):
    points, normals, soft, hard = full_shape_cloud(obj, 1024, np.random.default_rng(0))
    assert points.shape == (1024, 3) and points.dtype == np.float32
    assert soft.shape == (1024, 18) and hard.dtype == np.int64
    assert np.abs(union_sdf(obj.parts, points.astype(np.float64))).max() < 1e-4
    assert np.allclose(soft, obj.soft_labels(points, normals), atol=1e-6)
    assert np.array_equal(hard, hard_from_soft(soft))
    assert {0, 1, 18} <= set(hard.tolist())  # grasp, contain and none all present
    again = full_shape_cloud(obj, 1024, np.random.default_rng(0))
    assert np.array_equal(points, again.points)
    # FPS spreads points: no two closer than a fraction of the mean spacing of random picks
    d = cKDTree(points).query(points, 2)[0][:, 1]
    assert d.min() > 0.2 * d.mean()


def test_partial_views_visible_and_labelled(obj):
    views = partial_view_clouds(obj, 3, 1024, np.random.default_rng(1))
    assert len(views) == 3
    model = object_view_model(obj)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    gid = np.zeros(1, dtype=np.int32)
    for v in views:
        assert v.points.shape == (1024, 3) and not v.resampled and v.visible >= 1024
        pts = v.points.astype(np.float64)
        assert np.abs(union_sdf(obj.parts, pts)).max() < 1e-3
        # independent check: a ray from the camera to each point hits nothing before it
        cam = v.cam_pos.astype(np.float64)
        for p in pts[::8]:
            vec = p - cam
            dist = np.linalg.norm(vec)
            hit = mujoco.mj_ray(model, data, cam, vec / dist, None, 1, -1, gid)
            assert hit >= 0 and abs(hit - dist) < 1e-3, (hit, dist)
        # the surface faces the camera at the points seen
        facing = np.einsum("ij,ij->i", v.normals, cam - pts) > 0
        assert facing.mean() > 0.97
        assert np.einsum("ij,ij->i", v.normals, obj.normals_at(pts)).min() > 0.99
        assert np.allclose(v.soft, obj.soft_labels(pts, obj.normals_at(pts)), atol=1e-4)
        assert np.array_equal(v.hard, hard_from_soft(v.soft))
    # different viewpoints see different parts of the object
    assert not np.allclose(views[0].cam_pos, views[1].cam_pos)


def test_partial_view_resamples_with_flag(obj):
    cfg = ViewConfig(resolution=16, max_resolution=16)
    (v,) = partial_view_clouds(obj, 1, 512, np.random.default_rng(2), cfg)
    assert v.resampled and v.visible < 512
    assert np.unique(v.points, axis=0).shape[0] == v.visible


def test_partial_view_raises_resolution_when_few_points(obj):
    (v,) = partial_view_clouds(obj, 1, 2048, np.random.default_rng(3), ViewConfig(resolution=32))
    assert v.visible >= 2048 and not v.resampled


def test_bad_input(obj):
    with pytest.raises(ValueError, match="views must be > 0"):
        partial_view_clouds(obj, 0)
    with pytest.raises(ValueError, match="n must be > 0"):
        full_shape_cloud(obj, 0)
    with pytest.raises(ValueError, match="fill"):
        ViewConfig(fill=1.5)
