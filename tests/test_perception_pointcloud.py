"""Depth to points and crops: back-projected points of a known box lie on its faces."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

from openad_gym.perception.camera import CameraIntrinsics, RayCastDepthCamera, RenderDepthCamera
from openad_gym.perception.pointcloud import (
    crop_by_box,
    crop_by_mask,
    depth_to_points,
    frame_points,
    object_points,
)
from openad_gym.transforms import world_to_frame

HALF = np.array([0.05, 0.08, 0.10])
SCENE = f"""
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="b" pos="0.02 -0.03 0.10" euler="0 0 25">
      <geom name="box" type="box" size="{HALF[0]} {HALF[1]} {HALF[2]}"/>
    </body>
    <camera name="cam" pos="0.55 0.15 0.45" xyaxes="-0.3 1 0 -0.6 -0.2 0.8" fovy="58"/>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def scene():
    model = mujoco.MjModel.from_xml_string(SCENE)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    box = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "box")
    return model, data, box


def _distance_to_box_surface(local: np.ndarray) -> np.ndarray:
    q = np.abs(local) - HALF
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return np.abs(outside + inside)


def _cameras(model):
    cams = [RayCastDepthCamera(model, "cam", 96, 72)]
    try:
        cams.append(RenderDepthCamera(model, "cam", 96, 72))
    except RuntimeError:
        pass
    return cams


def test_box_points_on_faces(scene):
    model, data, box = scene
    for cam in _cameras(model):
        frame = cam.capture(data)
        pts, idx = object_points(frame, [box])
        assert pts.shape[0] > 300, cam.backend
        local = world_to_frame(pts, data.geom_xpos[box], data.geom_xmat[box])
        err = _distance_to_box_surface(local)
        assert err.max() < 2e-3, (cam.backend, err.max())
        # the floor points lie on z = 0
        floor_pts, _ = crop_by_mask(*frame_points(frame), frame.mask_of([0]))
        assert floor_pts.shape[0] > 300
        assert np.abs(floor_pts[:, 2]).max() < 2e-3
        cam.close()


def test_camera_frame_and_index_map():
    k = CameraIntrinsics.from_fovy(4, 3, 60.0)
    depth = np.zeros((3, 4), dtype=np.float32)
    depth[1, 2] = 2.0
    depth[0, 0] = 1.0
    pts, idx = depth_to_points(depth, k)
    assert list(idx) == [0, 6]
    # optical axis depth: camera-frame z = -depth
    assert pts[:, 2] == pytest.approx([-1.0, -2.0])
    u = (2 + 0.5 - k.cx) / k.fx
    assert pts[1, 0] == pytest.approx(2.0 * u)
    all_pts, all_idx = depth_to_points(depth, k, valid_only=False)
    assert all_pts.shape == (12, 3) and list(all_idx) == list(range(12))


def test_world_frame_transform():
    k = CameraIntrinsics.from_fovy(1, 1, 60.0)
    depth = np.array([[3.0]])
    mat = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)  # camera looks along +y world
    pts, _ = depth_to_points(depth, k, cam_pos=np.array([1.0, 2.0, 3.0]), cam_mat=mat)
    assert pts[0] == pytest.approx([1.0, 5.0, 3.0])


def test_crop_by_box_and_errors():
    pts = np.array([[0, 0, 0], [1, 1, 1], [0.5, 0.2, 0.1]], dtype=float)
    inside = crop_by_box(pts, [0, 0, 0], [0.6, 0.6, 0.6])
    assert list(inside) == [True, False, True]
    with pytest.raises(ValueError, match="exceeds"):
        crop_by_box(pts, [1, 0, 0], [0, 1, 1])
    k = CameraIntrinsics.from_fovy(4, 3, 60.0)
    with pytest.raises(ValueError, match="does not match"):
        depth_to_points(np.zeros((4, 4)), k)
    with pytest.raises(ValueError, match="both cam_pos and cam_mat"):
        depth_to_points(np.zeros((3, 4)), k, cam_pos=np.zeros(3))
