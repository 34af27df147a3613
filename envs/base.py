"""The shared core of OpenADTouch-v0 and OpenADGrasp-v0: scene, goal, perception, control, obs.

One episode (design.md section 2): draw a category, an instance, a pose on the table and a goal
phrase from ``self.np_random``; rebuild the MuJoCo scene with the object; look at it with the
depth camera and score its surface for the goal (the detector, or the ground truth for the
``oracle`` ablation); then, each step, turn the action into a tool-centre target, run the mink
controller at 20 Hz, read the contacts and score them with the object library's labelling
function. Subclasses (the tasks) say what success and reward are.

Keywords (all ``gymnasium.make`` keywords go to :class:`~openad_gym.envs.config.EnvConfig`): see its fields.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from openad_gym.control.ik import IKConfig, IKController
from openad_gym.control.robot import MAX_OPENING
from openad_gym.envs.affordance_view import AffordancePerceiver, AffordanceView, ground_truth_in_region, moved_since
from openad_gym.envs.config import CONTROL_MODES, GRASP_PRIMITIVE, EnvConfig, check_placement
from openad_gym.envs.goals import UNREACHABLE, Goal, can_draw, goals_for_category, resolve_goal_set, restrict_goals
from openad_gym.envs.ground_truth import GroundTruthRegion
from openad_gym.envs.observations import ObservationBuilder, ObservationConfig, Proprio, RegionSummary, project_scores
from openad_gym.envs.scene import Scene, SceneConfig, ik_spec
from openad_gym.envs.success import ContactReader, Contacts
from openad_gym.envs.zoom import zoomed_capture
from openad_gym.memory import trim_heap
from openad_gym.objects.base import ObjectInstance
from openad_gym.perception.camera import make_depth_camera
from openad_gym.vocabulary import AFFORDANCES, CATEGORY_AFFORDANCES, check_category

RENDER_MODES = ("rgb_array", "depth_array", "human")
RESET_OPTIONS = ("category", "goal", "affordance", "object_params", "object_pose")
MAX_REDRAWS = 20
MIN_VISIBLE_GOAL_PIXELS = 8  # ground-truth goal pixels the reset view must hold (zoomed 96 x 96 view)


@dataclass
class Episode:
    """What an episode is about (fixed at reset)."""

    category: str
    goal: Goal
    obj: ObjectInstance
    rest_pos: np.ndarray
    rest_height: float
    centre_local: np.ndarray
    truth: GroundTruthRegion
    goal_embedding: np.ndarray | None = None
    reachable: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # truth indices


class OpenADBaseEnv(gymnasium.Env):
    """Robot + one object + a text goal; perception at reset, end-effector control at 20 Hz."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 20}
    task_affordances: tuple[str, ...] | None = None
    """The affordances this task can be scored on (``None``: all); goal sets are cut down to them."""
    has_grasp_primitive = False
    """Whether the task offers ``control_mode="pd_ee_delta_pos_yaw_grasp"`` (Grasp does)."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"unknown render_mode {render_mode!r}; use one of {RENDER_MODES} or None")
        self.render_mode = render_mode
        self.cfg = cfg = EnvConfig.from_kwargs(kwargs)
        self.scene_cfg = cfg.scene or SceneConfig()
        self.dt = self.scene_cfg.control_dt
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.goals = restrict_goals(resolve_goal_set(cfg.goal_set), self.task_affordances, type(self).__name__)
        self._category_goals = {c: goals_for_category(self.goals, c) for c in cfg.categories}
        self._drawable = tuple(c for c in cfg.categories if self._category_goals[c])
        if not self._drawable:
            raise ValueError(
                f"no category in {cfg.categories} has an affordance of the goal set {cfg.goal_set!r}"
            )
        self.detector = self._load_detector() if cfg.perception == "detector" else cfg.detector
        self.perceiver = AffordancePerceiver(cfg.perception, self.detector, cfg.label_set, cfg.num_points)
        self._text_encoder = self._load_text_encoder() if cfg.goal_embedding else None
        emb_dim = int(self._text_encoder.dim) if self._text_encoder is not None else 0
        w, h = cfg.image_size
        self.obs_cfg = ObservationConfig(obs_mode=cfg.obs_mode, top_k=cfg.top_k, num_points=cfg.num_points,
                                         image_width=w, image_height=h, goal_embedding_dim=emb_dim)
        table_centre = np.array([*self.scene_cfg.table_center, self.scene_cfg.table_top_z])
        self.obs_builder = ObservationBuilder(self.obs_cfg, table_centre)
        self.observation_space = self.obs_builder.space
        if cfg.control_mode == GRASP_PRIMITIVE and not self.has_grasp_primitive:
            raise ValueError(f"control_mode {GRASP_PRIMITIVE!r} is for OpenADGrasp-v0 only; "
                             f"use one of {CONTROL_MODES[:2]}")
        n_act = 4 if cfg.control_mode == "pd_ee_delta_pos" else 5
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), dtype=np.float32)

        self.scene = Scene(self.scene_cfg)
        self.controller = IKController(ik_spec(self.scene_cfg).compile(),
                                       IKConfig(dt=self.dt, iterations=cfg.ik_iterations))
        self.episode: Episode | None = None
        self.view: AffordanceView | None = None
        self.region: RegionSummary | None = None
        self._obs_camera = None
        self._renderer = None
        self._render_depth_renderer = None
        self._viewer = None
        self._camera_model = None
        self._last_obs: dict[str, np.ndarray] | None = None
        self._steps = 0
        self._n_perceptions = 0
        self._observable = False
        self._ended = False

    # Construction helpers ------------------------------------------------------------------------
    def _load_detector(self):
        if self.cfg.detector is not None:
            return self.cfg.detector
        from openad_gym.affordance.detector import AffordanceDetector

        try:
            return AffordanceDetector.load(self.cfg.checkpoint)
        except FileNotFoundError as err:
            raise FileNotFoundError(
                f"{err}\n(or make the env with perception='oracle' for ground-truth labels, or pass detector=...)"
            ) from None

    def _load_text_encoder(self):
        enc = getattr(self.detector, "text_encoder", None)
        if enc is not None:
            return enc
        from openad_gym.affordance.text import shared_text_encoder

        return shared_text_encoder("minilm")

    # Reset -------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"reset options must be a dict such as {{'category': 'Mug'}}, got {options!r}")
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset option {unknown[0]!r}; known: {', '.join(RESET_OPTIONS)}")
        # A drawn instance or pose whose goal region no finger can reach is drawn again (category
        # and goal stay as the options fix them); an instance fixed to the last detail is kept.
        fixed = "object_params" in options and "object_pose" in options
        tries = 1 if fixed or not self.cfg.reachable_goals else MAX_REDRAWS
        for _ in range(tries):
            self._build_episode(options)
            self._camera_model = None  # cameras bind to the model, which set_object replaced
            self._n_perceptions = 0
            self._perceive()
            self._observable = self._goal_observable()
            if self._observable:
                break
        if self.cfg.reachable_goals and not self._observable:
            why = ("no finger can reach its region" if len(self.episode.reachable) == 0
                   else "the camera sees too little of its region")
            gymnasium.logger.warn(
                f"reset: goal {self.episode.goal.phrase!r} on this {self.episode.category} is not observable "
                f"({why}) after {tries} draw(s); info['goal_observable'] is False"
            )
        self._ended = False
        self._reader = ContactReader(self.scene.model, self._finger_geoms(), list(self.scene.object_geom_ids),
                                     self.scene.object_body_id, pad_geoms=list(self.scene.pad_geom_ids))
        self._steps = 0
        self._bad_qacc = int(self.scene.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
        self._reset_task()
        contacts = self._reader.read(self.scene.data, self.episode.obj, self.episode.goal.affordance)
        obs = self._observation(contacts)
        self._last_obs = obs
        info = self._info(contacts, success=False, failure=None)
        trim_heap()  # the last episode's model and data are gone: give their memory back (openad_gym/memory.py)
        return obs, info

    def _goal_observable(self) -> bool:
        """The goal region can be reached by a finger and the camera sees at least a few of its pixels.

        Without both, no perception could find the goal and no policy touch it: such drawn
        episodes are drawn again (``reachable_goals``).
        """
        if len(self.episode.reachable) == 0:
            return False
        seen = ground_truth_in_region(self.view, self.episode.obj, self.episode.goal.affordance)
        return int(seen.sum()) >= MIN_VISIBLE_GOAL_PIXELS

    def _build_episode(self, options: dict) -> None:
        """Draw (or take from ``options``) category, goal, instance and pose; build the scene."""
        category, goal = self._choose_goal(options)
        from openad_gym.objects.registry import make_object

        obj_rng = np.random.default_rng(int(self.np_random.integers(2**63 - 1)))
        obj = make_object(category, obj_rng, options.get("object_params"))
        x, y, yaw = self._choose_pose(options)
        self.scene.set_object(obj, (x, y), yaw)
        self.controller.reset(self.scene.arm_q)
        self._target = self.scene.tcp_pos
        self._yaw_target = self._tcp_yaw()
        self.scene.step()  # let contacts settle one control period with the arm holding
        obj_pos, obj_mat = self._object_pose()
        lo, hi = obj.bounds()
        truth_rng = np.random.default_rng(int(self.np_random.integers(2**63 - 1)))
        truth = GroundTruthRegion.build(obj, goal.affordance, truth_rng)
        self.episode = Episode(
            category=category, goal=goal, obj=obj, rest_pos=obj_pos.copy(), rest_height=float(obj_pos[2]),
            centre_local=(np.asarray(lo) + np.asarray(hi)) / 2.0, truth=truth,
            goal_embedding=self._embed(goal.phrase),
            reachable=truth.reachable(self.scene.model, self.scene.data, self.scene.object_geom_ids, obj_pos, obj_mat),
        )

    def _choose_goal(self, options: dict) -> tuple[str, Goal]:
        if "category" in options:
            if not isinstance(options["category"], str):
                raise ValueError(f"category must be a category name, got {options['category']!r}")
            category = check_category(options["category"])
        elif "goal" in options or "affordance" in options:
            category = None
        else:
            category = self._drawable[int(self.np_random.integers(len(self._drawable)))]
        affordance = options.get("affordance")
        if affordance is not None and affordance not in AFFORDANCES:
            raise ValueError(f"unknown affordance {affordance!r}; known: {', '.join(AFFORDANCES)}")
        if "goal" in options:
            phrase = options["goal"]
            if not isinstance(phrase, str) or not phrase.strip():
                raise ValueError(f"goal must be a non-empty phrase, got {phrase!r}")
            phrase = phrase.strip()
            known = [g for g in self.goals + resolve_goal_set("all") if g.phrase == phrase]
            if affordance is None:
                if not known:
                    raise ValueError(
                        f"goal {phrase!r} is not in the goal set; give its affordance too: "
                        f"options={{'goal': {phrase!r}, 'affordance': ...}}"
                    )
                affordance = known[0].affordance
            goal = Goal(phrase, affordance, seen=phrase in AFFORDANCES)
        else:
            goal = None
        if category is None:  # draw a category that carries the goal's affordance
            pool = [c for c in self.cfg.categories if can_draw(c, affordance)]
            if not pool:
                raise ValueError(
                    f"no category in {self.cfg.categories} carries affordance {affordance!r} where a gripper can reach it"
                )
            category = pool[int(self.np_random.integers(len(pool)))]
        if goal is None:
            pool = self._category_goals.get(category) or goals_for_category(self.goals, category)
            if affordance is not None:
                pool = [g for g in pool if g.affordance == affordance] or [Goal(affordance, affordance, True)]
            if not pool:
                raise ValueError(f"the goal set has no goal for category {category!r}")
            goal = pool[int(self.np_random.integers(len(pool)))]
        if self.task_affordances is not None and goal.affordance not in self.task_affordances:
            raise ValueError(
                f"goal {goal.phrase!r} ({goal.affordance}) is not a {type(self).__name__} goal: its affordance "
                f"must be one of {', '.join(self.task_affordances)}"
            )
        if goal.affordance not in CATEGORY_AFFORDANCES[category]:
            raise ValueError(
                f"goal {goal.phrase!r} ({goal.affordance}) cannot be scored on a {category}: "
                f"it has {', '.join(CATEGORY_AFFORDANCES[category])}"
            )
        if (category, goal.affordance) in UNREACHABLE:
            why = (f"goal {goal.phrase!r} ({goal.affordance}) on a {category} is unreachable: no finger can touch "
                   f"that region as the object rests on the table (envs/goals.py: UNREACHABLE)")
            if self.cfg.reachable_goals:
                raise ValueError(why + "; make the env with reachable_goals=False to draw it anyway")
            gymnasium.logger.warn(why)
        return category, goal

    def _choose_pose(self, options: dict) -> tuple[float, float, float]:
        if "object_pose" in options:
            try:
                pose = np.asarray(options["object_pose"], dtype=float).ravel()
            except (TypeError, ValueError):
                pose = np.zeros(0)
            if pose.shape != (3,) or not np.all(np.isfinite(pose)):
                raise ValueError(f"object_pose must be (x, y, yaw) finite, got {options['object_pose']!r}")
            check_placement(float(pose[0]), float(pose[1]), self.scene_cfg, what="object_pose")
            return float(pose[0]), float(pose[1]), float(pose[2])
        x = float(self.np_random.uniform(*self.cfg.object_x))
        y = float(self.np_random.uniform(*self.cfg.object_y))
        yaw = float(self.np_random.uniform(-math.pi, math.pi))
        return x, y, yaw

    def _embed(self, phrase: str) -> np.ndarray | None:
        if self._text_encoder is None:
            return None
        return self._text_encoder.encode([phrase])[0].numpy().astype(np.float32)

    def _finger_geoms(self) -> list[list[int]]:
        """Geom ids of each finger (link and pad), left then right."""
        m = self.scene.model
        groups = []
        for side in ("left", "right"):
            ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{side}_{part}") for part in ("pad", "finger_link")]
            groups.append([i for i in ids if i >= 0])
        return groups

    # Perception --------------------------------------------------------------------------------
    def _perceive(self) -> None:
        ep = self.episode
        obj_pos, obj_mat = self._object_pose()
        frame = zoomed_capture(self.scene.model, self.scene.data, self.scene.camera_id, obj_pos,
                               obj_mat, ep.obj, self.cfg.zoom_resolution)
        self.view = self.perceiver.perceive(frame, list(self.scene.object_geom_ids), ep.obj, obj_pos, obj_mat,
                                            ep.goal.phrase, ep.goal.affordance)
        self.region = RegionSummary.from_cloud(self.view.points, self.view.scores, self.view.in_region,
                                               self.view.normals, self.cfg.top_k)
        self._n_perceptions += 1

    # Step --------------------------------------------------------------------------------------
    def step(self, action):
        self._require_running()
        a = self._check_action(action)
        self._apply_action(a)
        self._steps += 1
        return self._finish_step(self._check_failure())

    def _require_running(self) -> None:
        """Gymnasium's contract: no step before reset(), nor after the episode ended (no reward twice)."""
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError("the episode has ended (terminated, or truncated by a failure); call reset() "
                               "before step()")

    def _finish_step(self, failure: str | None):
        """The step's outcome once the sim has run: contacts, success, reward, re-perception, obs."""
        ep = self.episode
        if failure == "unstable_simulation":
            contacts = Contacts()
            obs = {k: np.array(v, copy=True) for k, v in self._last_obs.items()}  # never share arrays
            success, reward = False, 0.0
        else:
            contacts = self._reader.read(self.scene.data, ep.obj, ep.goal.affordance)
            success, reward = self._evaluate(contacts)
            obj_pos, obj_mat = self._object_pose()
            if moved_since(self.view, obj_pos, obj_mat, self.cfg.reperceive_distance, self.cfg.reperceive_angle):
                self._perceive()
            obs = self._observation(contacts)
            self._last_obs = obs
        terminated = bool(success and self.cfg.terminate_on_success)
        truncated = failure is not None
        self._ended = terminated or truncated
        info = self._info(contacts, success, failure)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, info

    def _check_action(self, action) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64).ravel()
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action holds NaN or infinite values: {a.tolist()}")
        return np.clip(a, -1.0, 1.0)

    def _apply_action(self, a: np.ndarray) -> None:
        cfg, scene = self.cfg, self.scene
        tcp = scene.tcp_pos
        target = self._target + cfg.max_delta * a[:3]
        self._target = np.clip(target, tcp - cfg.target_clip, tcp + cfg.target_clip)
        yaw = None
        if cfg.control_mode != "pd_ee_delta_pos":
            self._yaw_target = float(self._yaw_target + cfg.max_yaw_delta * a[3])
            yaw_now = self._tcp_yaw()
            gap = (self._yaw_target - yaw_now + math.pi) % (2 * math.pi) - math.pi
            self._yaw_target = yaw_now + float(np.clip(gap, -4 * cfg.max_yaw_delta, 4 * cfg.max_yaw_delta))
            yaw = self._yaw_target
        opening = MAX_OPENING if cfg.control_mode == GRASP_PRIMITIVE else MAX_OPENING * (1.0 - a[-1]) / 2.0
        self._drive(self._target, yaw, opening)

    def _drive(self, target: np.ndarray, yaw: float | None, opening: float) -> None:
        """One control period toward a tool-centre target (world), yaw and gripper opening (m)."""
        clip = self.controller.set_target(target, yaw=yaw)
        self._target = clip.applied
        self.scene.gripper.set_opening(self.scene.data, opening)
        self.scene.step(self.controller.compute(self.scene.data))

    def _check_failure(self) -> str | None:
        d = self.scene.data
        warnings = int(d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
        if warnings > self._bad_qacc:  # MuJoCo found NaN / huge accelerations (and reset the state)
            self._bad_qacc = warnings
            return "unstable_simulation"
        if not np.abs(d.qvel).max() < 1e3:  # also catches NaN
            return "unstable_simulation"
        x, y, z = d.xpos[self.scene.object_body_id]
        c = self.scene_cfg
        if (abs(x - c.table_center[0]) > c.table_half_size[0] or abs(y - c.table_center[1]) > c.table_half_size[1]
                or z < c.table_top_z - 0.05):
            return "object_off_table"
        return None

    # Reading the sim ---------------------------------------------------------------------------
    def _object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        d, b = self.scene.data, self.scene.object_body_id
        return d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy()

    def _tcp_yaw(self) -> float:
        x = self.scene.data.site_xmat[self.scene.tcp_site_id].reshape(3, 3)[:, 0]
        return math.atan2(-x[1], -x[0])

    def fingertips(self) -> np.ndarray:
        """(2, 3) world points at the tips of the two pads (the pads' lower edge centres)."""
        d = self.scene.data
        out = np.empty((2, 3))
        for k, g in enumerate(self.scene.pad_geom_ids):
            mat = d.geom_xmat[g].reshape(3, 3)
            out[k] = d.geom_xpos[g] + mat[:, 2] * self.scene.model.geom_size[g][2]
        return out

    def _proprio(self, contacts: Contacts) -> Proprio:
        s, d = self.scene, self.scene.data
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(s.model, d, mujoco.mjtObj.mjOBJ_SITE, s.tcp_site_id, vel, 0)
        pads = np.zeros(2)
        if contacts.count:
            pads[np.unique(contacts.finger)] = 1.0
        return Proprio(
            tcp_pos=d.site_xpos[s.tcp_site_id].copy(), tcp_mat=d.site_xmat[s.tcp_site_id].reshape(3, 3).copy(),
            tcp_vel=vel[3:].copy(), yaw=self._tcp_yaw(), gripper_width=s.gripper.opening(d) / MAX_OPENING,
            pad_contacts=pads, joint_pos=d.qpos[s.arm_qpos_adr].copy(),
        )

    def _observation(self, contacts: Contacts) -> dict[str, np.ndarray]:
        ep = self.episode
        proprio = self._proprio(contacts)
        obj_pos, obj_mat = self._object_pose()
        obs = self.obs_builder.state(proprio, self.region, obj_pos, obj_mat, ep.centre_local, ep.goal_embedding)
        mode = self.cfg.obs_mode
        if mode == "pointcloud":
            obs.update(self.obs_builder.pointcloud(proprio, self.view.points, self.view.scores, obj_pos, obj_mat))
        elif mode == "depth":
            frame = self._obs_frame()
            obs["depth"] = self.obs_builder.depth_image(frame.depth)
            world = self.view.points @ obj_mat.T + obj_pos
            k = frame.intrinsics
            obs["affordance_mask"] = project_scores(world, self.view.scores, frame.depth, frame.cam_pos, frame.cam_mat,
                                                    k.fx, k.fy, k.cx, k.cy)
        return obs

    def _obs_frame(self):
        if self._camera_model is not self.scene.model:
            if self._obs_camera is not None:
                self._obs_camera.close()
            w, h = self.cfg.image_size
            self._obs_camera = make_depth_camera(self.scene.model, self.scene.camera_name, w, h, self.cfg.depth_backend)
            self._camera_model = self.scene.model
        return self._obs_camera.capture(self.scene.data)

    def _info(self, contacts: Contacts, success: bool, failure: str | None) -> dict:
        ep = self.episode
        return {
            "is_success": bool(success),
            "category": ep.category,
            "goal": ep.goal.phrase,
            "affordance": ep.goal.affordance,
            "goal_seen": bool(ep.goal.seen),
            "contacts": contacts.summary(),
            "failure": failure,
            "perceptions": self._n_perceptions,
            "region_size": float(self.region.size),
            "object_visible": bool(self.view.visible),
            "goal_reachable": bool(len(ep.reachable) > 0),
            "goal_observable": self._observable,  # judged at reset
            **self._task_info(),
        }

    # Task hooks ----------------------------------------------------------------------------------
    def _reset_task(self) -> None:
        """Reset the task's own state (called at the end of reset)."""

    def _evaluate(self, contacts: Contacts) -> tuple[bool, float]:
        """(success, reward) of the current step."""
        raise NotImplementedError

    def _task_info(self) -> dict:
        return {}

    # Rendering ---------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; make the env with render_mode=...")
            return None
        if self.episode is None:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "human":
            return self._render_human()
        w, h = self.cfg.render_size
        if self._renderer is None or self._renderer_model is not self.scene.model:
            self._close_renderers()
            self._renderer = mujoco.Renderer(self.scene.model, height=h, width=w)
            self._renderer_model = self.scene.model
        r = self._renderer
        cam = self.scene.camera_id
        if self.render_mode == "depth_array":
            r.enable_depth_rendering()
            r.update_scene(self.scene.data, camera=cam)
            depth = r.render().copy()
            r.disable_depth_rendering()
            return depth
        r.update_scene(self.scene.data, camera=cam)
        rgb = r.render().copy()
        if self.cfg.render_mask:
            r.enable_depth_rendering()
            r.update_scene(self.scene.data, camera=cam)
            zbuf = r.render().copy()
            r.disable_depth_rendering()
            rgb = self._overlay_mask(rgb, zbuf)
        return rgb

    def _overlay_mask(self, rgb: np.ndarray, zbuf: np.ndarray) -> np.ndarray:
        """Tint the pixels where the goal region is seen (red, by score)."""
        from openad_gym.perception.camera import CameraIntrinsics

        h, w = zbuf.shape
        k = CameraIntrinsics.from_model(self.scene.model, self.scene.camera_id, w, h)
        obj_pos, obj_mat = self._object_pose()
        world = self.view.points @ obj_mat.T + obj_pos
        cam_pos = self.scene.data.cam_xpos[self.scene.camera_id]
        cam_mat = self.scene.data.cam_xmat[self.scene.camera_id].reshape(3, 3)
        mask = project_scores(world, self.view.scores, zbuf.astype(np.float64), cam_pos, cam_mat, k.fx, k.fy, k.cx,
                              k.cy, tolerance=0.02)[0]
        mask = _dilate(mask, max(1, w // 160))
        alpha = (mask.astype(np.float64) / 255.0 * 0.7)[..., None]
        red = np.array([255.0, 30.0, 30.0])
        return (rgb * (1 - alpha) + red * alpha).astype(np.uint8)

    def _render_human(self):
        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            gymnasium.logger.warn("render_mode='human' needs a display; none found (DISPLAY unset)")
            return None
        import mujoco.viewer

        if self._viewer is None or self._viewer_model is not self.scene.model:
            if self._viewer is not None:
                self._viewer.close()
            self._viewer = mujoco.viewer.launch_passive(self.scene.model, self.scene.data)
            self._viewer_model = self.scene.model
        self._viewer.sync()
        return None

    def _close_renderers(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def close(self) -> None:
        self._close_renderers()
        if self._obs_camera is not None:
            self._obs_camera.close()
            self._obs_camera = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        super().close()

    # Introspection (for scripted policies, tests and benchmarks) -------------------------------
    @property
    def ground_truth(self) -> GroundTruthRegion:
        """The episode's ground-truth goal region (object frame); never part of the observation."""
        return self.episode.truth

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation matrix of the object."""
        return self._object_pose()


def _dilate(mask: np.ndarray, r: int) -> np.ndarray:
    """Grey dilation of a (H, W) uint8 image by a (2r+1) square (fills the gaps between splats)."""
    out = mask.copy()
    for dr in range(-r, r + 1):
        for dc in range(-r, r + 1):
            out = np.maximum(out, np.roll(np.roll(mask, dr, axis=0), dc, axis=1))
    return out
