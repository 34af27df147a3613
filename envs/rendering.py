"""Rendering: ``rgb_array`` (with the predicted goal region tinted red), ``depth_array``, ``human``.

Frames come from the scene camera through a ``mujoco.Renderer`` rebound whenever the scene's
model was rebuilt; ``human`` opens MuJoCo's passive viewer (needs a display). Nothing here is
part of the observation.
"""

from __future__ import annotations

import os

import gymnasium
import mujoco
import numpy as np

from openad_gym.envs.observations import project_scores
from openad_gym.transforms import object_to_world

RENDER_MODES = ("rgb_array", "depth_array", "human")


class EnvRenderer:
    """Renders the scene for one ``render_mode`` at ``size`` (width, height)."""

    def __init__(self, render_mode: str | None, size: tuple[int, int], mask: bool = True) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"unknown render_mode {render_mode!r}; use one of {RENDER_MODES} or None")
        self.render_mode = render_mode
        self.size = size
        self.mask = bool(mask)
        self._renderer = None
        self._renderer_model = None
        self._viewer = None
        self._viewer_model = None

    def render(self, scene, view=None):
        """The frame of ``render_mode`` (``None`` for ``human``); ``view`` gives the tinted region."""
        if self.render_mode == "human":
            return self._human(scene)
        w, h = self.size
        if self._renderer is None or self._renderer_model is not scene.model:
            self._close_renderer()
            self._renderer = mujoco.Renderer(scene.model, height=h, width=w)
            self._renderer_model = scene.model
        r, cam = self._renderer, scene.camera_id
        if self.render_mode == "depth_array":
            return self._depth(r, scene, cam)
        r.update_scene(scene.data, camera=cam)
        rgb = r.render().copy()
        if self.mask and view is not None:
            rgb = self._overlay_mask(rgb, self._depth(r, scene, cam), scene, view)
        return rgb

    @staticmethod
    def _depth(r: mujoco.Renderer, scene, cam: int) -> np.ndarray:
        r.enable_depth_rendering()
        r.update_scene(scene.data, camera=cam)
        depth = r.render().copy()
        r.disable_depth_rendering()
        return depth

    @staticmethod
    def _overlay_mask(rgb: np.ndarray, zbuf: np.ndarray, scene, view) -> np.ndarray:
        """Tint the pixels where the goal region is seen (red, by score)."""
        from openad_gym.perception.camera import CameraIntrinsics

        h, w = zbuf.shape
        k = CameraIntrinsics.from_model(scene.model, scene.camera_id, w, h)
        pos, mat = scene.object_frame()
        world = object_to_world(view.points, pos, mat)
        cam_pos = scene.data.cam_xpos[scene.camera_id]
        cam_mat = scene.data.cam_xmat[scene.camera_id].reshape(3, 3)
        mask = project_scores(world, view.scores, zbuf.astype(np.float64), cam_pos, cam_mat, k.fx, k.fy, k.cx,
                              k.cy, tolerance=0.02)[0]
        mask = _dilate(mask, max(1, w // 160))
        alpha = (mask.astype(np.float64) / 255.0 * 0.7)[..., None]
        red = np.array([255.0, 30.0, 30.0])
        return (rgb * (1 - alpha) + red * alpha).astype(np.uint8)

    def _human(self, scene):
        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            gymnasium.logger.warn("render_mode='human' needs a display; none found (DISPLAY unset)")
            return None
        import mujoco.viewer

        if self._viewer is None or self._viewer_model is not scene.model:
            if self._viewer is not None:
                self._viewer.close()
            self._viewer = mujoco.viewer.launch_passive(scene.model, scene.data)
            self._viewer_model = scene.model
        self._viewer.sync()
        return None

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
            self._renderer_model = None

    def close(self) -> None:
        self._close_renderer()
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
            self._viewer_model = None


def _dilate(mask: np.ndarray, r: int) -> np.ndarray:
    """Grey dilation of a (H, W) uint8 image by a (2r+1) square (fills the gaps between splats)."""
    out = mask.copy()
    for dr in range(-r, r + 1):
        for dc in range(-r, r + 1):
            out = np.maximum(out, np.roll(np.roll(mask, dr, axis=0), dc, axis=1))
    return out
