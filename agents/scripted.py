"""Scripted baselines in the spirit of OpenAD's robot demonstration: perceive, plan, move, act.

``scripted_policy(env_id)`` gives the env's baseline:

- :class:`~openad_gym.agents.scripted_touch.ScriptedTouchPolicy` (OpenADTouch-v0): a region
  point with a clear way in along its normal, approached from out along it, then pressed;
- :class:`~openad_gym.agents.scripted_grasp.ScriptedGraspPolicy` (OpenADGrasp-v0): a grasp
  planned on the view (:func:`~openad_gym.control.view_planner.plan_on_view`, as the env's own
  proposal is), made by the top-down or the horizontal motion
  (:mod:`~openad_gym.agents.grasp_motions`), then close, lift, and retry elsewhere on failure.

They read the observation and one privileged interface, ``env.unwrapped.perceived_scene()``
(envs/perceived_scene.py: the perceived, scored cloud placed at the object's pose) and
``env.unwrapped.tool_frame()``; an env without them is refused by name. Motion goes through the
env's own actions: world-frame tool-centre displacements (the mink IK controller does the rest),
then the yaw rate and the orientation entry where the action has them, the gripper last (-1
open, +1 closed). This module holds what the policies share.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np

from openad_gym.control.grasp_planner import GRASP_DEPTHS, TALL_REGION
from openad_gym.envs.config import EnvConfig
from openad_gym.transforms import tool_rotation_cs, yaw_of_cs


@dataclass(frozen=True)
class ScriptedConfig:
    """Distances (m), speeds and step counts of the scripted baselines."""

    max_step: float = 0.02          # tool motion of a unit action (the env's max_delta at reset)
    max_yaw_step: float = 0.15      # rad of a unit yaw action (the env's max_yaw_delta at reset)
    target_clip: float = 0.04       # the env keeps its commanded target this close to the tool (at reset)
    approach_height: float = 0.08   # come this far above the target first
    lift_height: float = 0.15       # Grasp: lift this far
    lift_speed: float = 0.5         # Grasp: fraction of max_step while lifting (0.25: 58% -> 67% oracle, 60 episodes)
    close_steps: int = 10           # Grasp: steps with the gripper closing before lifting
    descend_tol: float = 0.003      # Grasp: the descent ends this close (m) above the grasp height (or stalled)
    min_close_steps: int = 4        # Grasp: ... at least, once both pads touch
    lift_timeout: int = 35          # Grasp: a lift not yet a success after this many steps failed
    release_steps: int = 8          # Grasp: steps to open and rise after a failed lift
    max_attempts: int = 3           # Grasp: grasps tried per episode
    grasp_depths: tuple[float, ...] = GRASP_DEPTHS  # Grasp: top-down heights tried below a part's top (m)
    reach_tol: float = 0.008        # a waypoint counts as reached within this distance
    yaw_tol: float = 0.08           # rad
    phase_timeout: int = 50         # give up waiting for a waypoint after this many steps
    stall_steps: int = 6            # descend: stop when the tool moved < 2 mm over this many steps
    side_standoff: float = 0.12     # Grasp, horizontal: come in from this far out along the approach
    side_beside: float = 0.13       # Grasp, horizontal: pass this far (m) beside the body's axis on the way in
    top_clearance: float = 0.06     # Grasp, top-down: cross over the object this far above its top (0: off)
    tall_region: float = TALL_REGION  # Grasp, auto: a region this tall (m) is a body: grasp it from the side
    flip_steps: int = 12            # Grasp, auto: steps to turn the tool over before the horizontal approach
    gripper_open: float = -1.0
    gripper_close: float = 1.0


def scripted_policy(env_id: str, config: ScriptedConfig | None = None):
    """The scripted baseline of ``env_id`` (a Touch or a Grasp id)."""
    if "grasp" in env_id.lower():
        from openad_gym.agents.scripted_grasp import ScriptedGraspPolicy

        return ScriptedGraspPolicy(config)
    if "touch" in env_id.lower():
        from openad_gym.agents.scripted_touch import ScriptedTouchPolicy

        return ScriptedTouchPolicy(config)
    raise ValueError(f"no scripted baseline for env {env_id!r}: it names neither Touch nor Grasp")


def scripted_env_kwargs(env_id: str) -> dict[str, Any]:
    """Env keywords the baseline is evaluated with: Grasp turns the wrist, so it takes yaw."""
    return {"control_mode": "pd_ee_delta_pos_yaw"} if "grasp" in env_id.lower() else {}


INTERFACE = ("perceived_scene", "tool_frame")
CONFIG_FIELDS = ("max_delta", "max_yaw_delta", "target_clip", "control_mode", "grasp_approach")


def openad_env(env: gym.Env, config: ScriptedConfig) -> tuple[Any, EnvConfig, ScriptedConfig]:
    """The env under ``env``, its config, and ``config`` at the env's action scales.

    A scripted policy reads the env's documented interface: ``perceived_scene()`` and
    ``tool_frame()`` (envs/perceived_scene.py) and the :class:`~openad_gym.envs.config.EnvConfig`
    fields in :data:`CONFIG_FIELDS`; an env without them is refused, naming what it lacks."""
    u = env.unwrapped
    cfg = getattr(u, "cfg", None)
    missing = [n for n in INTERFACE if not callable(getattr(u, n, None))]
    missing += [f"cfg.{k}" for k in CONFIG_FIELDS if not hasattr(cfg, k)]
    if missing:
        raise TypeError(f"the scripted baselines run on OpenADTouch-v0 / OpenADGrasp-v0 (they read "
                        f"env.unwrapped.perceived_scene()); {type(u).__name__} lacks {', '.join(missing)}")
    c = cfg
    return u, c, replace(config, max_step=float(c.max_delta), max_yaw_step=float(c.max_yaw_delta),
                         target_clip=float(c.target_clip))


def gripper_to_world(tcp_yaw: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) from the top-down tool frame at yaw ``atan2(sin, cos)`` to the world.

    At yaw 0 the tool z axis is world -z and the tool x axis world -x (:mod:`openad_gym.transforms`).
    """
    return tool_rotation_cs(tcp_yaw)


