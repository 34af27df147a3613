"""A zoomed view of the object from the scene camera's own position, for perception at reset.

At RL image sizes the object covers a hundred-odd pixels of the full depth image, far fewer than
the 2048 points the detector expects. A real D435 streams 848 x 480, so the object would cover
thousands. Casting the full frame at that size costs tens of milliseconds; instead the camera is
turned toward the object's bounding sphere and its field of view narrowed to fit it, from the
**same optical centre**. The visible surface (the partial view) is therefore exactly the one the
full-resolution camera sees; only the pixels are spent on the object. The camera's pose and
field of view are restored afterwards (the turned axes are written to ``data.cam_xmat`` for
the capture alone).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from openad_gym.objects.base import ObjectInstance
from openad_gym.perception.camera import DepthFrame, RayCastDepthCamera
from openad_gym.transforms import look_at_mat

FILL_MARGIN = 1.08  # field of view this much wider than the bounding sphere


def zoomed_capture(model: mujoco.MjModel, data: mujoco.MjData, camera_id: int, obj_pos: np.ndarray,
                   obj_mat: np.ndarray, obj: ObjectInstance, resolution: int) -> DepthFrame:
    """A ``resolution`` x ``resolution`` ray-cast depth frame aimed at the object (see module doc)."""
    lo, hi = (np.asarray(b, dtype=float) for b in obj.bounds())
    centre = obj_pos + obj_mat @ ((lo + hi) / 2.0)
    radius = float(np.linalg.norm(hi - lo) / 2.0)
    cam_pos = np.array(data.cam_xpos[camera_id])
    dist = float(np.linalg.norm(centre - cam_pos))
    if dist <= radius * 1.05:
        # The object came so close (knocked toward the camera) that no narrowed view holds it:
        # keep the camera's own field of view, still aimed at the object, rather than fail a step.
        fovy = float(model.cam_fovy[camera_id])
    else:
        fovy = math.degrees(2.0 * math.asin(radius / dist)) * FILL_MARGIN
    # The frame is cast from data.cam_xmat: write the turned axes there for the capture. Setting
    # model.cam_quat instead would not do: MuJoCo does not recompute the pose of a camera on a
    # static body (the scene camera's mount) after compilation, so the view would stay unturned.
    saved_mat, saved_fovy = data.cam_xmat[camera_id].copy(), float(model.cam_fovy[camera_id])
    try:
        data.cam_xmat[camera_id] = look_at_mat(cam_pos, centre).ravel()
        model.cam_fovy[camera_id] = min(fovy, 170.0)
        # one capture per camera: the static-background cache would only cost (same image either way)
        camera = RayCastDepthCamera(model, camera_id, resolution, resolution, static_cache=False)
        frame = camera.capture(data)
    finally:
        data.cam_xmat[camera_id] = saved_mat
        model.cam_fovy[camera_id] = saved_fovy
    return frame


def capture_object(scene, obj: ObjectInstance, resolution: int):
    """The perception step's input: a zoomed frame of the scene's object at its current pose."""
    from openad_gym.envs.affordance_view import PerceptionFrame

    pos, mat = scene.object_frame()
    frame = zoomed_capture(scene.model, scene.data, scene.camera_id, pos, mat, obj, resolution)
    return PerceptionFrame(frame, scene.object_geom_ids, pos, mat)
