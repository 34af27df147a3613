"""Signed distances, normals, bounds and exposed-surface sampling of MuJoCo primitives."""

from __future__ import annotations

import numpy as np
import pytest

from openad_gym.objects.base import Part
from openad_gym.objects.geometry import (
    axis_angle_quat, parts_bounds, quat_to_mat, quat_z_to, sample_exposed_surface,
    sample_primitive_surface, sdf, sdf_normal, surface_area, surface_normals, union_sdf,
)

QUAT = axis_angle_quat((1.0, 2.0, 3.0), 0.7)
SHAPES = [
    ("box", (0.1, 0.05, 0.02)),
    ("sphere", (0.05, 0.0, 0.0)),
    ("capsule", (0.02, 0.06, 0.0)),
    ("cylinder", (0.03, 0.05, 0.0)),
    ("ellipsoid", (0.05, 0.03, 0.02)),
]


def test_quaternion_helpers():
    rot = quat_to_mat(QUAT)
    assert np.allclose(rot @ rot.T, np.eye(3))
    assert np.allclose(quat_to_mat(axis_angle_quat((0, 0, 1), np.pi / 2)) @ [1, 0, 0], [0, 1, 0])
    for d in ([1, 0, 0], [0, -1, 0], [0, 0, -1], [1, 1, 1]):
        assert np.allclose(quat_to_mat(quat_z_to(d))[:, 2], np.asarray(d) / np.linalg.norm(d))


@pytest.mark.parametrize("kind,size", SHAPES)
def test_samples_lie_on_the_surface_with_the_sdf_gradient_as_normal(kind, size):
    part = Part("p", kind, size, (0.1, -0.2, 0.3), QUAT)
    rng = np.random.default_rng(0)
    pts, nrm = sample_primitive_surface(part, 3000, rng)
    assert np.abs(sdf(part, pts)).max() < 1e-9
    assert np.allclose(np.linalg.norm(nrm, axis=1), 1.0)
    assert np.allclose(sdf_normal(part, pts), nrm, atol=1e-9)
    # Off the surface the analytic gradient matches a finite difference of the distance.
    x = pts + rng.normal(scale=0.01, size=pts.shape)
    eps = 1e-6
    num = np.stack([(sdf(part, x + eps * e) - sdf(part, x - eps * e)) / (2 * eps) for e in np.eye(3)], axis=1)
    num /= np.linalg.norm(num, axis=1, keepdims=True)
    agree = np.einsum("ij,ij->i", num, sdf_normal(part, x))
    if kind == "ellipsoid":  # its distance is a first-order approximation, its normal exact
        assert np.median(agree) > 0.99
    else:
        assert np.mean(agree > 0.999) > 0.97


@pytest.mark.parametrize("kind,size", SHAPES)
def test_bounds_are_tight_around_surface_samples(kind, size):
    part = Part("p", kind, size, (0.1, -0.2, 0.3), QUAT)
    pts, _ = sample_primitive_surface(part, 20000, np.random.default_rng(1))
    lo, hi = parts_bounds([part])
    assert np.all(pts >= lo - 1e-12) and np.all(pts <= hi + 1e-12)
    assert np.all(pts.min(axis=0) - lo < 0.004) and np.all(hi - pts.max(axis=0) < 0.004)


def test_signed_distance_values():
    box = Part("b", "box", (0.1, 0.05, 0.02))
    assert sdf(box, [[0.2, 0, 0]])[0] == pytest.approx(0.1)
    assert sdf(box, [[0, 0, 0]])[0] == pytest.approx(-0.02)
    assert sdf(box, [[0.13, 0.09, 0]])[0] == pytest.approx(0.05)
    cyl = Part("c", "cylinder", (0.03, 0.05, 0.0), (0, 0, 1.0))
    assert sdf(cyl, [[0.05, 0, 1.0]])[0] == pytest.approx(0.02)
    assert sdf(cyl, [[0, 0, 1.08]])[0] == pytest.approx(0.03)
    cap = Part("k", "capsule", (0.02, 0.06, 0.0), quat=quat_z_to((1, 0, 0)))
    assert sdf(cap, [[0.1, 0, 0]])[0] == pytest.approx(0.02)
    assert sdf(cap, [[0.0, 0.05, 0]])[0] == pytest.approx(0.03)
    ell = Part("e", "ellipsoid", (0.05, 0.03, 0.02))
    assert sdf(ell, [[0.05, 0, 0], [0, 0, 0.02]]) == pytest.approx([0.0, 0.0], abs=1e-12)
    assert sdf(ell, [[0.07, 0, 0]])[0] == pytest.approx(0.02, rel=0.05)


