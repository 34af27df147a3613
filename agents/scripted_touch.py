"""OpenADTouch-v0's scripted baseline: come in along a region point's normal and press.

At reset the perceived view (``env.unwrapped.perceived_scene()``) gives a region point with a
clear way in along its outward normal (:func:`~openad_gym.control.grasp_planner.plan_touch`).
The tool goes to a point ``approach_height`` out along that normal, then in until it touches
(the env ends the episode on a contact in the region). A view too sparse to plan on leaves the
target to the observation's region summary, step by step (:func:`region_target`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from openad_gym.agents.scripted import Phase, ScriptedConfig, Steering, openad_env, region_target
from openad_gym.control.grasp_planner import plan_touch

PRESS_DEPTH = 0.01  # m past the surface the press aims at
TIP_DROP = 0.0175   # m the pad tips sit below the tool centre of the top-down tool


class ScriptedTouchPolicy:
    """Approach out along the normal, then press (see the module doc)."""

    name = "scripted-touch"

    def __init__(self, config: ScriptedConfig | None = None) -> None:
        self.config = config or ScriptedConfig()

    def reset(self, env: gym.Env, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        u, env_cfg, self.cfg = openad_env(env, self.config)
        self.extra = env.action_space.shape[0] - 4  # yaw (and orientation) entries, kept at 0
        self.phase = Phase(self.cfg)
        self.steer = Steering(self.cfg, obs["tcp_pos"])
        self.target: np.ndarray | None = None  # observation frame; None: from the region summary
        self.normal = np.array([0.0, 0.0, 1.0])
        scene = u.perceived_scene()
        if scene.plannable:
            self.target, self.normal = plan_touch(scene.points, scene.scores, scene.normals)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        tcp = np.asarray(obs["tcp_pos"], dtype=float)
        target = self.target if self.target is not None else region_target(obs)
        self.phase.tick(tcp)
        n = self.normal
        if self.phase.name == "approach":
            goal = target + self.cfg.approach_height * n
            if self.phase.reached(tcp, goal):
                self.phase.advance("press")
        else:  # aim into the surface; from above, the pad tips sit below the tool centre
            goal = target - PRESS_DEPTH * n + TIP_DROP * max(float(n[2]), 0.0) * np.array([0.0, 0.0, 1.0])
        move = self.steer.move(goal, tcp)
        return np.asarray([*move, *[0.0] * self.extra, self.cfg.gripper_close], dtype=np.float32)
