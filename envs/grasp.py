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
so exploration far from the object cannot use up the episode's grasps. The grasp itself is scripted inside that one step: close for ``PRIMITIVE_CLOSE_STEPS``
control periods, lift ``PRIMITIVE_LIFT`` m, hold until success or ``PRIMITIVE_HOLD_STEPS`` more
periods. A failed grasp opens, rises, costs ``FAILED_GRASP_PENALTY`` and hands control back;
after ``MAX_GRASP_ATTEMPTS`` failures the primitive is spent (triggers are ignored) and the
episode runs on to its time limit, so failing never ends an episode early. Reward there: minus
the tool-centre distance to the region each step, +10 on success.

``grasp_proposal=True`` (also a default here) adds the grasp planned on the perceived cloud to the
observation (envs/grasp_proposal.py), planned again after a failed grasp away from it.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from openad_gym.affordance.text import LRUCache
from openad_gym.control.grasp_planner import body_fits
from openad_gym.control.robot import MAX_OPENING
from openad_gym.envs.affordance_view import AffordanceView
from openad_gym.envs.base import GRASP_PRIMITIVE, OpenADBaseEnv
from openad_gym.envs.goals import GRASP_UNREACHABLE
from openad_gym.envs.grasp_gate import TriggerGate
from openad_gym.envs.grasp_proposal import (GraspProposal, near_entry, near_space, proposal_space, propose_grasp,
                                           side_space)
from openad_gym.envs.registration import GRASP_ID
from openad_gym.envs.rewards import GraspTerms, grasp_primitive_reward, grasp_reward
from openad_gym.envs.success import Contacts, GraspTracker, pads_in_region_count
from openad_gym.transforms import world_to_object

