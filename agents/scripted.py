"""A scripted baseline in the spirit of OpenAD's robot demonstration: perceive, plan, move, act.

At reset the policy takes the predicted region: the env's perceived cloud with its goal scores
(``env.unwrapped.view``: the detector's scores, or the ground truth under ``perception="oracle"``;
the same cloud the observation is built from), moved to the world frame with the object pose.
Where an env offers no cloud, it falls back to the observation's region summary (centroid and
top-K points in the gripper frame). Then:

- **Touch**: a region point with a clear way in along its normal (:func:`plan_touch`); come to a
  point out along the normal, then in until the env reports contact in the region.
- **Grasp**: a top-down grasp on the region (:func:`plan_grasp`: centre, yaw, height; the unseen
  back of the object filled in by mirroring the front through the object's centre); come above
  it with the gripper open, turning to the yaw when the action has a yaw entry
  (``control_mode="pd_ee_delta_pos_yaw"``), descend, close, lift. A lift that has not
  succeeded within ``lift_timeout`` steps is let go: open, rise, plan again on the current view
  away from the grasps already tried (up to ``max_attempts``). The way over the object keeps the
  finger tips ``top_clearance`` above its top (rising first), the descent ends within
  ``descend_tol`` of the grasp height (flat parts, thin rims).
- **Grasp from the side** (envs with ``grasp_approach="side"`` or ``"auto"``): a horizontal grasp
  around the region (:func:`plan_side_grasp`: the body's axis from a circle fit of the region's
  slice at pad height, an approach 30-60 degrees off the line from the robot base); down beside
  the body (``side_beside``), across behind it to a standoff point out along the approach, in,
  close, lift. Under
  ``"auto"`` the horizontal grasp is taken where it promises about as much region contact as the
  top-down one on a tall, round region (a body; ``tall_region``), or where the top-down grasp
  is infeasible; the tool first goes beside the placement area (``envs.control.SIDE_HOME_TCP``)
  top-down and turns over there.

Motion goes through the env's own actions: world-frame tool-centre displacements (the mink IK
controller does the rest), then the yaw rate if any, the gripper last (-1 open, +1 closed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from openad_gym.control.grasp_planner import (GRASP_DEPTHS, SIDE_FINGER_REACH, SIDE_PAD_REACH, TALL_REGION,
                                            GraspPlan, choose_approach, complete_by_symmetry, plan_grasp,
                                            plan_side_grasp, plan_touch, side_clearance)
from openad_gym.envs.config import GRASP_PRIMITIVE
from openad_gym.transforms import object_to_world, tool_rotation_cs, wrap_angle, yaw_of_cs


@dataclass
class ScriptedConfig:
    """Distances (m), speeds and step counts of the scripted baseline."""

    max_step: float = 0.02          # tool motion of a unit action (read from the env when it says)
    max_yaw_step: float = 0.15      # rad of a unit yaw action (read from the env when it says)
    target_clip: float = 0.04       # the env keeps its commanded target this close to the tool
    approach_height: float = 0.08   # come this far above the target first
    lift_height: float = 0.15       # Grasp: lift this far
    lift_speed: float = 0.5         # Grasp: fraction of max_step while lifting (0.25: 58% -> 67% oracle, 60 episodes)
    close_steps: int = 10           # Grasp: steps with the gripper closing before lifting
    descend_tol: float = 0.003      # Grasp: the descent ends this close (m) above the grasp height (or stalled)
    min_close_steps: int = 4        # Grasp: ... at least, once both pads touch
    lift_timeout: int = 35          # Grasp: a lift not yet a success after this many steps failed
    release_steps: int = 8          # Grasp: steps to open and rise after a failed lift
    max_attempts: int = 3           # Grasp: grasps tried per episode
    retry_exclusion: float = 0.02   # Grasp: a new grasp centre keeps this far (m) from tried ones
    grasp_depths: tuple[float, ...] = GRASP_DEPTHS  # Grasp: top-down heights tried below a part's top (m)
    snug_width: float | None = None  # Grasp: rank the narrowest part first (None) or the one nearest this width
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


def scripted_env_kwargs(env_id: str) -> dict[str, Any]:
    """Env keywords the baseline is evaluated with: Grasp turns the wrist, so it takes yaw."""
    return {"control_mode": "pd_ee_delta_pos_yaw"} if "grasp" in env_id.lower() else {}


def gripper_to_world(tcp_yaw: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) from the top-down tool frame at yaw ``atan2(sin, cos)`` to the world.

    At yaw 0 the tool z axis is world -z and the tool x axis world -x (:mod:`openad_gym.transforms`).
    """
    return tool_rotation_cs(tcp_yaw)