def obs_yaw(obs: dict[str, np.ndarray]) -> float:
    """The top-down tool's yaw (rad) from ``obs["tcp_yaw"]`` (cos, sin)."""
    return yaw_of_cs(obs["tcp_yaw"])


def pick_target(obs: dict[str, np.ndarray]) -> np.ndarray:
    """Observation-only target (gripper frame): the best region point nearest the centroid."""
    centroid = np.asarray(obs["region_centroid"], dtype=float)
    pts = obs.get("region_points")
    if pts is None:
        return centroid
    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    scores = np.asarray(obs.get("region_scores", np.ones(len(pts))), dtype=float).reshape(-1)
    good = scores >= 0.5 * scores.max() if scores.size else np.ones(len(pts), bool)
    cand = pts[good]
    return cand[np.argmin(np.linalg.norm(cand - centroid, axis=1))]


def region_target(obs: dict[str, np.ndarray]) -> np.ndarray:
    """Where :func:`pick_target` points, in the observation's world frame (a view too sparse to plan on)."""
    tcp = np.asarray(obs["tcp_pos"], dtype=float)
    return tcp + gripper_to_world(np.asarray(obs["tcp_yaw"])) @ pick_target(obs)


class Phase:
    """The current phase of a scripted motion: its name, steps in it and the tool's path in it."""

    def __init__(self, cfg: ScriptedConfig, name: str = "approach") -> None:
        self.cfg = cfg
        self.advance(name)

    def advance(self, name: str) -> None:
        self.name, self.steps, self.history = name, 0, []

    def tick(self, tcp: np.ndarray) -> None:
        self.steps += 1
        self.history.append(tcp)

    def reached(self, tcp: np.ndarray, goal: np.ndarray, yaw_gap: float | None = None) -> bool:
        """Within ``reach_tol`` of ``goal`` (and ``yaw_tol`` of the yaw, when given), or timed out."""
        close = np.linalg.norm(goal - tcp) < self.cfg.reach_tol
        if close and yaw_gap is not None:
            close = abs(yaw_gap) < self.cfg.yaw_tol
        return bool(close or self.steps > self.cfg.phase_timeout)

    def stalled(self) -> bool:
        """The tool moved less than 2 mm over the last ``stall_steps`` steps."""
        n = self.cfg.stall_steps
        return len(self.history) > n and float(np.linalg.norm(self.history[-1] - self.history[-1 - n])) < 0.002


class Steering:
    """A mirror of the env's commanded target, steered to a goal.

    The env moves its commanded target by each action (kept within ``target_clip`` of the tool),
    so a policy steers that target, not the measured tool: steering the tool itself would wind
    the target up and make the arm oscillate."""

    def __init__(self, cfg: ScriptedConfig, tcp: np.ndarray) -> None:
        self.cfg = cfg
        self.command = np.asarray(tcp, dtype=float).copy()

    def move(self, goal: np.ndarray, tcp: np.ndarray) -> np.ndarray:
        """The action's (dx, dy, dz) entries toward ``goal``; the mirror follows them."""
        move = np.clip((goal - self.command) / self.cfg.max_step, -1.0, 1.0)
        clip = self.cfg.target_clip
        self.command = np.clip(self.command + self.cfg.max_step * move, tcp - clip, tcp + clip)
        return move
