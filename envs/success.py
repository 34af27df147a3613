"""Success checks for Touch and Grasp, scored by the object library's one labelling function.

Contacts between the gripper's finger geoms and the object's geoms are read from MuJoCo's contact
list, mapped into the object frame and scored with the object library's labelling function
(:func:`goal_scores`: the affordance's column of ``ObjectInstance.soft_labels``; with the
surface normals there, so an inner wall and the outer wall at the same place are told apart).
Nothing here re-derives labels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from openad_gym.objects.base import ObjectInstance
from openad_gym.objects.labelling import soft_scores
from openad_gym.transforms import world_to_object
from openad_gym.vocabulary import AFFORDANCES

REGION_THRESHOLD = 0.5
"""A contact point is in the goal region when its ground-truth score is at least this."""

LIFT_HEIGHT = 0.05
"""Grasp: the object must rise this far (m) above its resting height."""

HOLD_TIME = 0.5
"""Grasp: seconds the lifted grasp must last."""


@dataclass
class Contacts:
    """Finger-object contacts of one step: world points, which finger (pad index), goal scores."""

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    finger: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    scores: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pad: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # the finger geom is a pad

    @property
    def count(self) -> int:
        return int(len(self.points))

    def in_region(self) -> np.ndarray:
        """Boolean per contact: ground-truth goal score >= ``REGION_THRESHOLD``."""
        return self.scores >= REGION_THRESHOLD

    def summary(self) -> dict:
        """Plain-python summary for ``info["contacts"]``."""
        n_fingers = int(self.finger.max()) + 1 if self.count else 0
        return {
            "count": self.count,
            "in_region": int(self.in_region().sum()),
            "max_score": float(self.scores.max()) if self.count else 0.0,
            "fingers": sorted(int(f) for f in set(self.finger.tolist())) if n_fingers else [],
            "pads": sorted(int(f) for f in set(self.finger[self.pad].tolist())) if n_fingers else [],
            "points": self.points.round(5).tolist(),
            "scores": self.scores.round(4).tolist(),
        }


class ContactReader:
    """Reads finger-object contacts from ``MjData`` and scores them for one affordance.

    ``finger_geoms`` is a list of geom-id groups, one per finger; ``pad_geoms`` the pad geom of
    each finger (the grasping surfaces); ``object_geoms`` the object's geom ids; ``object_body``
    the body whose frame is the object frame.
    """

    def __init__(self, model: mujoco.MjModel, finger_geoms: list[list[int]], object_geoms: list[int],
                 object_body: int, pad_geoms: list[int] | None = None) -> None:
        self.model = model
        self.object_body = object_body
        self._finger_of = np.full(model.ngeom, -1, dtype=np.int64)
        for k, group in enumerate(finger_geoms):
            self._finger_of[np.asarray(group, dtype=np.int64)] = k
        self._is_object = np.zeros(model.ngeom, dtype=bool)
        self._is_object[np.asarray(object_geoms, dtype=np.int64)] = True
        self.n_fingers = len(finger_geoms)
        self._is_pad = np.zeros(model.ngeom, dtype=bool)
        if pad_geoms is not None:
            self._is_pad[np.asarray(pad_geoms, dtype=np.int64)] = True

    def read(self, data: mujoco.MjData, obj: ObjectInstance, affordance: str) -> Contacts:
        """The current finger-object contacts with their ground-truth scores for ``affordance``."""
        n = data.ncon
        if n == 0:
            return Contacts()
        geom = data.contact.geom[:n]
        g1, g2 = geom[:, 0], geom[:, 1]
        f1, f2 = self._finger_of[g1], self._finger_of[g2]
        o1, o2 = self._is_object[g1], self._is_object[g2]
        hit = ((f1 >= 0) & o2) | ((f2 >= 0) & o1)
        hit &= data.contact.dist[:n] <= 1e-3  # active (penetrating or touching), not just in margin
        if not hit.any():
            return Contacts()
        finger = np.where(f1 >= 0, f1, f2)[hit]
        finger_geom = np.where(f1 >= 0, g1, g2)[hit]
        # The object's own surface point and outward normal at each contact: MuJoCo's contact
        # normal points from geom1 to geom2 and ``pos`` lies midway between the two surfaces.
        normal = np.array(data.contact.frame[:n][hit, :3])
        dist = np.array(data.contact.dist[:n][hit])
        obj_is_first = o1[hit]
        sign = np.where(obj_is_first, 1.0, -1.0)[:, None]
        points = np.array(data.contact.pos[:n][hit]) - sign * (dist[:, None] / 2.0) * normal
        outward = sign * normal
        scores = score_points(points, data, self.object_body, obj, affordance, normals_world=outward)
        return Contacts(points=points, finger=finger, scores=scores, pad=self._is_pad[finger_geom])


def score_points(points_world: np.ndarray, data: mujoco.MjData, object_body: int, obj: ObjectInstance,
                 affordance: str, normals_world: np.ndarray | None = None) -> np.ndarray:
    """Ground-truth score of ``affordance`` at world points on the object's surface.

    ``normals_world``: the outward surface normals there (e.g. contact normals); by default the
    object's analytic normals at the points.
    """
    mat = data.xmat[object_body].reshape(3, 3)
    local = world_to_object(points_world, data.xpos[object_body], mat)
    return goal_scores(obj, affordance, local, None if normals_world is None else normals_world @ mat)


def goal_scores(obj: ObjectInstance, affordance: str, points: np.ndarray,
                normals: np.ndarray | None = None) -> np.ndarray:
    """Ground-truth score of ``affordance`` at object-frame surface points (N, 3).

    Bit for bit the ``affordance`` column of ``obj.soft_labels(points, normals)``, labelled with
    that affordance's regions only (a column depends on its own regions alone). Without
    ``normals``, the analytic ones (``obj.normals_at``) are computed only when one of those
    regions has a normal condition: most have none, and the normals cost the most.
    """
    if obj.shape is not None:  # a mesh object: its labelled points (objects/mesh.py)
        return obj.soft_labels(points, normals)[:, AFFORDANCES.index(affordance)]
    regions = [r for r in obj.regions if r.affordance == affordance]
    if normals is None and any(r.normal is not None or r.inward or r.outward for r in regions):
        normals = obj.normals_at(points)
    return soft_scores(regions, points, normals)[:, AFFORDANCES.index(affordance)]


def touch_success(contacts: Contacts) -> bool:
    """Touch: some fingertip contact point lies in the goal region."""
    return bool(contacts.count and contacts.in_region().any())


def pads_in_region_count(contacts: Contacts, n_pads: int = 2) -> int:
    """How many pads have a pad contact with the object in the goal region."""
    if contacts.count == 0:
        return 0
    good = contacts.in_region() & contacts.pad
    return sum(bool(good[contacts.finger == k].any()) for k in range(n_pads))


def pads_in_region(contacts: Contacts, n_pads: int = 2) -> bool:
    """Both pads touch the object, each with a contact in the goal region."""
    return pads_in_region_count(contacts, n_pads) == n_pads


def both_pads_touch(contacts: Contacts, n_pads: int = 2) -> bool:
    """Both pads touch the object (anywhere)."""
    return contacts.count > 0 and all(bool((contacts.pad & (contacts.finger == k)).any()) for k in range(n_pads))


@dataclass
class GraspTracker:
    """Grasp success over time: pads in the region, object lifted ``lift`` m, for ``hold`` s."""

    dt: float
    lift: float = LIFT_HEIGHT
    hold: float = HOLD_TIME
    held_for: float = 0.0

    def reset(self) -> None:
        self.held_for = 0.0

    def update(self, grasped_in_region: bool, height_gain: float) -> bool:
        """Advance one control step; True once the lifted grasp has lasted ``hold`` seconds."""
        if grasped_in_region and height_gain >= self.lift:
            self.held_for += self.dt
        else:
            self.held_for = 0.0
        return self.held_for >= self.hold - 1e-9