def _tool_rotation(obs: dict[str, np.ndarray]) -> np.ndarray:
    if "tcp_yaw" in obs:
        return gripper_to_world(np.asarray(obs["tcp_yaw"]))
    return np.eye(3)  # an env that gives its vectors in world axes


def _yaw(obs: dict[str, np.ndarray]) -> float:
    return yaw_of_cs(obs.get("tcp_yaw"))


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


def table_centre(env: gym.Env) -> np.ndarray:
    """The origin of the observation's world frame (the table centre), zeros where the env has none."""
    builder = getattr(env.unwrapped, "obs_builder", None)
    return np.asarray(getattr(builder, "table_centre", np.zeros(3)), dtype=float)


def perceived_cloud(env: gym.Env) -> tuple[np.ndarray, np.ndarray, np.ndarray, float] | None:
    """The env's perceived cloud in the observation's world frame (table-centred), its goal
    scores, its normals and the table height there; ``None`` when the env exposes no cloud
    (or the camera saw almost nothing of the object)."""
    u = env.unwrapped
    view = getattr(u, "view", None)
    if view is None or not hasattr(u, "object_pose"):
        return None
    pos, mat = u.object_pose()
    origin = table_centre(env)
    if len(np.unique(np.asarray(view.points).round(3), axis=0)) < 12:
        return None
    world = object_to_world(np.asarray(view.points), pos, mat) - origin
    normals = np.asarray(view.normals) @ np.asarray(mat).T
    table_z = float(getattr(getattr(u, "scene_cfg", None), "table_top_z", 0.0)) - origin[2]
    return world, np.asarray(view.scores, dtype=float), normals, table_z


def camera_position(env: gym.Env) -> np.ndarray | None:
    """The depth camera's position in the observation's world frame (table-centred), if known."""
    u = env.unwrapped
    cam = getattr(getattr(u, "scene_cfg", None), "camera_pos", None)
    if cam is None:
        return None
    origin = table_centre(env)
    return np.asarray(cam, dtype=float) - origin


