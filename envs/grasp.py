"""OpenADGrasp-v0: grasp the object at the region the text goal names and lift it.

Goals: only the affordances the parallel gripper can take hold of (``GRASP_AFFORDANCES``:
handles, caps and lids, rims, bag handles; plus ``wrap_grasp`` with ``grasp_approach="side"`` or
``"auto"``, where the gripper may come horizontally and close around a body). "Grasp the display" or "grasp the blade" names no
grasp, and ``wrap_grasp`` (a bottle's, vase's or mug's body) is out of reach of a top-down pinch:
the fingers are 6.5 cm long and open 8.5 cm, so they neither reach a bottle's body past its
shoulder nor span a mug (the scripted baseline took 0 of 10 such goals); a horizontal gripper
closes around the body instead (``grasp_approach``, envs/config.py; a bowl's body, 12-20 cm
across, stays beyond the 8.5 cm stroke). Goal sets are cut down to these affordances; a goal of
another one is a clear error.

Success: both pads touch the object with pad contacts in the goal region (ground-truth score at
least 0.5), the object is at least 5 cm above where it rested, and that has lasted 0.5 s.
Dense reward: staged (reach, align, close, lift, hold; envs/rewards.py).

``control_mode="pd_ee_delta_pos_yaw_grasp"`` (the grasp primitive, docs/architecture.md; the default
here, ``envs/registration.py: ENV_DEFAULTS``, since the shipped policy was trained with it): the policy
moves and turns the open gripper (``dx, dy, dz, dyaw``) and decides when to grasp (last entry
> 0). A trigger is honoured only where perceived object points lie between the open pads
(``TRIGGER_GATE``, envs/grasp_gate.py); elsewhere it is an ordinary move that spends no attempt,
so exploration far from the object cannot use up the episode's grasps. The grasp itself is the
control mode's scripted motion inside that one step (``PRIMITIVE``, envs/control.py:
``GraspPrimitive``): close, lift, hold until success; each control period of it is evaluated
once. A failed grasp opens, rises, costs ``FAILED_GRASP_PENALTY`` and hands control back;
after ``MAX_GRASP_ATTEMPTS`` failures the primitive is spent (triggers are ignored) and the
episode runs on to its time limit, so failing never ends an episode early. Reward there: minus
the tool-centre distance to the region each step (a grasp step: where the trigger was given),
+10 on success.

``grasp_proposal=True`` (also a default here) adds the grasp planned on the perceived cloud to the
observation (envs/grasp_proposal.py): planned when the view changes (reset, re-perception) and
after a failed grasp, away from the grasps already tried (``_update_plan``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from openad_gym.control.grasp_planner import body_fits
from openad_gym.control.view_planner import TriedGrasps
from openad_gym.envs.base import GRASP_PRIMITIVE, OpenADBaseEnv
from openad_gym.envs.control import GraspPrimitive
from openad_gym.envs.goals import GRASP_UNREACHABLE
from openad_gym.envs.grasp_gate import TriggerGate
from openad_gym.envs.grasp_proposal import (GraspProposal, near_entry, near_space, proposal_space,
                                           propose_grasp, side_space)
from openad_gym.envs.registration import GRASP_ID
from openad_gym.envs.scene import ROBOT_BASE_XY
from openad_gym.envs.rewards import grasp_primitive_reward, grasp_reward
from openad_gym.envs.success import Contacts, GraspTracker, pads_in_region_count
from openad_gym.transforms import world_to_object

PRIMITIVE = GraspPrimitive()
MAX_GRASP_ATTEMPTS = 3
TRIGGER_GATE = TriggerGate()
FAILED_GRASP_PENALTY = 0.5


GRASP_AFFORDANCES: tuple[str, ...] = ("grasp", "lift", "openable", "pourable")
"""What a Grasp goal may name: the regions a top-down two-pad pinch can close on and lift by."""

SIDE_GRASP_AFFORDANCES: tuple[str, ...] = ("wrap_grasp",)
"""Added to the Grasp goals when the gripper may come from the side (``grasp_approach`` "side"/"auto")."""


def grasp_affordances(grasp_approach: str = "top") -> tuple[str, ...]:
    """The affordances a Grasp goal may name under ``grasp_approach``."""
    return GRASP_AFFORDANCES if grasp_approach == "top" else GRASP_AFFORDANCES + SIDE_GRASP_AFFORDANCES


class OpenADGraspEnv(OpenADBaseEnv):
    """Grasp and lift at the goal region (keywords: :class:`~openad_gym.envs.config.EnvConfig`)."""

    env_id = GRASP_ID
    task_affordances = GRASP_AFFORDANCES
    unreachable = GRASP_UNREACHABLE
    has_grasp_primitive = True

    def __init__(self, render_mode: str | None = None, **kwargs) -> None:
        self.proposal: GraspProposal | None = None  # planned on the current view (_update_plan)
        self.tried = TriedGrasps()  # world tool-centre positions of this episode's failed grasps
        self._replan = False  # a grasp failed: plan again, away from it
        super().__init__(render_mode=render_mode, **kwargs)
        if self.cfg.proposal_near and not self.cfg.grasp_proposal:
            raise ValueError("proposal_near=True adds the grasp proposal's offset on a fine scale; it needs "
                             "grasp_proposal=True, got grasp_proposal=False")

    def _affordances(self, cfg) -> tuple[str, ...]:
        return grasp_affordances(cfg.grasp_approach)

    def _task_drawable(self, episode) -> bool:
        """A body goal (``wrap_grasp``) only where a horizontal grasp can span the body at some height
        (the true region's slices, :func:`~openad_gym.control.grasp_planner.body_fits`): a mug or a
        vase wider than the stroke everywhere the tool can take it is drawn again, as a goal no
        finger can reach is."""
        if episode.goal.affordance not in SIDE_GRASP_AFFORDANCES:
            return True
        points, _ = episode.truth.world(*self.scene.object_frame())
        return body_fits(points, float(self.scene_cfg.table_top_z))

    def _reset_task(self) -> None:
        self._tracker = GraspTracker(dt=self.dt)
        self._attempts = 0
        self.tried = TriedGrasps()
        self._replan = False

    # Observation -------------------------------------------------------------------------------
    def _obs_extra_space(self) -> dict[str, spaces.Space]:
        extra = super()._obs_extra_space()
        if self.cfg.grasp_proposal:
            extra.update(proposal_space())
            if self.cfg.grasp_approach != "top":
                extra.update(side_space())
            if self.cfg.proposal_near:
                extra.update(near_space())
        return extra

    def _update_plan(self, view_changed: bool) -> None:
        """Plan the proposal when the view changed or a grasp failed (then away from it)."""
        if not self.cfg.grasp_proposal or not (view_changed or self._replan):
            return
        cfg, scene = self.scene_cfg, self.scene
        obj_pos, obj_mat = scene.object_frame()
        self.proposal = propose_grasp(self.view.points, self.view.scores, obj_pos, obj_mat, self.episode.centre_local,
                                      np.asarray(cfg.camera_pos, dtype=float), cfg.table_top_z, scene.tcp_yaw(),
                                      self.tried, approach=self.cfg.grasp_approach, base_xy=ROBOT_BASE_XY)
        self._replan = False

    def _get_obs_extra(self, obj_pos: np.ndarray, obj_mat: np.ndarray) -> dict[str, np.ndarray]:
        extra = super()._get_obs_extra(obj_pos, obj_mat)
        if self.cfg.grasp_proposal:
            scene, p = self.scene, self.proposal
            entries = p.entries(scene.tcp_pos, scene.tcp_mat, scene.tcp_yaw(), obj_pos, obj_mat)
            if self.cfg.grasp_approach != "top":
                entries["grasp_side"] = np.array([float(p.side)], dtype=np.float32)
            if self.cfg.proposal_near:
                unit = np.pi if p.side else np.pi / 2  # grasp_plan[0]'s unit (grasp_proposal.py)
                entries.update(near_entry(p.world_centre(obj_pos, obj_mat), self.control.target,
                                          float(entries["grasp_plan"][0]) * unit))
            extra.update(entries)
        return extra

    # Step --------------------------------------------------------------------------------------
    def _step_checked(self, a: np.ndarray):
        if (self.cfg.control_mode != GRASP_PRIMITIVE or a[-1] <= 0.0 or self._attempts >= MAX_GRASP_ATTEMPTS
                or not self._trigger_open()):
            return super()._step_checked(a)
        self._attempts += 1
        self._steps += 1
        self._tracker.reset()
        run = self.control.grasp(self.scene, self.failures, self._evaluate_period, PRIMITIVE)
        if run.released:  # the grasp failed: the next proposal keeps away from it
            self.tried.add(run.start)
            self._replan = True
            self._tracker.reset()
        return self._finish_step(run.failure, run.period)

    def _trigger_open(self) -> bool:
        """Whether perceived object points lie between the open pads (envs/grasp_gate.py)."""
        scene = self.scene
        obj_pos, obj_mat = scene.object_frame()
        points = obj_pos + self.view.points @ obj_mat.T
        return TRIGGER_GATE.open(points, scene.tcp_pos, scene.tcp_mat, scene.gripper.opening(scene.data))

    # Evaluation and reward ---------------------------------------------------------------------
    def tcp_distance(self) -> float:
        """Distance (m) from the tool centre (between the pads) to the ground-truth goal region."""
        pos, mat = self.scene.object_frame()
        tcp = world_to_object(self.scene.tcp_pos[None], pos, mat)[0]
        return self.episode.truth.distance(tcp)

    def height_gain(self) -> float:
        """How far (m) the object is above where it rested."""
        return float(self.scene.data.xpos[self.scene.object_body_id][2] - self.episode.rest_height)

    def evaluate(self, contacts: Contacts) -> dict[str, Any]:
        """``success`` (a lifted grasp in the region held long enough; ticks the hold tracker),
        ``distance`` (tool centre to the region, m), ``pads_touching`` (pads with a region
        contact), ``grasped`` (both), ``height_gain`` (m), ``holding`` (grasped and lifted),
        ``held_for`` (s) and ``grasp_attempts`` (primitive triggers honoured)."""
        pads = pads_in_region_count(contacts)
        grasped = pads == 2
        gain = self.height_gain()
        success = self._tracker.update(grasped, gain)
        return {"success": success, "distance": self.tcp_distance(), "pads_touching": pads, "grasped": grasped,
                "height_gain": gain, "holding": grasped and gain >= self._tracker.lift,
                "held_for": self._tracker.held_for, "grasp_attempts": self._attempts}

    def reward(self, facts: dict[str, Any], before: dict[str, Any]) -> float:
        mode = self.cfg.reward_mode
        if self.cfg.control_mode != GRASP_PRIMITIVE:
            return grasp_reward(mode, facts)
        if facts["grasp_attempts"] == before["grasp_attempts"]:  # no grasp this step
            return grasp_primitive_reward(mode, -facts["distance"], facts["success"])
        reward = grasp_primitive_reward(mode, -before["distance"], facts["success"])  # judged where it was triggered
        if not facts["success"] and mode == "dense":
            reward -= FAILED_GRASP_PENALTY
        return reward
