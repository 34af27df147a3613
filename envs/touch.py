"""OpenADTouch-v0: bring the fingertips into contact with the region the text goal names.

Success: a finger contact point on the object whose ground-truth score for the goal's affordance
is at least 0.5 (the object library's labelling function decides). Dense reward: minus the
fingertip distance to the ground-truth region, a push penalty, +10 on success (envs/rewards.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from openad_gym.envs.base import OpenADBaseEnv
from openad_gym.envs.registration import TOUCH_ID
from openad_gym.envs.rewards import touch_reward
from openad_gym.envs.success import Contacts, touch_success
from openad_gym.transforms import world_to_object


class OpenADTouchEnv(OpenADBaseEnv):
    """Touch the goal region (see the module doc; keywords: :class:`~openad_gym.envs.config.EnvConfig`)."""

    env_id = TOUCH_ID

    def fingertip_distance(self) -> float:
        """Distance (m) from the nearer fingertip to the ground-truth goal region."""
        pos, mat = self.scene.object_frame()
        tips = world_to_object(self.scene.fingertips(), pos, mat)
        return self.episode.truth.distance_many(tips)

    def evaluate(self, contacts: Contacts) -> dict[str, Any]:
        """``success``, ``distance`` (nearer fingertip to the region, m) and ``object_shift`` (m the
        object moved on the table from where it rested)."""
        pos = self.scene.data.xpos[self.scene.object_body_id]
        return {"success": touch_success(contacts), "distance": self.fingertip_distance(),
                "object_shift": float(np.linalg.norm(pos[:2] - self.episode.rest_pos[:2]))}

    def reward(self, facts: dict[str, Any], before: dict[str, Any]) -> float:
        return touch_reward(self.cfg.reward_mode, facts)
