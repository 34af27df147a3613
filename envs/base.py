"""The shared core of OpenADTouch-v0 and OpenADGrasp-v0: composes the parts, owns no physics or ML.

One episode (docs/architecture.md): the :class:`~openad_gym.envs.sampler.EpisodeSampler` draws a
category, an instance, a pose on the table and a goal phrase from ``self.np_random``; the
:class:`~openad_gym.envs.scene.Scene` is rebuilt with the object; the perception step
(:class:`~openad_gym.envs.affordance_view.AffordancePerceiver`) looks at it with the zoomed depth
camera and, unless the draw is rejected first (goal unreachable or unseen: drawn again), scores
the sampled surface points for the goal (the detector, or the ground truth for the ``oracle``
ablation). Each step, the action mapping (:class:`~openad_gym.envs.control.EndEffectorControl`)
turns the action into a tool-centre target and runs the mink controller for one 20 Hz control
period; the contacts are read and scored with the object library's labelling function; the
observation step (:class:`~openad_gym.envs.observations.EnvObserver`) builds the obs.

A task (envs/touch.py, envs/grasp.py) fills in the hooks, as ManiSkill's tasks do:
:meth:`~OpenADBaseEnv.evaluate` returns the facts of a control period as a dict (``"success"``
and the task's quantities, which go into ``info``), once per period; :meth:`~OpenADBaseEnv.reward`
reads them (and the facts the step began from); :meth:`~OpenADBaseEnv._get_obs_extra` adds the
task's observation entries, whose spaces :meth:`~OpenADBaseEnv._obs_extra_space` gives once, at
construction; :meth:`~OpenADBaseEnv._update_plan` runs after the view is settled for the step.

Keywords (all ``gymnasium.make`` keywords go to :class:`~openad_gym.envs.config.EnvConfig`): see its fields;
a task's own defaults (``envs/registration.py: ENV_DEFAULTS``, the Grasp primitive) come under the
caller's, whether the env is made by ``gymnasium.make`` or by its class.

Copies (``pickle``, ``copy.deepcopy``; ``copy.copy`` is refused): the copy is built again from the
same keywords (the detector loaded again from its checkpoint) and takes the episode's state, the
simulation's full ``MjData`` included, so mid-episode it steps on exactly as the original.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from openad_gym.envs.affordance_view import (
    AffordancePerceiver,
    AffordanceView,
    PendingView,
    PerceptionGoal,
    ScoreRequest,
    moved_since,
)
from openad_gym.envs.config import CONTROL_MODES, GRASP_PRIMITIVE, EnvConfig
from openad_gym.envs.control import EndEffectorControl, FailureCheck
from openad_gym.envs.goals import UNREACHABLE, Goal
from openad_gym.envs.ground_truth import GroundTruthRegion
from openad_gym.envs.perceived_scene import PerceivedScene, place_view
from openad_gym.envs.observations import (
    EnvObserver,
    ObservationConfig,
    RegionSummary,
    command_entry,
    command_space,
)
from openad_gym.envs.registration import ENV_DEFAULTS
from openad_gym.envs.rendering import RENDER_MODES, EnvRenderer
from openad_gym.envs.sampler import EpisodeDraw, EpisodeSampler, check_options
from openad_gym.envs.scene import ROBOT_BASE_XY, Scene, SceneConfig
from openad_gym.envs.success import ContactReader, Contacts
from openad_gym.envs.zoom import capture_object
from openad_gym import memory
from openad_gym.memory import trim_heap
from openad_gym.objects.base import ObjectInstance

MAX_REDRAWS = 20


@dataclass
class Episode:
    """What an episode is about (fixed at reset); ``rest_pos`` etc. in the world frame,
    ``centre_local`` (the bounding-box centre) in the object frame."""

    category: str
    goal: Goal
    obj: ObjectInstance
    rest_pos: np.ndarray
    rest_height: float
    centre_local: np.ndarray
    truth: GroundTruthRegion
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)  # (x, y, yaw) the object was placed at
    goal_embedding: np.ndarray | None = None
    reachable: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # truth indices

    def perception_goal(self) -> PerceptionGoal:
        return PerceptionGoal(self.goal.phrase, self.goal.affordance, self.obj, reachable=len(self.reachable) > 0)


_ALLOCATION_FIELDS = frozenset({"narena", "nbuffer", "pbase", "pstack", "threadpool"})


class _SimState:
    """The episode's ``MjData`` as a copy of the env carries it.

    MuJoCo 4.2's own ``MjData`` pickle drops scalar fields, among them the sleep bookkeeping
    (``nbody_awake``, ``ntree_awake``, ``nv_awake``) and the arena's ``parena``: an unpickled copy
    of a scene with a sleeping object stops in ``mj_step`` ("mj_sleep: found sleeping tree"). So
    every settable scalar field (but the allocation sizes, which the model fixes) goes along and
    is set back. A deep copy (``mj_copyData``) keeps them anyway.
    """

    def __init__(self, data: mujoco.MjData) -> None:
        self.data = data

    def __getstate__(self) -> dict[str, Any]:
        d = self.data
        scalars = {name: getattr(d, name) for name, prop in vars(type(d)).items()
                   if isinstance(prop, property) and prop.fset is not None and name not in _ALLOCATION_FIELDS
                   and isinstance(getattr(d, name), (int, float))}
        return {"data": d, "scalars": scalars}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.data = state["data"]
        for name, value in state["scalars"].items():
            setattr(self.data, name, value)


@dataclass(frozen=True)
class Period:
    """One control period as evaluated: the finger contacts and the task's facts (``evaluate()``)."""

    contacts: Contacts
    facts: dict[str, Any]

    @property
    def success(self) -> bool:
        return bool(self.facts["success"])


