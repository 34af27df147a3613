"""OpenADGrasp-v0's scripted baseline: plan on the view, come to the grasp, close, lift, retry.

The plan is :func:`~openad_gym.control.view_planner.plan_on_view` on the perceived view
(``env.unwrapped.perceived_scene()``), the planner the env's own proposal comes from: top-down,
horizontal (``grasp_approach="side"``) or whichever promises more (``"auto"``). The motion to it
is :class:`~openad_gym.agents.grasp_motions.TopGrasp` or ``SideGrasp``. Then:

- with the gripper in the action (``pd_ee_delta_pos_yaw``): close (``close_steps``, or sooner once
  both pads touch), lift slowly; a lift not yet a success within ``lift_timeout`` steps is let
  go (open, rise) and another grasp is planned away from the ones tried (up to ``max_attempts``);
- under the grasp primitive (``pd_ee_delta_pos_yaw_grasp``): one trigger, and the env closes,
  lifts and holds in that step; if the episode goes on, that grasp failed, and the next is
  planned away from it.

After a failed horizontal grasp the fingers still straddle the body: the tool first backs
straight out along its axis, clear of it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from openad_gym.agents.grasp_motions import SideGrasp, TopGrasp
from openad_gym.agents.scripted import Phase, ScriptedConfig, Steering, obs_yaw, openad_env, region_target
from openad_gym.control.grasp_planner import SIDE_PAD_REACH, side_clearance
from openad_gym.control.view_planner import TriedGrasps, ViewPlan, plan_on_view
from openad_gym.envs.config import GRASP_PRIMITIVE
from openad_gym.transforms import wrap_angle

MOTION_PHASES = ("approach", "flip", "over", "descend")


class ScriptedGraspPolicy:
    """Plan, approach, close, lift, retry (see the module doc)."""

    name = "scripted-grasp"

    def __init__(self, config: ScriptedConfig | None = None) -> None:
        self.config = config or ScriptedConfig()

    @property
    def side(self) -> bool:
        """Whether the current grasp is horizontal."""
        return isinstance(self.motion, SideGrasp)

    def reset(self, env: gym.Env, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        self.env, env_cfg, self.cfg = openad_env(env, self.config)
        self.approach = env_cfg.grasp_approach
        self.primitive = env_cfg.control_mode == GRASP_PRIMITIVE
        self.turns = env_cfg.control_mode != "pd_ee_delta_pos"  # the action has a yaw rate
        self.phase = Phase(self.cfg)
        self.steer = Steering(self.cfg, obs["tcp_pos"])
        self.tried = TriedGrasps()  # observation frame
        self.attempts = 1
        self.target: np.ndarray | None = None  # observation frame; None: from the region summary
        self.target_yaw: float | None = None
        self.motion: TopGrasp | SideGrasp = TopGrasp(self.cfg, None)
        self.plan: ViewPlan | None = None
        self.back_out: np.ndarray | None = None
        self.lift_z = 0.0
        self._plan(obs)

    def _plan(self, obs: dict[str, np.ndarray]) -> None:
        """Plan a grasp on the env's current view, away from the grasps already tried."""
        scene = self.env.perceived_scene()
        self.can_replan = scene.plannable  # without a view there is nothing to plan again on
        if not self.can_replan:
            return
        self.plan = plan = plan_on_view(scene.scored_view(), obs_yaw(obs), self.tried, self.approach,
                                        self.cfg.grasp_depths, turn=self.turns, tall_region=self.cfg.tall_region)
        chosen, top = plan.chosen, float(plan.cloud[:, 2].max())
        self.target = chosen.centre
        self.target_yaw = float(chosen.yaw) if self.turns else None
        if chosen.side:
            direction = np.array([np.cos(chosen.yaw), np.sin(chosen.yaw), 0.0])
            self.motion = SideGrasp(self.cfg, top, direction, side_clearance(plan.cloud, chosen.centre),
                                    auto=self.approach == "auto", origin=scene.origin)
        else:
            self.motion = TopGrasp(self.cfg, top)

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        tcp = np.asarray(obs["tcp_pos"], dtype=float)
        target = self.target if self.target is not None else region_target(obs)
        self.phase.tick(tcp)
        goal, grip = self._step(obs, tcp, target)
        return self._action(goal, tcp, grip, obs)

    def _step(self, obs: dict[str, np.ndarray], tcp: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
        c, ph = self.cfg, self.phase
        if self.back_out is not None:  # out of a failed horizontal grasp the way the tool came in
            if np.linalg.norm(self.back_out - tcp) < 2 * c.reach_tol or ph.stalled():
                self.back_out = None
            else:
                return self.back_out, c.gripper_open
        if ph.name in MOTION_PHASES:
            goal, there = self.motion.step(ph, tcp, target, self._yaw_gap(obs), self._horizontal())
            if there:
                self.lift_z = float(tcp[2])
                ph.advance("close")
            return goal, c.gripper_open
        hold = np.array([target[0], target[1], self.lift_z])
        if ph.name == "close" and self.primitive:
            if ph.steps == 1:  # one trigger: the env closes, lifts and holds in that step
                return hold, c.gripper_close
            # still running, so that grasp failed (the env opened, rose and holds the tool there)
            self.steer = Steering(self.cfg, tcp)
            self.tried.add(target)
            self._retry(obs, tcp)
            return tcp, c.gripper_open
        if ph.name == "close":
            pads = np.asarray(obs["gripper"])
            if ph.steps >= c.close_steps or (pads[1] > 0 and pads[2] > 0 and ph.steps >= c.min_close_steps):
                ph.advance("lift")
            return hold, c.gripper_close
        above = np.array([tcp[0], tcp[1], self.lift_z + 0.05])
        if ph.name == "release":  # a failed lift: open, rise, then plan another grasp
            if ph.steps >= c.release_steps:
                self._retry(obs, tcp)
            return above, c.gripper_open
        if ph.steps > c.lift_timeout and self.attempts < c.max_attempts and self.can_replan:
            self.tried.add(target)
            ph.advance("release")
            return above, c.gripper_open
        # lift slowly, straight up from where the grasp closed
        self.lift_z = min(self.lift_z + c.lift_speed * c.max_step, float(target[2]) + c.lift_height)
        return np.array([tcp[0], tcp[1], self.lift_z]), c.gripper_close

    def _retry(self, obs: dict[str, np.ndarray], tcp: np.ndarray) -> None:
        """Another grasp: back out of a horizontal one first, plan away from the tried ones."""
        self.attempts += 1
        if self.side:
            axis = self.env.tool_frame()[1][:, 2].copy()
            axis[2] = 0.0
            if np.linalg.norm(axis) >= 0.5:  # the tool is horizontal: straight back along its axis
                self.back_out = tcp - axis / np.linalg.norm(axis) * (self.motion.body_radius + SIDE_PAD_REACH)
                self.phase.history = []
        self._plan(obs)
        self.phase.advance("approach")

    def _yaw_gap(self, obs: dict[str, np.ndarray]) -> float | None:
        return None if self.target_yaw is None else wrap_angle(self.target_yaw - obs_yaw(obs))

    def _horizontal(self) -> bool:
        """Whether the tool is horizontal (its x axis vertical)."""
        return bool(abs(self.env.tool_frame()[1][2, 0]) > 0.9)

    def _action(self, goal: np.ndarray, tcp: np.ndarray, grip: float, obs: dict[str, np.ndarray]) -> np.ndarray:
        """World displacement, then the yaw rate and the orientation entry (where the action has them), the gripper."""
        entries = [*self.steer.move(goal, tcp)]
        if self.turns:
            rate = 0.0
            if self.target_yaw is not None and self.phase.name in self.motion.turning and self.back_out is None:
                rate = float(np.clip(self._yaw_gap(obs) / self.cfg.max_yaw_step, -1.0, 1.0))
            entries.append(rate)
        if self.approach == "auto":  # backing out of a failed horizontal grasp, the tool stays horizontal
            horizontal = self.back_out is not None or (self.side and self.phase.name != "approach")
            entries.append(1.0 if horizontal else -1.0)
        return np.asarray([*entries, grip], dtype=np.float32)
