"""openad_gym.perception: depth cameras (GL render and GL-free ray cast), depth to points,
object crop, farthest point sampling, normalisation and a D435-like noise model (frame
transforms live in :mod:`openad_gym.transforms`)."""

from openad_gym.perception.camera import (
    CameraIntrinsics,
    DepthFrame,
    RayCastDepthCamera,
    RenderDepthCamera,
    make_depth_camera,
)
from openad_gym.perception.noise import DepthNoiseConfig, apply_depth_noise
from openad_gym.perception.pointcloud import (
    crop_by_box,
    crop_by_mask,
    depth_to_points,
    frame_points,
    object_points,
)
from openad_gym.perception.sampling import farthest_point_sample, normalize_cloud, sample_indices

__all__ = [
    "CameraIntrinsics", "DepthFrame", "RayCastDepthCamera", "RenderDepthCamera", "make_depth_camera",
    "DepthNoiseConfig", "apply_depth_noise", "crop_by_box", "crop_by_mask",
    "depth_to_points", "frame_points", "object_points", "farthest_point_sample",
    "normalize_cloud", "sample_indices",
]
