"""The grasp proposal: a grasp planned on the perceived, scored cloud, for the observation.

With ``grasp_proposal=True`` (OpenADGrasp-v0's default, ``envs/registration.py: ENV_DEFAULTS``)
the Grasp observation carries the grasp :func:`~openad_gym.control.view_planner.plan_on_view`
finds on what the env perceived: the detector's scores (or the ground truth under
``perception="oracle"``) on the camera's cloud, its unseen back filled in by mirroring
(:func:`~openad_gym.control.grasp_planner.complete_by_symmetry`). It reads nothing the policy
could not see: the same cloud the region summary comes from. Two entries:

- ``grasp_offset`` (3,): the proposed tool-centre position minus the tool centre, gripper frame (m);
- ``grasp_plan`` (4,): the yaw still to turn (rad / (pi/2), in [-1, 1]; the gripper is symmetric
  under half a turn), the width of the part between the pads (/ the stroke), the mean goal
  score of what the pads will meet, and 1 if the plan is feasible (0: the best region point).

Where the gripper may come horizontally (``grasp_approach="side"`` or ``"auto"``) the plan may be a
horizontal grasp around a body (the scripted planner's choice, ``choose_approach``), and a third
entry says which: ``grasp_side`` (1,), 1 for horizontal. The yaw to turn is then within a whole
turn (``grasp_plan[0]`` in units of pi rad): a horizontal tool's palm faces one way.

With ``proposal_near=True`` a further entry, ``grasp_near`` (4,), says how far the controller's
commanded target is from the proposed grasp, in the world axes an action moves that target along,
on the scale a grasp is decided at: ``tanh((proposal - command) / NEAR_SCALE)`` and ``tanh(yaw to
turn / NEAR_YAW)``. The raw offset is in the gripper frame and spans tens of centimetres: a
network would have to rotate it by the tool's yaw and, once it is normalised, resolve the few
millimetres that separate "there" from "almost there" in a sliver of its range; here those
millimetres span the whole range of tanh, in the action's own axes.

The plan is made in the object frame whenever the view changes (reset, re-perception) and again
after a failed grasp, away from the grasp centres already tried (``TriedGrasps``), so the policy is
offered another grasp, as the scripted baseline's retry is. A policy may follow it, correct it or
ignore it: the action is the same ``pd_ee_delta_pos_yaw_grasp`` move-turn-trigger.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from openad_gym.control.grasp_planner import GRASP_DEPTHS
from openad_gym.control.robot import MAX_OPENING
from openad_gym.control.view_planner import ScoredView, TriedGrasps, plan_on_view
from openad_gym.envs.observations import BIG
from openad_gym.envs.scene import ROBOT_BASE_XY
from openad_gym.transforms import object_to_world

NEAR_SCALE = 0.01
"""m: ``grasp_near``'s offset entries are ``tanh((proposal - commanded target) / NEAR_SCALE)``, world axes."""
NEAR_YAW = 0.1
"""rad: ``grasp_near``'s yaw entry is ``tanh(yaw to turn / NEAR_YAW)``."""


def proposal_space() -> dict[str, spaces.Box]:
    """The observation entries of the grasp proposal."""
    return {
        "grasp_offset": spaces.Box(-BIG, BIG, (3,), dtype=np.float32),
        "grasp_plan": spaces.Box(np.array([-1.0, 0.0, 0.0, 0.0], np.float32), np.ones(4, np.float32), dtype=np.float32),
    }


def side_space() -> dict[str, spaces.Box]:
    """The observation entry of a proposal that may be horizontal (``grasp_approach`` side or auto)."""
    return {"grasp_side": spaces.Box(0.0, 1.0, (1,), dtype=np.float32)}


def near_space() -> dict[str, spaces.Box]:
    """The observation entry of ``proposal_near``."""
    return {"grasp_near": spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)}


def near_entry(proposal: np.ndarray, command: np.ndarray, turn: float) -> dict[str, np.ndarray]:
    """``grasp_near`` from the proposed tool-centre position and the commanded target (world, m)
    and the yaw to turn (rad)."""
    gap = (np.asarray(proposal, dtype=float) - np.asarray(command, dtype=float)) / NEAR_SCALE
    fine = np.tanh(np.append(gap, turn / NEAR_YAW))
    return {"grasp_near": fine.astype(np.float32)}


