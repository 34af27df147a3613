"""What a scripted policy may read beyond the observation: the env's perceived view, placed.

``env.unwrapped.perceived_scene()`` (:class:`PerceivedScene`) is the one privileged interface of
the scripted baselines (agents/scripted*.py). It holds the cloud the env perceived and scored for
the goal (the detector's scores, or the ground truth under ``perception="oracle"``: the same
cloud the observation's region summary comes from), moved out of the object frame with the
object's pose, and the work cell's fixed geometry. The pose is what makes it privileged: the
observation gives the object's centre but not its orientation. Everything is in the
observation's world frame (the table centre at the origin), so it adds to ``obs["tcp_pos"]``
directly. ``env.unwrapped.tool_frame()`` gives the tool's orientation, which a horizontal tool's
observation does not carry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openad_gym.control.view_planner import ScoredView
from openad_gym.transforms import object_to_world

MIN_DISTINCT_POINTS = 12
"""Distinct (to the millimetre) perceived points below which a view is too sparse to plan on."""


@dataclass(frozen=True)
class PerceivedScene:
    """The perceived view in the observation's frame, and the geometry planning needs."""

    points: np.ndarray   # (N, 3) perceived surface points
    scores: np.ndarray   # (N,) their goal scores
    normals: np.ndarray  # (N, 3) their outward normals
    centre: np.ndarray   # (3,) the object's bounding-box centre
    camera: np.ndarray   # (3,) the depth camera
    table_z: float       # the table top's height
    base_xy: np.ndarray  # (2,) the robot base
    origin: np.ndarray   # (3,) the observation frame's origin in the world (the table centre)
    distinct: int        # distinct perceived points (object frame, to the millimetre)

    @property
    def plannable(self) -> bool:
        """Whether the camera saw enough of the object to plan on (:data:`MIN_DISTINCT_POINTS`)."""
        return self.distinct >= MIN_DISTINCT_POINTS

    def scored_view(self) -> ScoredView:
        """The view as :func:`~openad_gym.control.view_planner.plan_on_view` takes it."""
        return ScoredView(self.points, self.scores, self.centre, self.camera, self.table_z, self.base_xy)


def place_view(view, obj_pos: np.ndarray, obj_mat: np.ndarray, centre_local: np.ndarray, camera_pos: np.ndarray,
               table_top_z: float, base_xy: np.ndarray, origin: np.ndarray) -> PerceivedScene:
    """An :class:`~openad_gym.envs.affordance_view.AffordanceView` (object frame) placed at the
    object's pose, in the frame whose origin is ``origin`` (world)."""
    origin = np.asarray(origin, dtype=float)
    points = object_to_world(np.asarray(view.points), obj_pos, obj_mat) - origin
    centre = obj_pos + obj_mat @ np.asarray(centre_local, dtype=float) - origin
    return PerceivedScene(
        points=points, scores=np.asarray(view.scores, dtype=float), normals=np.asarray(view.normals) @ np.asarray(obj_mat).T,
        centre=centre, camera=np.asarray(camera_pos, dtype=float) - origin, table_z=float(table_top_z) - origin[2],
        base_xy=np.asarray(base_xy, dtype=float) - origin[:2], origin=origin,
        distinct=len(np.unique(np.asarray(view.points).round(3), axis=0)))
