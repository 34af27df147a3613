"""OpenADGrasp-v0: grasp the object at the region the text goal names and lift it.

Goals: only the affordances a parallel gripper takes hold of (``GRASP_AFFORDANCES``: handles,
bodies, rims, caps, bag handles); "grasp the display" or "grasp the blade edge" names no grasp,
so goal sets are cut down to these (a goal of another affordance is a clear error).

Success: both pads touch the object with pad contacts in the goal region (ground-truth score at
least 0.5), the object is at least 5 cm above where it rested, and that has lasted 0.5 s.
Dense reward: staged (reach, align, close, lift, hold; envs/rewards.py).
"""

from __future__ import annotations

from openad_gym.envs.base import OpenADBaseEnv
from openad_gym.envs.rewards import GraspTerms, grasp_reward
from openad_gym.envs.success import Contacts, GraspTracker, pads_in_region_count, world_to_object


GRASP_AFFORDANCES: tuple[str, ...] = ("grasp", "wrap_grasp", "lift", "openable", "pourable")
"""What a Grasp goal may name: the regions a two-pad pinch or wrap can close on and lift by."""


class OpenADGraspEnv(OpenADBaseEnv):
    """Grasp and lift at the goal region (keywords: :class:`~openad_gym.envs.base.EnvConfig`)."""

    task_affordances = GRASP_AFFORDANCES

    def _reset_task(self) -> None:
        self._tracker = GraspTracker(dt=self.dt)
        self._terms: GraspTerms | None = None

    def tcp_distance(self) -> float:
        """Distance (m) from the tool centre (between the pads) to the ground-truth goal region."""
        pos, mat = self._object_pose()
        tcp = world_to_object(self.scene.tcp_pos[None], pos, mat)[0]
        return self.episode.truth.distance(tcp)

    def height_gain(self) -> float:
        """How far (m) the object is above where it rested."""
        pos, _ = self._object_pose()
        return float(pos[2] - self.episode.rest_height)

    def _evaluate(self, contacts: Contacts) -> tuple[bool, float]:
        pads = pads_in_region_count(contacts)
        grasped = pads == 2
        gain = self.height_gain()
        success = self._tracker.update(grasped, gain)
        holding = grasped and gain >= self._tracker.lift
        self._terms = GraspTerms(distance=self.tcp_distance(), pads_touching=pads, grasped=grasped,
                                 height_gain=gain, holding=holding, success=success)
        return success, grasp_reward(self.cfg.reward_mode, self._terms)

    def _task_info(self) -> dict:
        t = self._terms
        if t is None:
            return {"distance": self.tcp_distance(), "height_gain": self.height_gain(), "grasped": False,
                    "held_for": 0.0}
        return {"distance": t.distance, "height_gain": t.height_gain, "grasped": t.grasped,
                "held_for": self._tracker.held_for}