ROBOT_BASE_XY = np.zeros(2)
"""World (x, y) of the iiwa's base: a horizontal grasp's approaches are judged from it."""
FIRST_PLANS = 64
"""First proposals kept per view (a replayed scene snapshot is not planned again)."""
PRIMITIVE_CLOSE_STEPS = 8  # control periods (0.4 s) to close on the object
PRIMITIVE_LIFT = 0.08  # m the primitive raises the tool centre
PRIMITIVE_LIFT_STEPS = 10  # control periods of the lift
PRIMITIVE_HOLD_STEPS = 14  # control periods it may hold after the lift (success needs 10)
PRIMITIVE_RELEASE_STEPS = 6  # control periods to open and rise after a failed grasp
MAX_GRASP_ATTEMPTS = 3
TRIGGER_GATE = TriggerGate()
FAILED_GRASP_PENALTY = 0.5
PRIMITIVE_SQUEEZE = 0.02  # m the held opening is commanded inside the width the pads closed to
# (the scripted planner under the primitive, detector, 100 episodes from seed 5000: 0.006 m 50%,
# 0.02 m 65%; 60 from seed 1000: 0.006 46.7%, 0.012 48.3%, 0.02 53.3%; a shut command, 0.085,
# let a bottle's neck slip out of the pads in tests/test_grasp.py)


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
        super().__init__(render_mode=render_mode, **kwargs)
        self.proposal: GraspProposal | None = None  # planned on the current view when first observed
        self._tried: list[np.ndarray] = []  # world tool-centre positions of this episode's failed grasps
        self._first_plans = LRUCache(FIRST_PLANS)  # id(view) -> (view, planning inputs, its first proposal)
        if self.cfg.proposal_near and not self.cfg.grasp_proposal:
            raise ValueError("proposal_near=True adds the grasp proposal's offset on a fine scale; it needs "
                             "grasp_proposal=True, got grasp_proposal=False")
        if self.cfg.grasp_proposal:
            near = near_space() if self.cfg.proposal_near else {}
            side = side_space() if self.cfg.grasp_approach != "top" else {}
            self.observation_space = spaces.Dict({**self.observation_space.spaces, **proposal_space(), **side,
                                                  **near})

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
        self._terms: GraspTerms | None = None
        self._attempts = 0
        self._tried = []
        self.proposal = None

    def _current_proposal(self, obj_pos: np.ndarray, obj_mat: np.ndarray) -> GraspProposal:
        """The proposal on the current view (planned now if the view or the tried grasps changed)."""
        if self.proposal is None:
            cfg, scene = self.scene_cfg, self.scene
            key = (obj_pos.tobytes(), obj_mat.tobytes(), scene.tcp_yaw())
            memo = self._first_plans.get(id(self.view))
            if not self._tried and memo is not None and memo[0] is self.view and memo[1] == key:
                self.proposal = memo[2]  # a replayed scene snapshot: the same plan on the same inputs
            else:
                self.proposal = propose_grasp(self.view.points, self.view.scores, obj_pos, obj_mat,
                                              self.episode.centre_local, np.asarray(cfg.camera_pos, dtype=float),
                                              cfg.table_top_z, scene.tcp_yaw(), self._tried,
                                              approach=self.cfg.grasp_approach, base_xy=ROBOT_BASE_XY)
                if not self._tried:
                    self._first_plans.put(id(self.view), (self.view, key, self.proposal))
        return self.proposal

    def _set_view(self, view: AffordanceView) -> None:
        super()._set_view(view)
        self.proposal = None  # plan again on the new view

    def _observation(self, contacts: Contacts, obj_pos: np.ndarray | None = None,
                     obj_mat: np.ndarray | None = None) -> dict[str, np.ndarray]:
        obs = super()._observation(contacts, obj_pos, obj_mat)
        if self.cfg.grasp_proposal:
            if obj_pos is None:
                obj_pos, obj_mat = self.scene.object_frame()
            scene, p = self.scene, self._current_proposal(obj_pos, obj_mat)
            entries = p.entries(scene.tcp_pos, scene.tcp_mat, scene.tcp_yaw(), obj_pos, obj_mat)
            if self.cfg.grasp_approach != "top":
                entries["grasp_side"] = np.array([float(p.side)], dtype=np.float32)
            if self.cfg.proposal_near:
                unit = np.pi if p.side else np.pi / 2  # grasp_plan[0]'s unit (grasp_proposal.py)
                entries.update(near_entry(p.world_centre(obj_pos, obj_mat), self.control.target,
                                          float(entries["grasp_plan"][0]) * unit))
            obs.update(entries)
        return obs

    def _step_checked(self, a: np.ndarray):
        if (self.cfg.control_mode != GRASP_PRIMITIVE or a[-1] <= 0.0 or self._attempts >= MAX_GRASP_ATTEMPTS
                or not self._trigger_open()):
            return super()._step_checked(a)
        return self._grasp_primitive()

    def _trigger_open(self) -> bool:
        """Whether perceived object points lie between the open pads (envs/grasp_gate.py)."""
        scene = self.scene
        obj_pos, obj_mat = scene.object_frame()
        points = obj_pos + self.view.points @ obj_mat.T
        return TRIGGER_GATE.open(points, scene.tcp_pos, scene.tcp_mat, scene.gripper.opening(scene.data))

    def _grasp_primitive(self):
        """Close, lift and hold where the tool is (one env step); release and go on on failure.

        Each control period of the close-lift-hold is evaluated once (the hold tracker ticks once
        a period); a success ends it and is the step's outcome as evaluated there.
        """
        self._attempts += 1
        self._steps += 1
        scene, control = self.scene, self.control
        start = scene.tcp_pos
        up = np.array([0.0, 0.0, PRIMITIVE_LIFT])
        reward_start = -self.tcp_distance() if self.cfg.reward_mode == "dense" else 0.0
        targets = ([start] * PRIMITIVE_CLOSE_STEPS
                   + [start + up * (k + 1) / PRIMITIVE_LIFT_STEPS for k in range(PRIMITIVE_LIFT_STEPS)]
                   + [start + up] * PRIMITIVE_HOLD_STEPS)
        self._tracker.reset()
        failure, opening, evaluated = None, 0.0, None
        for k, target in enumerate(targets):
            if k == PRIMITIVE_CLOSE_STEPS:  # from now on squeeze a little inside the closed width
                opening = max(scene.gripper.opening(scene.data) - PRIMITIVE_SQUEEZE, 0.0)
            control.drive(scene, target, None, opening)  # yaw free: the gripper keeps the yaw it came with
            failure = self.failures.check(scene)
            if failure is not None:
                break
            contacts = self._read_contacts()
            success, reward = self._evaluate(contacts)
            if success:
                evaluated = (contacts, success, reward)
                break
        if evaluated is None and failure is None:
            self._tried.append(np.asarray(start, dtype=float).copy())
            self.proposal = None  # the next proposal keeps away from the grasps already tried
            for _ in range(PRIMITIVE_RELEASE_STEPS):
                control.drive(scene, start + up, None, MAX_OPENING)
            failure = self.failures.check(scene)
            self._tracker.reset()
            control.target = scene.tcp_pos
        obs, _, terminated, truncated, info = self._finish_step(failure, evaluated)
        success = info["is_success"]
        reward = grasp_primitive_reward(self.cfg.reward_mode, reward_start, success)
        if not success and self.cfg.reward_mode == "dense":
            reward -= FAILED_GRASP_PENALTY
        return obs, float(reward), terminated, truncated, info

    def tcp_distance(self) -> float:
        """Distance (m) from the tool centre (between the pads) to the ground-truth goal region."""
        pos, mat = self.scene.object_frame()
        tcp = world_to_object(self.scene.tcp_pos[None], pos, mat)[0]
        return self.episode.truth.distance(tcp)

    def height_gain(self) -> float:
        """How far (m) the object is above where it rested."""
        return float(self.scene.data.xpos[self.scene.object_body_id][2] - self.episode.rest_height)

    def _evaluate(self, contacts: Contacts) -> tuple[bool, float]:
        pads = pads_in_region_count(contacts)
        grasped = pads == 2
        gain = self.height_gain()
        success = self._tracker.update(grasped, gain)
        holding = grasped and gain >= self._tracker.lift
        self._terms = GraspTerms(distance=self.tcp_distance(), pads_touching=pads, grasped=grasped,
                                 height_gain=gain, holding=holding, success=success)
        if self.cfg.control_mode == GRASP_PRIMITIVE:
            return success, grasp_primitive_reward(self.cfg.reward_mode, -self._terms.distance, success)
        return success, grasp_reward(self.cfg.reward_mode, self._terms)

    def _task_info(self) -> dict:
        t = self._terms
        if t is None:
            return {"distance": self.tcp_distance(), "height_gain": self.height_gain(), "grasped": False,
                    "held_for": 0.0, "grasp_attempts": self._attempts}
        return {"distance": t.distance, "height_gain": t.height_gain, "grasped": t.grasped,
                "held_for": self._tracker.held_for, "grasp_attempts": self._attempts}
