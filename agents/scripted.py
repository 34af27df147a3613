"""A scripted baseline in the spirit of OpenAD's robot demonstration: perceive, pick, move, act.

The policy reads only the observation (``state`` entries every obs mode carries): the predicted
goal region (its centroid, its K best points and its outward normal, all in the gripper frame)
and the tool-centre position. At each step it

1. picks a target on the region: the best-scored region point nearest the region's centroid
   (a real surface point; the centroid of a ring such as a handle can lie in the air);
2. **Touch**: comes to a point a few cm out along the region normal, then moves in along the
   normal until the env reports success;
3. **Grasp**: comes above the target with the gripper open (choosing the yaw, when the action
   has a yaw entry, so the fingers close across the region's narrow side), descends to it,
   closes, and lifts.

Motion goes through the env's own actions (the mink IK controller turns the end-effector
displacement into joint targets). Gripper-frame vectors are turned into world vectors with the
tool's yaw (``tcp_yaw``), the tool pointing straight down (tool z = world -z, tool x = world -x
at yaw 0; ``openad_gym.control.ik``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np


@dataclass
class ScriptedConfig:
    """Distances (m), step counts and action conventions of the scripted baseline."""

    max_step: float = 0.02          # end-effector displacement of a unit action (env default)
    standoff: float = 0.06          # Touch: approach point this far out along the normal
    pregrasp_height: float = 0.10   # Grasp: come this far above the target first
    grasp_depth: float = 0.01       # Grasp: go this far below the target point (pads envelop it)
    lift_height: float = 0.15       # Grasp: lift this far
    close_steps: int = 8            # Grasp: steps with the gripper closing before lifting
    reach_tol: float = 0.012        # a waypoint counts as reached within this distance
    phase_timeout: int = 45         # give up waiting for a waypoint after this many steps
    gripper_open: float = -1.0      # last action entry: -1 opens the gripper fully
    gripper_close: float = 1.0      # ... +1 closes it (opening = max * (1 - a) / 2)


def gripper_to_world(tcp_yaw: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) from the top-down tool frame at yaw ``atan2(sin, cos)`` to the world."""
    c, s = float(tcp_yaw[0]), float(tcp_yaw[1])
    n = np.hypot(c, s) or 1.0
    c, s = c / n, s / n
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return rz @ np.diag([-1.0, 1.0, -1.0])


def _tool_rotation(obs: dict[str, np.ndarray]) -> np.ndarray:
    if "tcp_yaw" in obs:
        return gripper_to_world(np.asarray(obs["tcp_yaw"]))
    return np.eye(3)  # an env that gives its vectors in world axes


def pick_target(obs: dict[str, np.ndarray]) -> np.ndarray:
    """The region point to go to (gripper frame): the best point nearest the centroid."""
    centroid = np.asarray(obs["region_centroid"], dtype=float)
    pts = obs.get("region_points")
    if pts is None:
        return centroid
    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    scores = np.asarray(obs.get("region_scores", np.ones(len(pts))), dtype=float).reshape(-1)
    good = scores >= 0.5 * scores.max() if scores.size else np.ones(len(pts), bool)
    cand = pts[good]
    return cand[np.argmin(np.linalg.norm(cand - centroid, axis=1))]


class ScriptedPolicy:
    """The perceive-pick-move baseline for OpenADTouch-v0 and OpenADGrasp-v0 (see module doc)."""

    def __init__(self, env_id: str, config: ScriptedConfig | None = None):
        self.env_id = env_id
        self.task = "grasp" if "grasp" in env_id.lower() else "touch"
        self.cfg = config or ScriptedConfig()
        self.name = f"scripted-{self.task}"
        self.phase = "approach"
        self.steps_in_phase = 0
        self.latched: np.ndarray | None = None
        self.yaw_dims = 0

    # Policy protocol ----------------------------------------------------------------------------
    def reset(self, env: gym.Env, obs: Any, info: dict[str, Any]) -> None:
        shape = env.action_space.shape or (4,)
        self.yaw_dims = max(0, shape[0] - 4)
        env_cfg = getattr(env.unwrapped, "cfg", None)
        value = getattr(env_cfg, "max_delta", None)
        if isinstance(value, (int, float)) and value > 0:
            self.cfg.max_step = float(value)
        self.phase = "approach" if self.task == "touch" else "pregrasp"
        self.steps_in_phase = 0
        self.latched = None

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        rot = _tool_rotation(obs)
        tcp = np.asarray(obs["tcp_pos"], dtype=float)
        target_w = tcp + rot @ pick_target(obs)
        normal_w = rot @ np.asarray(obs.get("region_normal", np.array([0.0, 0.0, -1.0])), dtype=float)
        self.steps_in_phase += 1
        if self.task == "touch":
            goal, grip = self._touch(tcp, target_w, normal_w)
        else:
            goal, grip = self._grasp(obs, tcp, target_w)
        return self._action(goal - tcp, grip, obs)

    # Phases -------------------------------------------------------------------------------------
    def _advance(self, phase: str) -> None:
        self.phase, self.steps_in_phase = phase, 0

    def _reached(self, tcp: np.ndarray, goal: np.ndarray) -> bool:
        return bool(np.linalg.norm(goal - tcp) < self.cfg.reach_tol or self.steps_in_phase > self.cfg.phase_timeout)

    def _touch(self, tcp: np.ndarray, target: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, float]:
        n = normal / (np.linalg.norm(normal) or 1.0)
        if n[2] < -0.2:  # a downward-facing region cannot be met from above: come from the side
            n = np.array([n[0], n[1], 0.0]) / (np.linalg.norm(n[:2]) or 1.0)
        if self.phase == "approach":
            goal = target + self.cfg.standoff * n
            if self._reached(tcp, goal):
                self._advance("press")
            return goal, self.cfg.gripper_close
        return target - 0.01 * n, self.cfg.gripper_close  # push slightly past the surface

    def _grasp(self, obs: dict[str, np.ndarray], tcp: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
        c = self.cfg
        up = np.array([0.0, 0.0, 1.0])
        if self.phase == "pregrasp":
            goal = target + c.pregrasp_height * up
            if self._reached(tcp, goal):
                self._advance("descend")
            return goal, c.gripper_open
        if self.phase == "descend":
            goal = target - c.grasp_depth * up
            if self._reached(tcp, goal):
                self.latched = goal
                self._advance("close")
            return goal, c.gripper_open
        if self.phase == "close":
            if self.steps_in_phase >= c.close_steps:
                self._advance("lift")
            return self.latched, c.gripper_close
        return self.latched + c.lift_height * up, c.gripper_close

    # Action -------------------------------------------------------------------------------------
    def _action(self, delta_world: np.ndarray, grip: float, obs: dict[str, np.ndarray]) -> np.ndarray:
        """World displacement, then the yaw rate (``pd_ee_delta_pos_yaw``), the gripper last."""
        move = np.clip(delta_world / self.cfg.max_step, -1.0, 1.0)
        yaw = [self._yaw_command(obs)] + [0.0] * (self.yaw_dims - 1) if self.yaw_dims else []
        return np.asarray([*move, *yaw, grip], dtype=np.float32)

    def _yaw_command(self, obs: dict[str, np.ndarray]) -> float:
        """Turn so the fingers (closing along tool y) close across the region's narrow side."""
        if self.task != "grasp" or self.phase not in ("pregrasp",):
            return 0.0
        extent = np.asarray(obs.get("region_extent", np.zeros(3)), dtype=float)
        # fingers close along tool y: if the region is wider along y than along x, turn 90 degrees
        return 1.0 if extent[1] > 1.2 * extent[0] else 0.0
