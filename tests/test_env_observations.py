"""Observation helpers, checked against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from openad_gym.envs.observations import (ObservationBuilder, ObservationConfig, Proprio, RegionSummary,
                                          ScoreProjector, observation_space, project_scores)
from openad_gym.perception.camera import CameraIntrinsics
from openad_gym.transforms import object_to_world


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


def test_score_projector_matches_project_scores_and_follows_the_object():
    """The cached projection gives project_scores' mask bit for bit, for a still and a moved object."""
    rng = np.random.default_rng(0)
    k = CameraIntrinsics.from_fovy(16, 12, 60.0)

    class View:  # the two fields the projector reads: a thin sheet, many points per pixel
        points = rng.uniform(-0.3, 0.3, (400, 3)) * [1.0, 1.0, 0.01]
        scores = rng.integers(0, 5, 400) / 4.0  # ties: equal scores on one pixel

    cam_pos, cam_mat = np.zeros(3), np.eye(3)
    projector = ScoreProjector()
    for step in range(4):
        obj_pos = np.array([0.01 * (step // 2), 0.0, -1.0])  # still, then moved, then still
        depth = np.where(rng.random((12, 16)) < 0.8, 1.0, rng.choice([0.0, 0.5], (12, 16))).astype(np.float32)
        got = projector.mask(View, obj_pos, np.eye(3), depth, cam_pos, cam_mat, k)
        want = project_scores(object_to_world(View.points, obj_pos, np.eye(3)), View.scores, depth, cam_pos,
                              cam_mat, k.fx, k.fy, k.cx, k.cy)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(want, _splat_reference(View.points + obj_pos, View.scores, depth, k))
        assert 0 < np.count_nonzero(want) < want.size  # occluded and empty pixels stay 0


def _splat_reference(points: np.ndarray, scores: np.ndarray, depth: np.ndarray, k) -> np.ndarray:
    """project_scores written plainly (camera at the origin, identity axes; np.maximum.at per pixel)."""
    h, w = depth.shape
    z = -points[:, 2]
    u = np.floor(k.fx * points[:, 0] / z + k.cx).astype(int)
    v = np.floor(-k.fy * points[:, 1] / z + k.cy).astype(int)
    ok = (z > 1e-6) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    u, v, z, s = u[ok], v[ok], z[ok], scores[ok]
    vis = (depth[v, u] > 0) & (np.abs(depth[v, u] - z) <= 0.015)
    out = np.zeros((h, w))
    np.maximum.at(out, (v[vis], u[vis]), s[vis])
    return np.round(255.0 * np.clip(out, 0.0, 1.0)).astype(np.uint8)[None]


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


def test_command_entry_is_the_target_offset_in_the_gripper_frame():
    from openad_gym.envs.observations import command_entry
    from openad_gym.transforms import rot_z

    mat = rot_z(np.pi / 2)  # gripper x along world y
    out = command_entry(np.array([1.0, 2.5, 3.0]), np.array([1.0, 2.0, 3.0]), mat)["tcp_command"]
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, [0.5, 0.0, 0.0], atol=1e-7)  # world +y is gripper +x here


def test_command_obs_tracks_the_commanded_target():
    import gymnasium as gym

    env = gym.make("OpenADTouch-v0", perception="oracle", command_obs=True)
    obs, _ = env.reset(seed=0)
    assert "tcp_command" in env.observation_space.spaces and env.observation_space.contains(obs)
    np.testing.assert_allclose(obs["tcp_command"], 0.0, atol=1e-6)  # at reset the arm holds where it is
    u = env.unwrapped
    obs, *_ = env.step(np.array([0.0, 0.0, -1.0, 0.0], dtype=np.float32))  # command 2 cm down
    world = u.scene.tcp_mat @ obs["tcp_command"]
    np.testing.assert_allclose(world, u.control.target - u.scene.tcp_pos, atol=1e-6)
    assert world[2] < -0.002  # the tool lags the commanded target it is moving to
    assert "tcp_command" not in gym.make("OpenADTouch-v0", perception="oracle").observation_space.spaces
    with pytest.raises(ValueError, match="command_obs must be True or False"):
        gym.make("OpenADTouch-v0", perception="oracle", command_obs="yes")
