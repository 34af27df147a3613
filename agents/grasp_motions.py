"""The two ways the scripted grasp comes to its grasp: from above, or horizontally from the side.

Each motion takes the tool from wherever it is to the planned grasp centre with the gripper
open, phase by phase (:class:`~openad_gym.agents.scripted.Phase`), and says when it is there;
:class:`~openad_gym.agents.scripted_grasp.ScriptedGraspPolicy` then closes and lifts.

- :class:`TopGrasp`: rise clear of the object's top, come over the grasp ``approach_height``
  above it while turning to its yaw, then descend until within ``descend_tol`` of its height
  (flat parts, thin rims) or stalled.
- :class:`SideGrasp`: (under ``grasp_approach="auto"``, first to ``SIDE_HOME_TCP`` and turn the
  tool over there) down beside the body (``side_beside``), across behind it to a standoff point
  out along the approach, then in. The iiwa cannot hold a horizontal tool high up near its base,
  so it never crosses over the top.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from openad_gym.agents.scripted import Phase, ScriptedConfig
from openad_gym.control.grasp_planner import SIDE_FINGER_REACH, SIDE_PAD_REACH
from openad_gym.envs.control import SIDE_HOME_TCP

UP = np.array([0.0, 0.0, 1.0])


@dataclass
class TopGrasp:
    """From above (see the module doc); ``cloud_top``: the perceived top (None: no view planned on)."""

    cfg: ScriptedConfig
    cloud_top: float | None

    turning = ("approach", "descend")  # phases in which the tool turns to the grasp's yaw

    def step(self, phase: Phase, tcp: np.ndarray, target: np.ndarray, yaw_gap: float | None,
             horizontal: bool) -> tuple[np.ndarray, bool]:
        """The goal this step, and whether the tool is at the grasp."""
        c = self.cfg
        if phase.name == "approach":
            goal = target + c.approach_height * UP
            if c.top_clearance > 0 and self.cloud_top is not None:
                # cross over the object with the finger tips clear of its top, rising first
                safe = max(float(goal[2]), self.cloud_top + c.top_clearance)
                goal = np.array([goal[0], goal[1], safe])
                if (tcp[2] < safe - 0.02 and np.linalg.norm(goal[:2] - tcp[:2]) > 0.03
                        and phase.steps <= c.phase_timeout):
                    return np.array([tcp[0], tcp[1], safe]), False
            if phase.reached(tcp, goal, yaw_gap):
                phase.advance("descend")
            return goal, False
        down = tcp[2] - target[2] < c.descend_tol  # the height matters most (flat parts, thin rims)
        done = (phase.reached(tcp, target) and down) or phase.stalled() or phase.steps > c.phase_timeout
        return target, done


@dataclass
class SideGrasp:
    """Horizontally (see the module doc): ``direction`` is the approach's (world, unit, level),
    ``body_radius`` how far the body reaches out from the grasp centre at the wrist's height."""

    cfg: ScriptedConfig
    cloud_top: float
    direction: np.ndarray
    body_radius: float
    auto: bool         # the tool starts top-down and turns over first
    origin: np.ndarray  # the observation frame's origin (world): SIDE_HOME_TCP is a world point

    turning = ("over", "descend")

    def __post_init__(self) -> None:
        self.leg = 0  # of the way in: 0 beside the standoff point, 1 the standoff point, 2 in
        self.beside = np.zeros(3)

    def step(self, phase: Phase, tcp: np.ndarray, target: np.ndarray, yaw_gap: float | None,
             horizontal: bool) -> tuple[np.ndarray, bool]:
        c = self.cfg
        if phase.name == "approach":  # auto starts top-down: first over to SIDE_HOME_TCP (high up), turn there
            if self.auto and not horizontal:
                home = np.asarray(SIDE_HOME_TCP) - self.origin
                if np.linalg.norm(home - tcp) < 3 * c.reach_tol or phase.steps > c.phase_timeout:
                    phase.advance("flip")
                if np.linalg.norm(home[:2] - tcp[:2]) > 0.03:  # over there high up, then down
                    return np.array([home[0], home[1], max(float(tcp[2]), self.cloud_top + c.top_clearance)]), False
                return home, False
            phase.advance("over")
        if phase.name == "flip":
            if phase.steps >= c.flip_steps:
                phase.advance("over")
            return tcp, False
        if phase.name == "over":  # beside the body first, on the side the tool comes from
            return self._over(phase, tcp, target, yaw_gap), False
        return self._in(phase, tcp, target)

    def _over(self, phase: Phase, tcp: np.ndarray, target: np.ndarray, yaw_gap: float | None) -> np.ndarray:
        c = self.cfg
        u = np.array([-self.direction[1], self.direction[0], 0.0])
        start = phase.history[0] if phase.history else tcp
        u = u if (start - target)[:2] @ u[:2] >= 0 else -u
        self.beside = max(c.side_beside, self.body_radius + SIDE_FINGER_REACH) * u
        goal = target + self.beside
        goal[2] = target[2] + 0.02
        if phase.reached(tcp, goal, yaw_gap) or (np.linalg.norm(goal - tcp) < 3 * c.reach_tol
                                                 and phase.steps > c.phase_timeout // 2):
            phase.advance("descend")
            self.leg = 0
        return goal

    def _in(self, phase: Phase, tcp: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, bool]:
        """Back beside the standoff point, across behind the body to it, then in to the grasp centre."""
        c = self.cfg
        standoff = target - max(c.side_standoff, self.body_radius + SIDE_PAD_REACH) * self.direction
        legs = (standoff + self.beside, standoff)
        if self.leg < 2:
            goal = legs[self.leg]
            if phase.reached(tcp, goal) or np.linalg.norm(goal - tcp) < 2 * c.reach_tol:
                self.leg += 1
                phase.steps = 0
            return goal, False
        return target, phase.reached(tcp, target) or phase.stalled()
