"""Every ``gymnasium.make`` keyword of the OpenAD envs, as one validated dataclass.

A keyword of the wrong type or out of range is a ``ValueError`` that names the keyword and the
value it got (never a ``TypeError`` from deep inside the env). Object placements, from the
``object_x`` / ``object_y`` ranges or from ``reset(options={"object_pose": ...})``, must lie on
the tabletop and within the arm's reach (:func:`check_placement`).
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass, fields
from typing import Any

from openad_gym.envs.affordance_view import LABEL_SETS, PERCEPTION_MODES
from openad_gym.envs.observations import OBS_MODES
from openad_gym.envs.rewards import check_reward_mode
from openad_gym.envs.scene import SceneConfig
from openad_gym.perception.camera import BACKENDS as DEPTH_BACKENDS
from openad_gym.vocabulary import TABLETOP_CATEGORIES, check_category

CONTROL_MODES = ("pd_ee_delta_pos", "pd_ee_delta_pos_yaw", "pd_ee_delta_pos_yaw_grasp")
GRASP_APPROACHES = ("top", "side", "auto")
"""How the gripper comes to the object (``grasp_approach``): ``"top"`` pointing straight down (the
dataclass default; OpenADGrasp-v0 registers ``"auto"``, envs/registration.py), ``"side"`` horizontal (fingers closing horizontally around a body), ``"auto"`` either,
chosen by an extra action entry before the gripper entry (> 0 horizontal). With ``"side"`` or
``"auto"`` the Grasp env draws ``wrap_grasp`` goals too."""
GRASP_PRIMITIVE = "pd_ee_delta_pos_yaw_grasp"
"""Grasp only: move and turn with the gripper open; the last action entry > 0 runs the scripted
close-lift-hold primitive (envs/grasp.py)."""

REACH = 0.83
"""Horizontal distance (m) from the robot base within which the tool reaches the tabletop from
above: the mink controller brings the tool to within 1 mm of a target 8 cm above the table at
0.80 m, and stops 2.4 cm short at 0.85 m (re-measured by tests/test_env_config.py)."""
TABLE_MARGIN = 0.05
"""An object's rest position keeps this far (m) inside the tabletop's edges."""


def check_placement(x: float, y: float, scene: SceneConfig, what: str = "object placement") -> None:
    """Raise a ``ValueError`` unless (x, y) lies on the tabletop and within the arm's reach."""
    cx, cy = scene.table_center
    hx, hy = scene.table_half_size
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{what} ({x}, {y}) is not finite")
    if abs(x - cx) > hx - TABLE_MARGIN or abs(y - cy) > hy - TABLE_MARGIN:
        raise ValueError(
            f"{what} ({x:g}, {y:g}) is off the table: the tabletop spans x in "
            f"[{cx - hx + TABLE_MARGIN:g}, {cx + hx - TABLE_MARGIN:g}], y in "
            f"[{cy - hy + TABLE_MARGIN:g}, {cy + hy - TABLE_MARGIN:g}] (m, {TABLE_MARGIN:g} m inside its edges)"
        )
    if math.hypot(x, y) > REACH:
        raise ValueError(
            f"{what} ({x:g}, {y:g}) is out of the arm's reach: {math.hypot(x, y):.3f} m from the robot base, "
            f"the tool reaches the tabletop within {REACH} m"
        )


