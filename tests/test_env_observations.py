"""Observation helpers, checked against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from openad_gym.envs.observations import (ObservationBuilder, ObservationConfig, Proprio, RegionSummary,
                                          observation_space, project_scores)


def test_project_scores_marks_visible_points_only():
    # camera at the origin looking down -z (identity axes), 4 x 4 image, f = 2, centre (2, 2)
    depth = np.full((4, 4), 1.0)
    pts = np.array([[0.0, 0.0, -1.0],    # on the surface at pixel (row 2, col 2)
                    [0.25, 0.25, -1.0],  # x right, y up: pixel (row 1, col 2)... u = 2*0.25+2 = 2.5 -> col 2
                    [0.0, 0.0, -0.5]])   # in front of the surface (occluding it): not on the rendered depth
    scores = np.array([1.0, 0.5, 1.0])
    mask = project_scores(pts, scores, depth, np.zeros(3), np.eye(3), 2.0, 2.0, 2.0, 2.0)
    assert mask.shape == (1, 4, 4) and mask.dtype == np.uint8
    expected = np.zeros((4, 4), dtype=np.uint8)
    expected[2, 2] = 255
    expected[1, 2] = 128  # v = -2 * 0.25 + 2 = 1.5 -> row 1; round(0.5 * 255)
    np.testing.assert_array_equal(mask[0], expected)


def test_region_summary_centroid_extent_normal():
    pts = np.array([[0.0, 0, 0], [0.02, 0, 0], [0.04, 0, 0], [1.0, 1.0, 1.0]])
    scores = np.array([1.0, 1.0, 1.0, 0.1])
    in_region = np.array([True, True, True, False])
    normals = np.array([[0, 0, 1.0]] * 4)
    r = RegionSummary.from_cloud(pts, scores, in_region, normals, top_k=2)
    np.testing.assert_allclose(r.centroid, [0.02, 0, 0])
    np.testing.assert_allclose(np.sqrt(np.diag(r.cov)), [np.sqrt(8e-4 / 3), 0, 0], atol=1e-12)
    np.testing.assert_allclose(r.normal, [0, 0, 1])
    assert r.size == 0.75 and len(r.top_points) == 2


def test_state_observation_is_in_the_gripper_frame():
    cfg = ObservationConfig(top_k=2)
    b = ObservationBuilder(cfg, table_centre=np.zeros(3))
    pts = np.array([[0.1, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.02, 0.0]])
    r = RegionSummary.from_cloud(pts, np.ones(3), np.ones(3, bool), np.tile([1.0, 0, 0], (3, 1)), top_k=2)
    # tool pointing down (x -> -x world, z -> -z world), 0.3 m above the object origin
    tool = np.diag([-1.0, 1.0, -1.0])
    p = Proprio(tcp_pos=np.array([0.0, 0.0, 0.3]), tcp_mat=tool, tcp_vel=np.zeros(3), yaw=0.0,
                gripper_width=0.5, pad_contacts=np.array([1.0, 0.0]), joint_pos=np.zeros(7))
    obs = b.state(p, r, np.zeros(3), np.eye(3), np.array([0.0, 0.0, 0.05]), None)
    assert observation_space(cfg).contains(obs)
    # centroid (0.1, 0.0067, 0) world; relative (0.1, 0.0067, -0.3); in the tool frame x and z flip
    np.testing.assert_allclose(obs["region_centroid"], [-0.1, 0.02 / 3, 0.3], atol=1e-6)
    np.testing.assert_allclose(obs["object_pos"], [0.0, 0.0, 0.25], atol=1e-6)
    np.testing.assert_allclose(obs["region_normal"], [-1.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(obs["gripper"], [0.5, 1.0, 0.0])
    assert obs["region_points"].shape == (6,)


def test_bad_observation_config():
    with pytest.raises(ValueError, match="unknown obs_mode"):
        ObservationConfig(obs_mode="rgb")
    with pytest.raises(ValueError, match="36 x 36"):
        ObservationConfig(image_width=32)
