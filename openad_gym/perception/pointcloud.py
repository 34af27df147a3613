"""Depth images to point clouds, and cropping the object out of them.

Frames follow :mod:`openad_gym.perception.camera`: camera frame x right, y up, looking down -z;
``cam_mat`` columns are the camera axes in the world frame; depth is along the optical axis,
0 where there is no reading. Pixel indices are row-major flat indices into the (H, W) image.
Frame transforms (``camera_to_world``, ``world_to_frame``) live in :mod:`openad_gym.transforms`.
"""

from __future__ import annotations

import numpy as np

from openad_gym.perception.camera import CameraIntrinsics, DepthFrame, _ray_table
from openad_gym.transforms import camera_to_world


def depth_to_points(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    cam_pos: np.ndarray | None = None,
    cam_mat: np.ndarray | None = None,
    valid_only: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project a depth image; returns ``(points, pixel_index)``.

    Points are in the world frame when ``cam_pos`` and ``cam_mat`` are given, else in the camera
    frame. With ``valid_only`` only pixels with depth > 0 are returned (M, 3) with their flat pixel
    indices (M,); otherwise all H*W points (invalid ones at the camera centre) and ``arange(H*W)``.
    """
    depth = np.asarray(depth)
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise ValueError(
            f"depth shape {depth.shape} does not match intrinsics {intrinsics.height} x {intrinsics.width}"
        )
    if (cam_pos is None) != (cam_mat is None):
        raise ValueError("give both cam_pos and cam_mat (world frame) or neither (camera frame)")
    flat = depth.reshape(-1).astype(np.float64)
    flat = np.where(np.isfinite(flat), flat, 0.0)
    if valid_only:
        index = np.flatnonzero(flat > 0)
    else:
        index = np.arange(flat.size)
    points = _ray_table(intrinsics).rays[index] * flat[index, None]
    if cam_pos is not None:
        points = camera_to_world(points, cam_pos, cam_mat)
    return points, index


def frame_points(frame: DepthFrame, world: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """All valid points of a :class:`DepthFrame` and their pixel indices."""
    if world:
        return depth_to_points(frame.depth, frame.intrinsics, frame.cam_pos, frame.cam_mat)
    return depth_to_points(frame.depth, frame.intrinsics)


def crop_by_mask(
    points: np.ndarray, pixel_index: np.ndarray, mask: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Keep the points whose pixel is set in the (H, W) bool ``mask``; returns (points, pixel_index)."""
    keep = np.asarray(mask, dtype=bool).reshape(-1)[pixel_index]
    return points[keep], pixel_index[keep]


def crop_by_box(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Bool (N,) of the points inside the axis-aligned box ``[lo, hi]`` (same frame as the points)."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if np.any(lo > hi):
        raise ValueError(f"crop box lower corner {lo} exceeds upper corner {hi}")
    return np.all((points >= lo) & (points <= hi), axis=1)


def object_points(
    frame: DepthFrame, geom_ids: np.ndarray | list[int] | set[int], world: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """The points of a frame that see one of ``geom_ids`` (the object crop by segmentation)."""
    points, index = frame_points(frame, world=world)
    return crop_by_mask(points, index, frame.mask_of(geom_ids))
