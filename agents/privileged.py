"""Privileged teachers: policies that read the simulator's ground truth instead of the observation.

They are not agents (a robot has no ground truth): they are the ceiling a learned policy is
measured against (``openad-gym evaluate --policy ground-truth``).

- :class:`GroundTruthTouchPolicy`: OpenADTouch-v0's ground-truth toucher
  (:class:`~openad_gym.envs.scripted.ScriptedToucher`: a fingertip to a point deep in the true
  region, the gripper's path checked free on the object's exact shape), in the evaluator's protocol.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

GROUND_TRUTH = "ground-truth"
"""The ``--policy`` name of the privileged toucher."""


class GroundTruthTouchPolicy:
    """Touch the true goal region (OpenADTouch-v0 only); ``name``, ``reset``, ``act`` as every policy."""

    name = "ground-truth-touch"

    def __init__(self, env_id: str) -> None:
        if "touch" not in env_id.lower():
            raise ValueError(f"the {GROUND_TRUTH} teacher touches; env {env_id!r} is not a Touch env "
                             f"(use it with OpenADTouch-v0, or the scripted planner for Grasp)")
        self._toucher: Any = None

    def reset(self, env: gym.Env, obs: Any, info: dict[str, Any]) -> None:
        from openad_gym.envs.scripted import ScriptedToucher

        self._toucher = ScriptedToucher(env.unwrapped)
        self._toucher.reset()

    def act(self, obs: Any) -> np.ndarray:
        if self._toucher is None:
            raise RuntimeError("GroundTruthTouchPolicy.act before reset(env, obs, info)")
        return np.asarray(self._toucher.act(obs), dtype=np.float32)