@dataclass(frozen=True)
class PendingReset:
    """A reset stopped before the detector (:meth:`OpenADBaseEnv.begin_reset`)."""

    episode: Episode
    view: PendingView
    tries: int

    @property
    def request(self) -> ScoreRequest | None:
        """What the detector must score to finish the reset (None: nothing)."""
        return self.view.request


@dataclass(frozen=True)
class SceneSnapshot:
    """A fresh reset's episode as it was perceived (:attr:`OpenADBaseEnv.scene_snapshot`).

    ``reset(options={"scene": snapshot})`` starts that episode again, bit for bit the same initial
    state, without drawing or perceiving: the object is placed as it was, the arm is at home, and
    the view is the one the detector gave for exactly that state."""

    episode: Episode
    view: AffordanceView
    tries: int
    owner: str  # the token of the env that perceived it (copies keep it): another env's snapshot is refused


class OpenADBaseEnv(gymnasium.Env):
    """Robot + one object + a text goal; perception at reset, end-effector control at 20 Hz."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 20}
    task_affordances: tuple[str, ...] | None = None
    """The affordances this task can be scored on (``None``: all); goal sets are cut down to them."""
    unreachable: frozenset[tuple[str, str]] = UNREACHABLE
    """(category, affordance) pairs this task never draws (envs/goals.py)."""
    has_grasp_primitive = False
    """Whether the task offers ``control_mode="pd_ee_delta_pos_yaw_grasp"`` (Grasp does)."""
    """The ``reward_mode`` values this task defines."""
    config_class = EnvConfig
    """The dataclass of this env's ``gymnasium.make`` keywords (read by ``agents/envs.py``)."""
    env_id: str | None = None
    """The Gymnasium id of this task: its ``ENV_DEFAULTS`` apply when the class is made directly too."""

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        self._init_args = (render_mode, dict(kwargs))  # what a copy is built again from (__setstate__)
        self.renderer = EnvRenderer(render_mode, (320, 240))  # validates render_mode first
        self.render_mode = render_mode
        self.cfg = cfg = self.config_class.from_kwargs({**ENV_DEFAULTS.get(self.env_id, {}), **kwargs})
        self.renderer.size, self.renderer.mask = cfg.render_size, cfg.render_mask
        self.scene_cfg = cfg.scene or SceneConfig()
        self.dt = self.scene_cfg.control_dt
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.dt))}
        self.task_affordances = self._affordances(cfg)
        self.sampler = EpisodeSampler.from_config(cfg, self.task_affordances, type(self).__name__, self.unreachable)
        self.goals = self.sampler.goals
        self.detector = self._load_detector() if cfg.perception == "detector" else cfg.detector
        self.perceiver = AffordancePerceiver(cfg.perception, self.detector, cfg.label_set, cfg.num_points)
        self._text_encoder = self._load_text_encoder() if cfg.goal_embedding else None
        emb_dim = int(self._text_encoder.dim) if self._text_encoder is not None else 0
        w, h = cfg.image_size
        self.obs_cfg = ObservationConfig(obs_mode=cfg.obs_mode, top_k=cfg.top_k, num_points=cfg.num_points,
                                         image_width=w, image_height=h, goal_embedding_dim=emb_dim)
        table_centre = np.array([*self.scene_cfg.table_center, self.scene_cfg.table_top_z])
        self.observer = EnvObserver(self.obs_cfg, table_centre, cfg.depth_backend, cfg.depth_noise)
        self.obs_builder = self.observer.builder
        if cfg.control_mode == GRASP_PRIMITIVE and not self.has_grasp_primitive:
            raise ValueError(f"control_mode {GRASP_PRIMITIVE!r} is for OpenADGrasp-v0 only; "
                             f"use one of {CONTROL_MODES[:2]}")
        if cfg.grasp_proposal and not self.has_grasp_primitive:
            raise ValueError("grasp_proposal=True is for OpenADGrasp-v0 only (a planned grasp in the observation)")
        if cfg.proposal_near and not self.has_grasp_primitive:
            raise ValueError("proposal_near=True is for OpenADGrasp-v0 only (the grasp proposal on a fine scale)")
        self.scene = Scene(self.scene_cfg)
        self.control = EndEffectorControl(cfg, self.scene_cfg)
        self.controller = self.control.controller
        self.action_space = spaces.Box(-1.0, 1.0, self.control.shape, dtype=np.float32)
        self.observation_space = spaces.Dict({**self.observer.space.spaces, **self._obs_extra_space()})
        self.failures = FailureCheck(self.scene_cfg)
        self.episode: Episode | None = None
        self.view: AffordanceView | None = None
        self.region: RegionSummary | None = None
        self._reader: ContactReader | None = None
        self._last_obs: dict[str, np.ndarray] | None = None
        self._period: Period | None = None  # the last evaluated control period
        self._steps = 0
        self._n_perceptions = 0
        self._resets = 0
        self._snapshot: SceneSnapshot | None = None
        self._token = secrets.token_hex(8)  # names this env (and its copies) in its scene snapshots
        self._observable = False
        self._ended = False

    # Copies (pickle, copy.deepcopy) ----------------------------------------------------------------
    _REBUILT = frozenset({"renderer", "cfg", "scene_cfg", "dt", "metadata", "sampler", "goals", "detector",
                          "perceiver", "_text_encoder", "obs_cfg", "observer", "obs_builder", "observation_space",
                          "action_space", "scene", "_reader"})
    """What a copy builds again from the make() keywords instead of copying: the MuJoCo scene (its
    ``MjSpec`` cannot be pickled), the detector (loaded again from its checkpoint), the cameras and
    renderers (GL contexts), the spaces and the samplers. Every other attribute is episode state
    and is copied: the controller and the commanded target, the failure check, the episode and its
    perceived view and region, the last observation, the counters, the RNG, the task's own state."""

    def __getstate__(self) -> dict[str, Any]:
        """The make() keywords and the episode's state; mid-episode, the simulation's full ``MjData``
        (a copy steps on exactly as the original: same observations and rewards for the same actions)."""
        state = {k: v for k, v in self.__dict__.items() if k not in self._REBUILT}
        state["_sim"] = None if self.episode is None else _SimState(self.scene.data)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        render_mode, kwargs = state["_init_args"]
        self.__init__(render_mode=render_mode, **kwargs)
        state = dict(state)
        sim = state.pop("_sim")
        self.__dict__.update(state)
        if sim is not None:  # the scene with the episode's object, then the simulation state as it was
            x, y, yaw = self.episode.pose
            self.scene.set_object(self.episode.obj, (x, y), yaw)
            model, sim = self.scene.model, sim.data
            if (sim.qpos.size, sim.qvel.size, sim.ctrl.size, sim.act.size) != (model.nq, model.nv, model.nu, model.na):
                raise RuntimeError(f"the copied simulation state does not fit the rebuilt scene of the episode's "
                                   f"{self.episode.category} (nq, nv, nu, na differ); the copy cannot go on")
            mujoco.mj_copyData(self.scene.data, model, sim)
            self._reader = self._contact_reader()

    def __copy__(self):
        raise TypeError(f"copy.copy({type(self).__name__}) would share the episode's controller, RNG and counters "
                        f"with the original; use copy.deepcopy(env) or pickle for an independent copy")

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
        return self.finish_reset(self.begin_reset(seed=seed, options=options))

    def begin_reset(self, *, seed: int | None = None, options: dict | None = None) -> PendingReset:
        """The reset up to the detector: seed, draw (and redraw), build, capture, sample. Its
        ``request`` (None: nothing to score) is what :meth:`finish_reset` needs scored; a batched
        vector env (envs/vector.py) scores every sub-env's request in one pass in between.
        ``options={"scene": snapshot}`` replays a :class:`SceneSnapshot` instead (nothing to score)."""
        if isinstance(options, dict) and "scene" in options:
            return self._replay(options, seed)
        super().reset(seed=seed)
        options = check_options(options)
        self.sampler.task_affordances = self.task_affordances  # a test may lift the task's restriction
        # A draw whose goal region no finger can reach, or the camera sees too little of, or the
        # task refuses (``_task_drawable``), is drawn again (category and goal stay as the options
        # fix them; every redraw comes from the generator the episode seed set, so a seed gives
        # the same episode under the detector and the oracle); an instance fixed to the last detail
        # is kept. Rejected draws never reach the detector; the last one is scored whatever it is.
        fixed = "object_params" in options and "object_pose" in options
        tries = 1 if fixed or not self.cfg.reachable_goals else MAX_REDRAWS
        for attempt in range(tries):
            draw = self.sampler.draw(self.np_random, options)  # a refused option raises here: nothing changed
            self.episode = None  # the scene is rebuilt for the draw: the last episode cannot be stepped on
            episode = self._build_episode(draw)
            last = attempt == tries - 1
            if not last and not self._task_drawable(episode):
                continue
            pending = self.perceiver.prepare(capture_object(self.scene, episode.obj, self.cfg.zoom_resolution),
                                             episode.perception_goal(), must_score=last)
            if pending.observable:
                break
        return PendingReset(episode, pending, tries)

    def _replay(self, options: dict, seed: int | None) -> PendingReset:
        """:meth:`begin_reset` of ``options={"scene": snapshot}``: the snapshot's scene, rebuilt."""
        snap = options["scene"]
        if not isinstance(snap, SceneSnapshot):
            raise ValueError(f"reset option 'scene' must be a SceneSnapshot (env.unwrapped.scene_snapshot), "
                             f"got {type(snap).__name__}")
        if seed is not None or len(options) > 1:
            raise ValueError(f"reset option 'scene' replays a scene as it was: give it alone, without a seed or "
                             f"other options (got seed {seed!r}, options {sorted(k for k in options if k != 'scene')})")
        if snap.owner != self._token:
            raise ValueError("reset option 'scene': this snapshot was taken by another env (another config or "
                             "detector); replay a snapshot only in the env that took it")
        ep = snap.episode
        self.episode = None
        scene = self.scene
        x, y, yaw = ep.pose
        if scene.object is ep.obj:
            scene.reset_robot()  # the same model: back to its initial state, the object as placed
        else:
            scene.set_object(ep.obj, (x, y), yaw)
        self.control.reset(scene)
        scene.step()  # the settling period of the first time, bit for bit
        return PendingReset(ep, PendingView(snap.view), snap.tries)

    @property
    def scene_snapshot(self) -> SceneSnapshot | None:
        """The last reset's scene as perceived, for ``reset(options={"scene": ...})`` (None before
        the first reset)."""
        return self._snapshot

    def finish_reset(self, pending: PendingReset, probs: np.ndarray | None = None):
        """The rest of :meth:`reset`: score the view (with ``probs``, the detector's output for
        ``pending.request``, when given), then the observation and info."""
        episode, tries = pending.episode, pending.tries
        view = self.perceiver.finish(pending.view, probs)
        self._snapshot = SceneSnapshot(episode, view, tries, self._token)
        if self.cfg.reachable_goals and not view.observable:
            why = ("no finger can reach its region" if len(episode.reachable) == 0
                   else "the camera sees too little of its region")
            gymnasium.logger.warn(
                f"reset: goal {episode.goal.phrase!r} on this {episode.category} is not observable "
                f"({why}) after {tries} draw(s); info['goal_observable'] is False"
            )
        episode.goal_embedding = self._embed(episode.goal.phrase)
        self.episode = episode
        self._set_view(view)
        self._n_perceptions = 1
        self._observable = bool(view.observable)
        self._ended = False
        scene = self.scene
        self._reader = self._contact_reader()
        self._steps = 0
        self.failures.reset(scene)
        self._reset_task()
        self._period = self._evaluate_period()
        self._update_plan(view_changed=True)
        obs = self._observation(self._period.contacts)
        self._last_obs = obs
        info = self._info(self._period, success=False, failure=None)
        if self._resets % memory.TRIM_EVERY_RESETS == 0:
            trim_heap()  # earlier episodes' models and data are gone: give their memory back (openad_gym/memory.py)
        self._resets += 1
        return obs, info

    def _affordances(self, cfg: EnvConfig) -> tuple[str, ...] | None:
        """The affordances goals may name under ``cfg`` (the class's ``task_affordances``)."""
        return type(self).task_affordances

    def _task_drawable(self, episode: Episode) -> bool:
        """Whether the task can be done on this draw at all (a task may refuse more than the
        unreachable and unseen goals the base env redraws; the Grasp env: a body too wide)."""
        return True

    def _build_episode(self, draw: EpisodeDraw) -> Episode:
        """Rebuild the scene with the drawn object and hold the arm; the episode's fixed facts."""
        x, y, yaw = draw.pose
        obj, scene = draw.obj, self.scene
        scene.set_object(obj, (x, y), yaw)
        self.control.reset(scene)
        scene.step()  # let contacts settle one control period with the arm holding
        obj_pos, obj_mat = scene.object_frame()
        lo, hi = obj.bounds()
        truth = GroundTruthRegion.build(obj, draw.goal.affordance, np.random.default_rng(draw.truth_seed))
        return Episode(
            category=draw.category, goal=draw.goal, obj=obj, rest_pos=obj_pos, rest_height=float(obj_pos[2]),
            centre_local=(np.asarray(lo) + np.asarray(hi)) / 2.0, truth=truth, pose=(float(x), float(y), float(yaw)),
            reachable=truth.reachable(scene.model, scene.data, scene.object_geom_ids, obj_pos, obj_mat),
        )

    def _contact_reader(self) -> ContactReader:
        scene = self.scene
        return ContactReader(scene.model, scene.finger_geoms(), list(scene.object_geom_ids), scene.object_body_id,
                             pad_geoms=list(scene.pad_geom_ids))

    def _embed(self, phrase: str) -> np.ndarray | None:
        if self._text_encoder is None:
            return None
        return self._text_encoder.encode([phrase])[0].numpy().astype(np.float32)

    # Perception --------------------------------------------------------------------------------
    def _set_view(self, view: AffordanceView) -> None:
        self.view = view
        self.region = RegionSummary.from_cloud(view.points, view.scores, view.in_region, view.normals,
                                               self.cfg.top_k)

    def _perceive(self) -> None:
        """Look again (the object moved): the same goal, scored whatever the view."""
        ep = self.episode
        frame = capture_object(self.scene, ep.obj, self.cfg.zoom_resolution)
        self._set_view(self.perceiver.perceive(frame, ep.perception_goal(), must_score=True))
        self._n_perceptions += 1

    # Step --------------------------------------------------------------------------------------
    def step(self, action):
        self._require_running()
        return self._step_checked(self.control.check(action))

    def _step_checked(self, a: np.ndarray):
        """One env step of a checked action (the Grasp task's primitive overrides this)."""
        self.control.apply(self.scene, a)
        self._steps += 1
        return self._finish_step(self.failures.check(self.scene))

    def _require_running(self) -> None:
        """Gymnasium's contract: no step before reset(), nor after the episode ended (no reward twice)."""
        if self.episode is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError("the episode has ended (terminated, or truncated by a failure); call reset() "
                               "before step()")

    def _evaluate_period(self) -> Period:
        """Read the contacts and evaluate the control period that just ran (once per period)."""
        contacts = self._read_contacts()
        return Period(contacts, self.evaluate(contacts))

    def _finish_step(self, failure: str | None, period: Period | None = None):
        """The step's outcome once the sim has run: evaluation, reward, re-perception, plan, obs.

        ``period``: the last control period when the caller already evaluated it (a grasp
        primitive that succeeded), so the task's trackers tick once a period. An unstable
        simulation scores nothing: reward 0, the last observation and facts, no success.
        """
        before = self._period
        if failure == "unstable_simulation":
            period = Period(Contacts(), {**before.facts, "success": False})
            obs = {k: np.array(v, copy=True) for k, v in self._last_obs.items()}  # never share arrays
            reward = 0.0
        else:
            if period is None:
                period = self._evaluate_period()
            obj_pos, obj_mat = self.scene.object_frame()
            moved = moved_since(self.view, obj_pos, obj_mat, self.cfg.reperceive_distance, self.cfg.reperceive_angle)
            if moved:
                self._perceive()
            self._update_plan(view_changed=moved)
            obs = self._observation(period.contacts, obj_pos, obj_mat)
            self._last_obs = obs
            reward = self.reward(period.facts, before.facts)
        self._period = period
        success = period.success
        terminated = bool(success and self.cfg.terminate_on_success)
        truncated = failure is not None
        self._ended = terminated or truncated
        info = self._info(period, success, failure)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, info

    # Reading the sim ---------------------------------------------------------------------------
    def _read_contacts(self) -> Contacts:
        ep = self.episode
        return self._reader.read(self.scene.data, ep.obj, ep.goal.affordance)

    def _object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.scene.object_frame()

    def fingertips(self) -> np.ndarray:
        """(2, 3) world points at the tips of the two pads (the pads' lower edge centres)."""
        return self.scene.fingertips()

    def _observation(self, contacts: Contacts, obj_pos: np.ndarray | None = None,
                     obj_mat: np.ndarray | None = None) -> dict[str, np.ndarray]:
        ep = self.episode
        if obj_pos is None:
            obj_pos, obj_mat = self.scene.object_frame()
        pads = np.zeros(2)
        if contacts.count:
            pads[np.unique(contacts.finger)] = 1.0
        obs = self.observer.observe(self.scene, pads, obj_pos, obj_mat, ep.centre_local, ep.goal_embedding,
                                    self.view, self.region, self.np_random)
        obs.update(self._get_obs_extra(obj_pos, obj_mat))
        return obs

    def _info(self, period: Period, success: bool, failure: str | None) -> dict:
        ep, contacts = self.episode, period.contacts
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
            **{k: v for k, v in period.facts.items() if k != "success"},
        }

    # Task hooks ----------------------------------------------------------------------------------
    def _reset_task(self) -> None:
        """Reset the task's own state (called at the end of reset, before the first evaluation)."""

    def evaluate(self, contacts: Contacts) -> dict[str, Any]:
        """The facts of the control period that just ran: ``"success"`` and the task's quantities
        (all but ``"success"`` go into ``info``). Called once per control period."""
        raise NotImplementedError

    def reward(self, facts: dict[str, Any], before: dict[str, Any]) -> float:
        """The step's reward from its last period's ``facts`` (and ``before``: those the step began from)."""
        raise NotImplementedError

    def _obs_extra_space(self) -> dict[str, spaces.Space]:
        """The spaces of :meth:`_get_obs_extra`'s entries (read once, at construction)."""
        return command_space() if self.cfg.command_obs else {}

    def _get_obs_extra(self, obj_pos: np.ndarray, obj_mat: np.ndarray) -> dict[str, np.ndarray]:
        """Observation entries beyond the observer's: ``tcp_command``, and a task's own."""
        if not self.cfg.command_obs:
            return {}
        return command_entry(self.control.target, self.scene.tcp_pos, self.scene.tcp_mat)

    def _update_plan(self, view_changed: bool) -> None:
        """Plan on the view once it is settled for the step (reset: ``view_changed``)."""

    # Rendering ---------------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; make the env with render_mode=...")
            return None
        if self.episode is None:
            raise RuntimeError("call reset() before render()")
        return self.renderer.render(self.scene, self.view)

    def close(self) -> None:
        self.renderer.close()
        self.observer.close()
        super().close()

    # Introspection (for scripted policies, tests and benchmarks) -------------------------------
    @property
    def ground_truth(self) -> GroundTruthRegion:
        """The episode's ground-truth goal region (object frame); never part of the observation."""
        return self.episode.truth

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation matrix of the object."""
        return self.scene.object_frame()

    def perceived_scene(self) -> PerceivedScene:
        """The current view placed at the object's pose, in the observation's frame: the one
        privileged read of the scripted policies (envs/perceived_scene.py)."""
        if self.episode is None:
            raise RuntimeError("call reset() before perceived_scene()")
        pos, mat = self.scene.object_frame()
        return place_view(self.view, pos, mat, self.episode.centre_local, self.scene_cfg.camera_pos,
                          self.scene_cfg.table_top_z, ROBOT_BASE_XY, self.observer.builder.table_centre)

    def tool_frame(self) -> tuple[np.ndarray, np.ndarray]:
        """The tool centre (observation frame) and the tool's rotation (columns: its axes in the world)."""
        return self.scene.tcp_pos - self.observer.builder.table_centre, self.scene.tcp_mat