def half_turn(angle: float) -> float:
    """``angle`` wrapped to [-pi/2, pi/2) (a two-finger gripper's yaw is the same half a turn on)."""
    return float((angle + np.pi / 2) % np.pi - np.pi / 2)


def full_turn(angle: float) -> float:
    """``angle`` wrapped to [-pi, pi) (a horizontal tool's approach direction is not symmetric)."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def yaw_of(mat: np.ndarray) -> float:
    """Yaw (rad) of a rotation matrix's x axis about the vertical."""
    return float(np.arctan2(mat[1, 0], mat[0, 0]))


@dataclass(frozen=True)
class GraspProposal:
    """A planned grasp in the object frame (it moves with the object): top-down, or horizontal
    (``side``: the tool's approach is along the yaw, as ``grasp_approach`` side/auto turn it)."""

    centre: np.ndarray  # (3,) tool-centre position, object frame
    yaw: float          # rad, relative to the object's yaw
    width: float        # m between the pads' contacts
    score: float        # mean goal score of what the pads meet
    feasible: bool
    side: bool = False

    def turn(self, tcp_yaw: float, obj_mat: np.ndarray) -> float:
        """The yaw (rad) the tool still has to turn: within half a turn for a top-down grasp (the
        pads are symmetric), a whole turn for a horizontal one (the palm side matters)."""
        gap = yaw_of(obj_mat) + self.yaw - tcp_yaw
        return full_turn(gap) if self.side else half_turn(gap)

    def world_centre(self, obj_pos: np.ndarray, obj_mat: np.ndarray) -> np.ndarray:
        """The proposed tool-centre position in the world."""
        return np.asarray(obj_pos, dtype=float) + np.asarray(obj_mat, dtype=float) @ self.centre

    def entries(self, tcp_pos: np.ndarray, tcp_mat: np.ndarray, tcp_yaw: float, obj_pos: np.ndarray,
                obj_mat: np.ndarray) -> dict[str, np.ndarray]:
        """The observation entries for the tool at ``tcp_pos``/``tcp_mat`` and the object's pose."""
        centre = self.world_centre(obj_pos, obj_mat)
        offset = np.clip(tcp_mat.T @ (centre - tcp_pos), -BIG, BIG).astype(np.float32)
        turn = self.turn(tcp_yaw, obj_mat) / (np.pi if self.side else np.pi / 2)
        plan = np.array([turn, min(self.width / MAX_OPENING, 1.0), min(max(self.score, 0.0), 1.0),
                         float(self.feasible)], dtype=np.float32)
        return {"grasp_offset": offset, "grasp_plan": plan}


def propose_grasp(points: np.ndarray, scores: np.ndarray, obj_pos: np.ndarray, obj_mat: np.ndarray,
                  centre_local: np.ndarray, camera_pos: np.ndarray, table_z: float, tcp_yaw: float,
                  tried: TriedGrasps | None = None, approach: str = "top", base_xy: np.ndarray = ROBOT_BASE_XY,
                  depths: tuple[float, ...] = GRASP_DEPTHS) -> GraspProposal:
    """The proposal on a scored cloud (object frame ``points``, their goal ``scores``): the world
    view handed to :func:`~openad_gym.control.view_planner.plan_on_view`, the plan taken back to
    the object frame. ``centre_local``: the object's bounding-box centre (object frame); ``tried``:
    the world tool-centre positions of the grasps already tried (None: none); ``base_xy``: the
    robot base (world x, y)."""
    world = object_to_world(np.asarray(points, dtype=float), obj_pos, obj_mat)
    centre = obj_pos + obj_mat @ np.asarray(centre_local, dtype=float)
    view = ScoredView(world, np.asarray(scores, dtype=float), centre, np.asarray(camera_pos, dtype=float),
                      float(table_z), np.asarray(base_xy, dtype=float))
    plan = plan_on_view(view, tcp_yaw, tried or TriedGrasps(), approach=approach, depths=depths).chosen
    local = obj_mat.T @ (np.asarray(plan.centre, dtype=float) - obj_pos)
    yaw = plan.yaw - yaw_of(obj_mat)
    return GraspProposal(local, full_turn(yaw) if plan.side else half_turn(yaw), float(plan.width),
                         float(plan.region_score), bool(plan.feasible), bool(plan.side))