class ScriptedPolicy:
    """The perceive-plan-move baseline for OpenADTouch-v0 and OpenADGrasp-v0 (see module doc)."""

    def __init__(self, env_id: str, config: ScriptedConfig | None = None):
        self.env_id = env_id
        self.task = "grasp" if "grasp" in env_id.lower() else "touch"
        self.cfg = config or ScriptedConfig()
        self.name = f"scripted-{self.task}"
        self.phase = "approach"
        self.steps_in_phase = 0
        self.yaw_dims = 0
        self.target: np.ndarray | None = None   # world (table-centred) target, None: from obs
        self.target_yaw: float | None = None
        self.approach_dir = np.array([0.0, 0.0, 1.0])
        self._history: list[np.ndarray] = []
        self._lift_z = 0.0
        self._env: gym.Env | None = None
        self._tried: list[np.ndarray] = []  # grasp centres tried this episode
        self._attempts = 0
        self._can_replan = False
        self.approach_mode = "top"   # the env's grasp_approach: "top" | "side" | "auto"
        self.side = False            # the current grasp plan is horizontal
        self._side_dir = np.array([1.0, 0.0, 0.0])
        self._cloud_top: float | None = None
        self.primitive = False       # the env's grasp primitive closes, lifts and holds in one step

    # Policy protocol ----------------------------------------------------------------------------
    def reset(self, env: gym.Env, obs: Any, info: dict[str, Any]) -> None:
        shape = env.action_space.shape or (4,)
        self.yaw_dims = max(0, shape[0] - 4)
        env_cfg = getattr(env.unwrapped, "cfg", None)
        for name, attr in (("max_step", "max_delta"), ("max_yaw_step", "max_yaw_delta"),
                           ("target_clip", "target_clip")):
            value = getattr(env_cfg, attr, None)
            if isinstance(value, (int, float)) and value > 0:
                setattr(self.cfg, name, float(value))
        self.phase, self.steps_in_phase, self._history = "approach", 0, []
        self.target, self.target_yaw = None, None
        self.approach_dir = np.array([0.0, 0.0, 1.0])
        self._command = np.asarray(obs["tcp_pos"], dtype=float).copy()
        self._env, self._tried, self._attempts = env, [], 1
        self.approach_mode = str(getattr(env_cfg, "grasp_approach", "top"))
        self.primitive = getattr(env_cfg, "control_mode", "") == GRASP_PRIMITIVE
        if self.approach_mode == "auto":
            self.yaw_dims = 1  # the entry after the yaw rate is the orientation (> 0 horizontal)
        self.side, self._cloud_top = False, None
        self._beside, self._leg = np.zeros(3), 0
        self._body_radius = 0.0
        self._back_out: np.ndarray | None = None
        if self.task == "touch":
            cloud = perceived_cloud(env)
            if cloud is not None:
                points, scores, normals, _ = cloud
                self.target, self.approach_dir = plan_touch(points, scores, normals)
        else:
            self._plan_grasp(obs)

    def _plan_grasp(self, obs: dict[str, np.ndarray]) -> None:
        """Plan a grasp on the env's current view, away from the grasps already tried."""
        cloud = perceived_cloud(self._env)
        self._can_replan = cloud is not None  # without a view there is nothing to plan again on
        if cloud is None:
            return
        points, scores, _, table_z = cloud
        now = _yaw(obs)
        yaws = now + np.linspace(-np.pi / 2, np.pi / 2, 8, endpoint=False) if self.yaw_dims else np.array([now])
        n_seen = len(points)
        if "object_pos" in obs:
            centre = np.asarray(obs["tcp_pos"], float) + _tool_rotation(obs) @ np.asarray(obs["object_pos"], float)
            if self.approach_mode != "top":  # the tool may be horizontal: its frame is no top-down yaw's
                centre = np.asarray(obs["tcp_pos"], float) + self._tcp_mat() @ np.asarray(obs["object_pos"], float)
            cam = camera_position(self._env)
            view = centre - cam if cam is not None else np.array([-1.0, 0.0, 0.0])
            points, scores = complete_by_symmetry(points, scores, centre, view)
        top = side = None
        if self.approach_mode != "side":
            top = plan_grasp(points, scores, table_z, yaws, n_seen=n_seen, exclude=self._tried,
                             exclusion=self.cfg.retry_exclusion, depths=self.cfg.grasp_depths,
                             snug_width=self.cfg.snug_width)
        plan = top
        if self.approach_mode != "top":
            side = self._plan_side(points, scores, table_z)
            plan = choose_approach(points, scores, n_seen, top, side, self.cfg.tall_region)
        self._cloud_top = float(points[:, 2].max())
        self.side = bool(plan.side)
        self.last_plans = {"top": top, "side": side, "chosen": plan}  # the candidates, for diagnosis
        self.target = plan.centre
        self.target_yaw = float(plan.yaw) if self.yaw_dims else None
        if self.side:
            self._side_dir = np.array([np.cos(plan.yaw), np.sin(plan.yaw), 0.0])
            self._body_radius = side_clearance(points, plan.centre)

    def _plan_side(self, points: np.ndarray, scores: np.ndarray, table_z: float) -> GraspPlan:
        """A horizontal grasp on the cloud (the robot base is the world origin)."""
        origin = table_centre(self._env)
        plan = plan_side_grasp(points, scores, table_z, -origin[:2])
        if self._tried:  # a retry: another height or approach than the grasps already tried
            tried = np.asarray(self._tried)
            if np.min(np.linalg.norm(tried - plan.centre, axis=1)) < self.cfg.retry_exclusion:
                plan = GraspPlan(plan.centre + np.array([0.0, 0.0, 0.015 * (-1) ** self._attempts]), plan.yaw,
                                 plan.width, plan.region_score, plan.feasible, side=True)
        return plan

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        tcp = np.asarray(obs["tcp_pos"], dtype=float)
        target = self.target if self.target is not None else tcp + _tool_rotation(obs) @ pick_target(obs)
        self.steps_in_phase += 1
        self._history.append(tcp)
        if self.task == "touch":
            goal, grip = self._touch(tcp, target)
        else:
            goal, grip = self._grasp(obs, tcp, target)
        return self._action(goal, tcp, grip, obs)

    # Phases -------------------------------------------------------------------------------------
    def _advance(self, phase: str) -> None:
        self.phase, self.steps_in_phase, self._history = phase, 0, []

    def _reached(self, tcp: np.ndarray, goal: np.ndarray, obs: dict[str, np.ndarray] | None = None) -> bool:
        close = np.linalg.norm(goal - tcp) < self.cfg.reach_tol
        if close and obs is not None and self.target_yaw is not None:
            close = abs(wrap_angle(self.target_yaw - _yaw(obs))) < self.cfg.yaw_tol
        return bool(close or self.steps_in_phase > self.cfg.phase_timeout)

    def _stalled(self) -> bool:
        n = self.cfg.stall_steps
        return len(self._history) > n and float(np.linalg.norm(self._history[-1] - self._history[-1 - n])) < 0.002

    def _touch(self, tcp: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
        n = self.approach_dir
        if self.phase == "approach":
            goal = target + self.cfg.approach_height * n
            if self._reached(tcp, goal):
                self._advance("press")
            return goal, self.cfg.gripper_close
        # aim 1 cm into the surface; from above, the pad tips sit 1.75 cm below the tool centre
        return target - 0.01 * n + 0.0175 * max(float(n[2]), 0.0) * np.array([0.0, 0.0, 1.0]), \
            self.cfg.gripper_close

    def _grasp(self, obs: dict[str, np.ndarray], tcp: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, float]:
        c = self.cfg
        up = np.array([0.0, 0.0, 1.0])
        if self._back_out is not None:  # out of a failed horizontal grasp the way the tool came in
            if np.linalg.norm(self._back_out - tcp) < 2 * c.reach_tol or self._stalled():
                self._back_out = None
            else:
                return self._back_out, c.gripper_open
        if self.side and self.phase in ("approach", "flip", "over", "descend"):
            return self._side_approach(obs, tcp, target)
        if self.phase == "approach":
            goal = target + c.approach_height * up
            if c.top_clearance > 0 and self._cloud_top is not None:
                # cross over the object with the finger tips clear of its top, rising first
                safe = max(float(goal[2]), self._cloud_top + c.top_clearance)
                goal = np.array([goal[0], goal[1], safe])
                if (tcp[2] < safe - 0.02 and np.linalg.norm(goal[:2] - tcp[:2]) > 0.03
                        and self.steps_in_phase <= c.phase_timeout):
                    return np.array([tcp[0], tcp[1], safe]), c.gripper_open
            if self._reached(tcp, goal, obs):
                self._advance("descend")
            return goal, c.gripper_open
        if self.phase == "descend":
            down = tcp[2] - target[2] < c.descend_tol  # the height matters most (flat parts, thin rims)
            if (self._reached(tcp, target) and down) or self._stalled() or self.steps_in_phase > c.phase_timeout:
                self._lift_z = float(tcp[2])
                self._advance("close")
            return target, c.gripper_open
        if self.phase == "close" and self.primitive:
            if self.steps_in_phase == 1:  # one trigger: the env closes, lifts and holds in that step
                return np.array([target[0], target[1], self._lift_z]), c.gripper_close
            # still running, so that grasp failed (the env opened, rose and holds the tool there):
            # plan away from it, steering from where the tool now is
            self._command = np.asarray(obs["tcp_pos"], dtype=float).copy()
            self._tried.append(np.asarray(target, dtype=float).copy())
            self._attempts += 1
            self._back_out_of_side_grasp(np.asarray(obs["tcp_pos"], dtype=float))
            self._plan_grasp(obs)
            self._advance("approach")
            return np.asarray(obs["tcp_pos"], dtype=float), c.gripper_open
        if self.phase == "close":
            pads = np.asarray(obs.get("gripper", np.zeros(3)))
            if self.steps_in_phase >= c.close_steps or (pads.size >= 3 and pads[1] > 0 and pads[2] > 0
                                                        and self.steps_in_phase >= c.min_close_steps):
                self._advance("lift")
            return np.array([target[0], target[1], self._lift_z]), c.gripper_close
        if self.phase == "release":  # a failed lift: open, rise, then plan another grasp
            if self.steps_in_phase >= c.release_steps:
                self._attempts += 1
                self._back_out_of_side_grasp(tcp)
                self._plan_grasp(obs)
                self._advance("approach")
            return np.array([tcp[0], tcp[1], self._lift_z + 0.05]), c.gripper_open
        if self.steps_in_phase > c.lift_timeout and self._attempts < c.max_attempts and self._can_replan:
            self._tried.append(np.asarray(target, dtype=float).copy())
            self._advance("release")
            return np.array([tcp[0], tcp[1], self._lift_z + 0.05]), c.gripper_open
        # lift slowly, straight up from where the grasp closed
        self._lift_z = min(self._lift_z + c.lift_speed * c.max_step, float(target[2]) + c.lift_height)
        return np.array([tcp[0], tcp[1], self._lift_z]), c.gripper_close

    def _side_approach(self, obs: dict[str, np.ndarray], tcp: np.ndarray,
                       target: np.ndarray) -> tuple[np.ndarray, float]:
        """Horizontal grasp: (auto: turn over out front), down beside the body, to the standoff point
        out along the approach, then in."""
        c = self.cfg
        from openad_gym.envs.control import SIDE_HOME_TCP

        origin = table_centre(self._env)
        standoff = target - max(c.side_standoff, self._body_radius + SIDE_PAD_REACH) * self._side_dir
        if self.phase == "approach":  # auto starts top-down: first over to SIDE_HOME_TCP (high up), turn there
            if self.approach_mode == "auto" and not self._is_horizontal():
                home = np.asarray(SIDE_HOME_TCP) - origin
                if np.linalg.norm(home - tcp) < 3 * c.reach_tol or self.steps_in_phase > c.phase_timeout:
                    self._advance("flip")
                if np.linalg.norm(home[:2] - tcp[:2]) > 0.03:  # over there high up, then down
                    return np.array([home[0], home[1], max(float(tcp[2]), self._cloud_top + c.top_clearance)]), \
                        c.gripper_open
                return home, c.gripper_open
            self._advance("over")
        if self.phase == "flip":
            if self.steps_in_phase >= c.flip_steps:
                self._advance("over")
            return tcp, c.gripper_open
        if self.phase == "over":  # beside the body first, on the side the tool comes from: the iiwa
            # cannot hold a horizontal tool high up near its base, so no crossing over the top
            u = np.array([-self._side_dir[1], self._side_dir[0], 0.0])
            start = self._history[0] if self._history else tcp
            u = u if (start - target)[:2] @ u[:2] >= 0 else -u
            self._beside = max(c.side_beside, self._body_radius + SIDE_FINGER_REACH) * u
            goal = target + self._beside
            goal[2] = target[2] + 0.02
            if self._reached(tcp, goal, obs) or (np.linalg.norm(goal - tcp) < 3 * c.reach_tol
                                                 and self.steps_in_phase > c.phase_timeout // 2):
                self._advance("descend")
                self._leg = 0
            return goal, c.gripper_open
        # back beside the standoff point, across behind the body to it, then in to the grasp centre
        if getattr(self, "_leg", 0) == 0:
            behind = standoff + self._beside
            if self._reached(tcp, behind) or np.linalg.norm(behind - tcp) < 2 * c.reach_tol:
                self._leg = 1
                self.steps_in_phase = 0
            return behind, c.gripper_open
        if self._leg == 1:
            if self._reached(tcp, standoff) or np.linalg.norm(standoff - tcp) < 2 * c.reach_tol:
                self._leg = 2
                self.steps_in_phase = 0
            return standoff, c.gripper_open
        if self._reached(tcp, target) or self._stalled():
            self._lift_z = float(tcp[2])
            self._advance("close")
        return target, c.gripper_open

    def _back_out_of_side_grasp(self, tcp: np.ndarray) -> None:
        """After a failed horizontal grasp the fingers still straddle the body: the next move
        backs straight out along the tool's axis, clear of it, before any other way in."""
        if not self.side:
            return
        axis = self._tcp_mat()[:, 2].copy()
        axis[2] = 0.0
        if np.linalg.norm(axis) < 0.5:  # not horizontal after all
            return
        self._back_out = tcp - axis / np.linalg.norm(axis) * (self._body_radius + SIDE_PAD_REACH)
        self._history = []

    def _tcp_mat(self) -> np.ndarray:
        """The tool frame's rotation (the gripper frame of the observation's vectors)."""
        scene = self._env.unwrapped.scene
        return np.asarray(scene.data.site_xmat[scene.tcp_site_id]).reshape(3, 3)

    def _is_horizontal(self) -> bool:
        u = self._env.unwrapped
        scene = getattr(u, "scene", None)
        if scene is None:
            return True
        x = scene.data.site_xmat[scene.tcp_site_id].reshape(3, 3)[:, 0]
        return bool(abs(x[2]) > 0.9)

    # Action -------------------------------------------------------------------------------------
    def _action(self, goal: np.ndarray, tcp: np.ndarray, grip: float, obs: dict[str, np.ndarray]) -> np.ndarray:
        """World displacement, then the yaw rate (``pd_ee_delta_pos_yaw``), the gripper last.

        The env moves a commanded target by each action (kept within ``target_clip`` of the
        tool), so the policy mirrors that target and steers it, not the measured tool, to the
        goal: steering the tool itself would wind the target up and make the arm oscillate.
        """
        move = np.clip((goal - self._command) / self.cfg.max_step, -1.0, 1.0)
        clip = self.cfg.target_clip
        self._command = np.clip(self._command + self.cfg.max_step * move, tcp - clip, tcp + clip)
        yaw: list[float] = []
        if self.yaw_dims:
            rate = 0.0
            turning = ("over", "descend") if self.side else ("approach", "descend")
            if self.target_yaw is not None and self.phase in turning and self._back_out is None:
                rate = float(np.clip(wrap_angle(self.target_yaw - _yaw(obs)) / self.cfg.max_yaw_step, -1.0, 1.0))
            yaw = [rate] + [0.0] * (self.yaw_dims - 1)
            if self.approach_mode == "auto":
                # backing out of a failed horizontal grasp, the tool stays horizontal until clear
                horizontal = self._back_out is not None or (self.side and self.phase not in ("approach",))
                yaw.append(1.0 if horizontal else -1.0)
        return np.asarray([*move, *yaw, grip], dtype=np.float32)
