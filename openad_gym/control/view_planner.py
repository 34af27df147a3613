"""Grasp planning on a perceived view: the one entry point the env's proposal and the scripted
grasp policies share (:func:`plan_on_view`).

A view is what one camera saw of the object, scored for the goal (:class:`ScoredView`, all in
one frame). Its unseen back is filled in by mirroring (:func:`complete_by_symmetry`), then the
top-down planner tries :data:`PLAN_YAWS` yaws over half a turn, the horizontal planner the
approaches off the line from the robot base, and under ``approach="auto"``
:func:`choose_approach` picks one. :class:`TriedGrasps` is the episode's record of grasps that
failed: a new plan keeps :data:`RETRY_EXCLUSION` away from them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from openad_gym.control.grasp_planner import (GRASP_DEPTHS, TALL_REGION, GraspPlan, choose_approach,
                                            complete_by_symmetry, plan_grasp, plan_side_grasp)

APPROACHES = ("top", "side", "auto")
PLAN_YAWS = 8
"""Yaws the top-down planner tries, evenly over half a turn about the tool's yaw at planning time."""
RETRY_EXCLUSION = 0.02
"""m a new grasp centre keeps from the grasps already tried this episode (horizontally, top-down)."""
SIDE_RETRY_STEP = 0.015
"""m a horizontal retry near a tried grasp moves up or down (alternating with each failure)."""


@dataclass
class TriedGrasps:
    """The tool-centre positions of this episode's failed grasps (in the planning frame)."""

    centres: list[np.ndarray] = field(default_factory=list)

    def add(self, centre: np.ndarray) -> None:
        self.centres.append(np.asarray(centre, dtype=float).copy())

    def clear(self) -> None:
        self.centres.clear()

    def __len__(self) -> int:
        return len(self.centres)

    def near(self, centre: np.ndarray) -> bool:
        """Whether ``centre`` lies within :data:`RETRY_EXCLUSION` of a tried grasp (3D)."""
        if not self.centres:
            return False
        return bool(np.linalg.norm(np.asarray(self.centres) - centre, axis=1).min() < RETRY_EXCLUSION)


@dataclass(frozen=True)
class ScoredView:
    """A perceived view in one frame: the camera's points and their goal scores, the object's
    bounding-box centre (the mirror anchor), the camera, the table height and the robot base."""

    points: np.ndarray
    scores: np.ndarray
    centre: np.ndarray
    camera: np.ndarray
    table_z: float
    base_xy: np.ndarray


@dataclass(frozen=True)
class ViewPlan:
    """The chosen grasp, the candidates it was chosen from, and the completed cloud it was planned on."""

    chosen: GraspPlan
    top: GraspPlan | None
    side: GraspPlan | None
    cloud: np.ndarray


def plan_on_view(view: ScoredView, tcp_yaw: float, tried: TriedGrasps, approach: str = "top",
                 depths: tuple[float, ...] = GRASP_DEPTHS, turn: bool = True, tall_region: float = TALL_REGION,
                 seed: int = 0) -> ViewPlan:
    """Plan a grasp on ``view`` away from ``tried``: top-down (``approach="top"``), horizontal
    (``"side"``) or whichever :func:`choose_approach` prefers (``"auto"``, a region
    ``tall_region`` m tall being a body). ``turn=False``: the tool keeps its yaw (an action
    without a yaw rate), so the top-down planner tries ``tcp_yaw`` alone."""
    if approach not in APPROACHES:
        raise ValueError(f"plan_on_view: unknown approach {approach!r}; use one of {APPROACHES}")
    points = np.asarray(view.points, dtype=float)
    scores = np.asarray(view.scores, dtype=float)
    full, full_scores = complete_by_symmetry(points, scores, view.centre, view.centre - view.camera)
    top = side = None
    if approach != "side":
        yaws = tcp_yaw + np.linspace(-np.pi / 2, np.pi / 2, PLAN_YAWS, endpoint=False) if turn else np.array([tcp_yaw])
        top = plan_grasp(full, full_scores, view.table_z, yaws, n_seen=len(points), seed=seed,
                         exclude=list(tried.centres) or None, exclusion=RETRY_EXCLUSION, depths=depths)
    chosen = top
    if approach != "top":
        side = plan_side_grasp(full, full_scores, view.table_z, np.asarray(view.base_xy, dtype=float))
        if tried.near(side.centre):  # a retry: another height than the grasps already tried
            lift = np.array([0.0, 0.0, SIDE_RETRY_STEP * (-1) ** len(tried)])
            side = GraspPlan(side.centre + lift, side.yaw, side.width, side.region_score, side.feasible, side=True)
        chosen = side if top is None else choose_approach(full, full_scores, len(points), top, side, tall_region)
    return ViewPlan(chosen, top, side, full)