def test_surface_areas():
    assert surface_area("box", (0.5, 1.0, 1.5)) == pytest.approx(2 * (1 * 2 + 2 * 3 + 1 * 3))
    assert surface_area("ellipsoid", (0.1, 0.1, 0.1)) == pytest.approx(4 * np.pi * 0.01)
    assert surface_area("capsule", (0.1, 0.0, 0.0)) == pytest.approx(surface_area("sphere", (0.1, 0, 0)))
    # Monte Carlo check of the ellipsoid approximation through the sampler's area stretch.
    a = np.array([0.05, 0.03, 0.01])
    u = np.random.default_rng(0).normal(size=(200000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    mc = 4 * np.pi * a.prod() * np.linalg.norm(u / a, axis=1).mean()
    assert surface_area("ellipsoid", a) == pytest.approx(mc, rel=0.015)


def test_box_faces_get_points_in_proportion_to_their_area():
    box = Part("b", "box", (0.1, 0.04, 0.01))
    pts, nrm = sample_exposed_surface([box], 30000, np.random.default_rng(2))
    counts = np.array([np.sum(np.abs(nrm[:, k]) > 0.5) for k in range(3)])
    areas = np.array([0.04 * 0.01, 0.1 * 0.01, 0.1 * 0.04])
    expected = 30000 * areas / areas.sum()
    assert np.all(np.abs(counts - expected) < 5 * np.sqrt(expected))


def test_exposed_sampling_rejects_buried_points_and_keeps_density_uniform():
    rng = np.random.default_rng(3)
    a = Part("a", "box", (0.05, 0.05, 0.05))
    b = Part("b", "sphere", (0.04, 0, 0), (0.05, 0.0, 0.0))
    c = Part("c", "capsule", (0.01, 0.08, 0.0), (0.0, 0.0, 0.02), quat_z_to((0, 1, 0)))
    parts = [a, b, c]
    pts, nrm = sample_exposed_surface(parts, 20000, rng)
    assert pts.shape == (20000, 3) and nrm.shape == (20000, 3) and pts.dtype == np.float64
    for part in parts:
        d = sdf(part, pts)
        # a point may lie on this part's surface (|d| ~ 0) but never inside it
        assert d.min() > -1e-4
    u = union_sdf(parts, pts)
    assert u.max() < 1e-9 and u.min() > -1e-4
    # Uniform density: the box's free top face (z = 0.05, |x|,|y| well away from the others) and
    # the whole front face (y = -0.05, partly covered by the sphere and capsule) keep one density.
    top = (np.abs(pts[:, 2] - 0.05) < 1e-9) & (pts[:, 0] < -0.02) & (np.abs(pts[:, 1]) < 0.04)
    free_area = 0.03 * 0.08
    density_top = top.sum() / free_area
    bottom = np.abs(pts[:, 2] + 0.05) < 1e-9  # fully exposed 0.1 x 0.1 face
    density_bottom = bottom.sum() / 0.01
    assert density_top == pytest.approx(density_bottom, rel=0.12)


def test_shared_faces_are_dropped_and_coplanar_faces_not_doubled():
    rng = np.random.default_rng(4)
    # Two boxes stacked face to face: the contact face is buried on both.
    low = Part("low", "box", (0.05, 0.05, 0.02), (0, 0, 0.02))
    high = Part("high", "box", (0.05, 0.05, 0.02), (0, 0, 0.06))
    pts, _ = sample_exposed_surface([low, high], 20000, rng)
    assert np.sum(np.abs(pts[:, 2] - 0.04) < 1e-6) == 0
    # Two overlapping boxes sharing the top plane: the overlap is sampled once, not twice.
    left = Part("l", "box", (0.05, 0.05, 0.02), (-0.03, 0, 0.02))
    right = Part("r", "box", (0.05, 0.05, 0.02), (0.03, 0, 0.02))
    pts, nrm = sample_exposed_surface([left, right], 40000, rng)
    top = pts[nrm[:, 2] > 0.5]
    overlap = np.sum(np.abs(top[:, 0]) < 0.02) / 0.04
    single = np.sum(top[:, 0] < -0.04) / 0.04
    assert overlap == pytest.approx(single, rel=0.1)


def test_surface_normals_pick_the_nearest_part():
    a = Part("a", "box", (0.05, 0.05, 0.05))
    b = Part("b", "sphere", (0.03, 0, 0), (0.0, 0.0, 0.08))
    pts, nrm = sample_exposed_surface([a, b], 4000, np.random.default_rng(5))
    assert np.allclose(surface_normals([a, b], pts), nrm, atol=1e-6)
    assert np.allclose(surface_normals([a, b], [[0.0, 0.0, 0.1101]]), [[0, 0, 1]])


def test_bad_input_is_named():
    box = Part("b", "box", (0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match="positive integer"):
        sample_exposed_surface([box], 0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="no parts"):
        sample_exposed_surface([], 10, np.random.default_rng(0))
    with pytest.raises(ValueError, match="no parts"):
        parts_bounds([])