@dataclass
class EnvConfig:
    """Every ``gymnasium.make`` keyword of the OpenAD envs (ManiSkill3-style mode keywords first)."""

    obs_mode: str = "state"  # "state" | "depth" | "pointcloud"
    control_mode: str = "pd_ee_delta_pos"  # or "pd_ee_delta_pos_yaw" (+ yaw rate), "pd_ee_delta_pos_yaw_grasp"
    # (Grasp's default: envs/registration.py ENV_DEFAULTS puts each task's own defaults over these)
    reward_mode: str = "dense"  # "dense" | "sparse" (envs/rewards.py)
    perception: str = "detector"  # "detector" (shipped checkpoint) | "oracle" (ground-truth labels)
    detector: Any = None  # a loaded AffordanceDetector (overrides ``checkpoint``)
    checkpoint: str = "default"  # path of a detector checkpoint, or the shipped "default"
    label_set: str = "goal+none"  # detector labels per goal, see envs/affordance_view.py
    goal_set: Any = "train"  # "train" | "synonyms" | "all" | a goal file | [(phrase, affordance), ...]
    categories: tuple[str, ...] | None = None  # default: vocabulary.TABLETOP_CATEGORIES (with objects: the library's)
    objects: str | None = None  # a mesh object library folder (docs/objects.md) to draw objects from instead
    num_points: int = 2048  # points of the perceived cloud (and of the pointcloud observation)
    top_k: int = 16  # region points in the state observation
    goal_embedding: bool = False  # add the goal phrase's text embedding to the observation
    image_size: tuple[int, int] = (64, 48)  # (width, height) of the depth observation
    zoom_resolution: int = 96  # square ray-cast view of the object used for perception at reset
    depth_backend: str = "raycast"  # depth observation back-end: "raycast" | "gl" | "auto"
    depth_noise: bool = False  # D435-like noise on the depth observation (perception/noise.py), from np_random
    terminate_on_success: bool = True
    max_delta: float = 0.02  # m of tool-centre motion per step at |action| = 1
    max_yaw_delta: float = 0.15  # rad per step at |action| = 1 (pd_ee_delta_pos_yaw)
    target_clip: float = 0.04  # the commanded target stays this close (m) to the measured tool
    reperceive_distance: float = 0.03  # re-run perception once the object moved this far (m)
    reperceive_angle: float = 0.35  # ... or turned this much (rad)
    object_x: tuple[float, float] = (0.52, 0.7)  # object placement range on the table (world x, m)
    object_y: tuple[float, float] = (-0.15, 0.15)
    render_size: tuple[int, int] = (320, 240)
    render_mask: bool = True  # overlay the predicted affordance mask on rgb_array frames
    grasp_approach: str = "top"  # "top" | "side" | "auto" (see GRASP_APPROACHES; yaw control modes only)
    grasp_proposal: bool = False  # Grasp: add the planned grasp on the perceived cloud to the obs (envs/grasp_proposal.py)
    command_obs: bool = False  # add the controller's commanded tool-centre target to the obs ("tcp_command")
    proposal_near: bool = False  # Grasp, with grasp_proposal: add "grasp_near", its offset and yaw on a fine scale
    ik_iterations: int = 1  # mink iterations a step (2 tracks no better at 20 Hz and costs 15% more)
    reachable_goals: bool = True  # redraw a drawn episode whose goal region no finger can reach or the camera cannot see
    scene: SceneConfig | None = None

    def __post_init__(self) -> None:
        for name in ("obs_mode", "control_mode", "reward_mode", "perception", "label_set", "depth_backend",
                     "grasp_approach"):
            _check_str(name, getattr(self, name))
        _check_choice("obs_mode", self.obs_mode, OBS_MODES)
        _check_choice("control_mode", self.control_mode, CONTROL_MODES)
        _check_choice("grasp_approach", self.grasp_approach, GRASP_APPROACHES)
        if self.grasp_approach != "top" and self.control_mode == "pd_ee_delta_pos":
            raise ValueError(f"grasp_approach {self.grasp_approach!r} needs a yaw control mode (the yaw turns the "
                             f"horizontal gripper about the vertical); control_mode is {self.control_mode!r}: "
                             f"pass grasp_approach='top' for the top-down gripper alone (OpenADGrasp-v0's "
                             f"default is 'auto')")
        check_reward_mode(self.reward_mode)
        _check_choice("perception", self.perception, PERCEPTION_MODES)
        _check_choice("label_set", self.label_set, LABEL_SETS)
        _check_choice("depth_backend", self.depth_backend, DEPTH_BACKENDS)
        if not isinstance(self.checkpoint, (str, os.PathLike)):
            raise ValueError(f"checkpoint must be a path or 'default', got {self.checkpoint!r}")
        for name in ("goal_embedding", "terminate_on_success", "render_mask", "reachable_goals", "depth_noise",
                     "grasp_proposal", "command_obs", "proposal_near"):
            if not isinstance(getattr(self, name), (bool, numbers.Integral)) or getattr(self, name) not in (0, 1):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
            setattr(self, name, bool(getattr(self, name)))
        for name, low in (("num_points", 16), ("top_k", 1), ("zoom_resolution", 16), ("ik_iterations", 1)):
            setattr(self, name, _check_int(name, getattr(self, name), low))
        for name in ("max_delta", "max_yaw_delta", "target_clip", "reperceive_distance", "reperceive_angle"):
            setattr(self, name, _check_positive(name, getattr(self, name)))
        self.image_size = _check_size("image_size", self.image_size, 8)
        self.render_size = _check_size("render_size", self.render_size, 16)
        self.object_x = _check_range("object_x", self.object_x)
        self.object_y = _check_range("object_y", self.object_y)
        if self.scene is not None and not isinstance(self.scene, SceneConfig):
            raise ValueError(f"scene must be a SceneConfig or None, got {type(self.scene).__name__}")
        if self.objects is not None:
            if not isinstance(self.objects, (str, os.PathLike)) or not os.path.isdir(self.objects):
                raise ValueError(f"objects must be an object library folder (docs/objects.md), got {self.objects!r}")
            self.objects = os.fspath(self.objects)
        if self.objects is None or self.categories is not None:  # else the library's categories (envs/sampler.py)
            self.categories = _check_categories(self.categories)
        scene = self.scene or SceneConfig()
        for x in self.object_x:
            for y in self.object_y:  # the corners of the placement box bound every draw
                check_placement(x, y, scene, what="object_x x object_y corner")

    @classmethod
    def from_kwargs(cls, kwargs: dict[str, Any]) -> "EnvConfig":
        """Build from make() keywords; an unknown keyword is a ValueError listing the known ones."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise ValueError(f"unknown env keyword {unknown[0]!r}; known: {', '.join(sorted(known))}")
        return cls(**kwargs)


def _check_str(name: str, value: Any) -> None:
    if not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r} ({type(value).__name__})")


def _check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; use one of {choices}")


def _check_int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")
    return int(value)


def _check_positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value}")
    return float(value)


def _pair(name: str, value: Any, what: str) -> tuple[Any, Any]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise ValueError(f"{name} must be a pair {what}, got {value!r}")
    return value[0], value[1]


def _check_size(name: str, value: Any, low: int) -> tuple[int, int]:
    w, h = _pair(name, value, "(width, height) of integers")
    return _check_int(f"{name} width", w, low), _check_int(f"{name} height", h, low)


def _check_range(name: str, value: Any) -> tuple[float, float]:
    lo, hi = _pair(name, value, "(low, high) of numbers")
    for v in (lo, hi):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ValueError(f"{name} must be a pair (low, high) of finite numbers, got {value!r}")
    if lo > hi:
        raise ValueError(f"{name} low {lo} is above its high {hi}")
    return float(lo), float(hi)


def _check_categories(value: Any) -> tuple[str, ...]:
    if value is None:
        return TABLETOP_CATEGORIES
    if isinstance(value, str):
        value = (value,)
    if not isinstance(value, (list, tuple)) or not all(isinstance(c, str) for c in value):
        raise ValueError(f"categories must be a category name or a list of them, got {value!r}")
    if not value:
        raise ValueError("categories is empty")
    return tuple(check_category(c) for c in value)
