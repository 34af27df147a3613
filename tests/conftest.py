"""Shared test helpers and fixtures (tests import nothing from one another; they use these).

Fixtures: ``toy_env_id`` (``ToyTouch-v0`` registered), ``toy_other_env_id`` (``ToyReach-v0``,
the same env under another id), ``toy_hp`` (a hyperparameter folder with a tiny PPO config for
the toy env), ``toy_env_cls`` (:class:`ToyTouchEnv`, to make or subclass), ``toy_categories``
and ``toy_object`` (a small labelled :class:`ObjectInstance` factory).

``ToyTouch-v0`` is a small stand-in for the openad-gym envs, used to test the agents layer in
isolation: a point "fingertip" moves by up to 2 cm a step toward a target region; the
observation carries the region centroid relative to the tip in the gripper frame of a top-down
tool at yaw 0 (``tcp_yaw`` (1, 0), as the real env's ``state`` mode does) and the info dict the
same keys as the real envs. ``perception="detector"`` adds a fixed offset error to the region the
policy sees. It offers the scripted baselines' interface (``cfg``, ``perceived_scene()``,
``tool_frame()``, envs/perceived_scene.py) with a view too sparse to plan on, so the baseline
steers by the observation's region summary.

Tests marked ``@pytest.mark.slow`` are deselected by default (``addopts`` in pyproject.toml);
run them with ``bash scripts/test.sh -m slow`` or everything with ``bash scripts/test.sh -m ""``.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from openad_gym.envs.perceived_scene import PerceivedScene

from openad_gym.objects.base import ObjectInstance, Part, Region
from openad_gym.vocabulary import AFFORDANCES

TOY_ID = "ToyTouch-v0"
@pytest.fixture(scope="session", autouse=True)
def _convex_cache(tmp_path_factory):
    """Mesh objects' convex pieces (objects/convex.py) go to a folder of the session, not ~/.cache."""
    os.environ["OPENAD_GYM_CACHE"] = str(tmp_path_factory.mktemp("openad_gym_cache"))
    yield


TOOL_AT_YAW_0 = np.diag([-1.0, 1.0, -1.0])
"""The top-down tool frame at yaw 0 in the world (openad_gym/transforms.py)."""
TOY_OTHER_ID = "ToyReach-v0"
"""The same toy under another id (a policy trained on one is refused on the other)."""
TOY_CATEGORIES = ("Mug", "Bottle", "Knife")


class ToyTouchEnv(gym.Env):
    """Reach a target point within 1.5 cm; dense reward -distance, +10 on success."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, perception: str = "detector", obs_mode: str = "state", reward_mode: str = "dense",
                 render_mode: str | None = None, extra_obs: int = 0, interrupt_at: int = 0,
                 missing_detector: bool = False, crash_at: int = 0, sigint_at: int = 0):
        if perception not in ("detector", "oracle"):
            raise ValueError(f"unknown perception {perception!r}")
        if perception == "detector" and missing_detector:  # like the real envs without a checkpoint
            raise FileNotFoundError("no shipped detector checkpoint at assets/detector/detector.pt")
        self.perception = perception
        self.interrupt_at = interrupt_at  # raise KeyboardInterrupt at this step count (tests resume)
        self.crash_at = crash_at  # raise RuntimeError at this step count (tests error recovery)
        self.sigint_at = sigint_at  # send this process a real SIGINT at this step count (tests Ctrl-C)
        self.steps = 0
        self.render_mode = render_mode
        self.categories = TOY_CATEGORIES
        entries = {
            "tcp_pos": spaces.Box(-1, 1, (3,), np.float32),
            "tcp_yaw": spaces.Box(-1, 1, (2,), np.float32),
            "region_centroid": spaces.Box(-2, 2, (3,), np.float32),
            "region_normal": spaces.Box(-1, 1, (3,), np.float32),
            "object_pos": spaces.Box(-2, 2, (3,), np.float32),
            "gripper": spaces.Box(0, 1, (3,), np.float32),
        }
        if extra_obs:
            entries["extra"] = spaces.Box(-1, 1, (extra_obs,), np.float32)
        self.observation_space = spaces.Dict(entries)
        self.action_space = spaces.Box(-1, 1, (4,), np.float32)
        self.tip = np.zeros(3)
        self.target = np.zeros(3)
        self.bias = np.zeros(3)
        self.width = 1.0
        self.goal, self.affordance, self.category = "grasp", "grasp", "Mug"

    def _obs(self) -> dict:
        seen = TOOL_AT_YAW_0.T @ (self.target + self.bias - self.tip)  # gripper frame
        obs = {
            "tcp_pos": self.tip.astype(np.float32),
            "tcp_yaw": np.array([1.0, 0.0], np.float32),
            "region_centroid": seen.astype(np.float32),
            "region_normal": np.array([0, 0, -1], np.float32),
            "object_pos": seen.astype(np.float32),
            "gripper": np.array([self.width, 0, 0], np.float32),
        }
        if "extra" in self.observation_space.spaces:
            obs["extra"] = np.zeros(self.observation_space["extra"].shape, np.float32)
        return obs

    def _info(self, success: bool) -> dict:
        return {"is_success": success, "category": self.category, "goal": self.goal,
                "affordance": self.affordance, "goal_seen": self.goal in AFFORDANCES, "failure": None}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = options or {}
        self.goal = options.get("goal", "grasp")
        self.affordance = options.get("affordance", self.goal)
        self.category = options.get("category", "Mug")
        self.tip = self.np_random.uniform(-0.1, 0.1, 3)
        self.target = self.np_random.uniform(-0.15, 0.15, 3)
        # "detector" errs by 3 cm on synonyms (unseen phrases), like a weaker zero-shot mask
        unseen = self.goal not in AFFORDANCES
        self.bias = np.array([0.03, 0.0, 0.0]) if (self.perception == "detector" and unseen) else np.zeros(3)
        self.width = 1.0
        return self._obs(), self._info(False)

    def step(self, action):
        self.steps += 1
        if self.interrupt_at and self.steps == self.interrupt_at:
            raise KeyboardInterrupt
        if self.sigint_at and self.steps == self.sigint_at:
            os.kill(os.getpid(), signal.SIGINT)
        if self.crash_at and self.steps % self.crash_at == 0:
            raise RuntimeError("toy simulation went unstable")
        action = np.clip(np.asarray(action, dtype=np.float64), -1, 1)
        self.tip = np.clip(self.tip + 0.02 * action[:3], -0.5, 0.5)
        self.width = float((1.0 - action[-1]) / 2.0)  # like the real envs: -1 open, +1 closed
        dist = float(np.linalg.norm(self.tip - self.target))
        success = dist < 0.015
        reward = -dist + (10.0 if success else 0.0)
        return self._obs(), reward, success, False, self._info(success)

    # The scripted baselines' interface (envs/perceived_scene.py): nothing perceived to plan on
    cfg = type("ToyConfig", (), {"max_delta": 0.02, "max_yaw_delta": 0.15, "target_clip": 0.04,
                                 "control_mode": "pd_ee_delta_pos", "grasp_approach": "top"})()

    def perceived_scene(self) -> PerceivedScene:
        none = np.zeros((0, 3))
        return PerceivedScene(none, np.zeros(0), none, self.target.copy(), np.array([0.0, 0.0, 1.0]), -0.5,
                              np.zeros(2), np.zeros(3), distinct=0)

    def tool_frame(self) -> tuple[np.ndarray, np.ndarray]:
        return self.tip.copy(), TOOL_AT_YAW_0.copy()

    def render(self):
        img = np.full((32, 32, 3), 255, np.uint8)
        for p, colour in ((self.target, (255, 0, 0)), (self.tip, (0, 0, 255))):
            u, v = (np.clip((p[:2] + 0.5) * 32, 0, 31)).astype(int)
            img[v, u] = colour
        return img


def register_toy() -> str:
    """Register ``ToyTouch-v0`` (and ``ToyReach-v0``, the same env) once; returns the first id."""
    for env_id in (TOY_ID, TOY_OTHER_ID):
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=ToyTouchEnv, max_episode_steps=40)
    return TOY_ID


TOY_YAML = """
ToyTouch-v0:
  policy: MultiInputPolicy
  n_envs: 2
  n_timesteps: 512
  normalize: {norm_obs: true, norm_reward: true}
  env_kwargs: {}
  callback:
    - openad_gym.agents.zoo.OpenADRunCallback: {eval_freq: 256, eval_episodes: 3, checkpoint_freq: 256}
  n_steps: 128
  batch_size: 64
  n_epochs: 2
  learning_rate: lin_3e-4
  gamma: 0.98
  policy_kwargs: {net_arch: [32, 32]}
"""


def write_toy_hyperparams(directory: Path) -> None:
    """A tiny PPO config for ToyTouch-v0 in ``directory`` (a zoo file, ``ppo.yaml``)."""
    (directory / "ppo.yaml").write_text(TOY_YAML)


def toy_object(category: str, rng: np.random.Generator) -> ObjectInstance:
    """A cylinder body (contain on its top third) with a box handle (grasp), 3 random sizes."""
    r = float(rng.uniform(0.03, 0.05))
    h = float(rng.uniform(0.04, 0.07))
    hw = float(rng.uniform(0.006, 0.012))
    parts = (
        Part("body", "cylinder", (r, h, 0.0), (0.0, 0.0, h)),
        Part("handle", "box", (0.01, hw, 0.6 * h), (r + 0.01, 0.0, h)),
    )
    regions = (
        Region("grasp", "box", (0.012, hw + 0.002, 0.6 * h + 0.002), (r + 0.01, 0.0, h)),
        Region("contain", "cylinder", (r + 0.001, 0.3 * h, 0.0), (0.0, 0.0, 1.7 * h)),
    )
    return ObjectInstance(category, {"r": r, "h": h, "hw": hw}, parts, regions)


@pytest.fixture(scope="session")
def toy_env_id() -> str:
    """``ToyTouch-v0``, registered (with ``ToyReach-v0``)."""
    return register_toy()


@pytest.fixture(scope="session")
def toy_other_env_id(toy_env_id: str) -> str:
    """``ToyReach-v0``: the toy env under another id (a policy trained on one is refused on the other)."""
    return TOY_OTHER_ID


@pytest.fixture
def toy_hp(tmp_path: Path, toy_env_id: str) -> Path:
    """A hyperparameter folder holding ``ppo.yaml``, a zoo file with a tiny PPO section for ToyTouch-v0."""
    d = tmp_path / "hp"
    d.mkdir()
    write_toy_hyperparams(d)
    return d


@pytest.fixture
def toy_settings(toy_env_id: str, toy_hp: Path) -> Callable[..., Any]:
    """``toy_settings(out, **kw)``: TrainSettings for the toy env (seed 3, the toy recipe, no progress bar)."""
    from openad_gym.agents.train import TrainSettings

    def make(out, **kw):
        return TrainSettings(env_id=toy_env_id, algo="ppo", seed=3, out=out, hyperparams_dir=toy_hp,
                             progress_bar=False, **kw)
    return make


@pytest.fixture(scope="session")
def toy_env_cls() -> type[ToyTouchEnv]:
    """The toy env class (make it directly, or subclass it)."""
    return ToyTouchEnv


@pytest.fixture(scope="session")
def toy_categories() -> tuple[str, ...]:
    """The categories the toy env draws from."""
    return TOY_CATEGORIES


@pytest.fixture(scope="session", name="toy_object")
def toy_object_fixture() -> Callable[[str, np.random.Generator], ObjectInstance]:
    """:func:`toy_object`: a cylinder body (contain) with a box handle (grasp)."""
    return toy_object


@pytest.fixture(scope="session")
def toy_detector_data(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(data folder, text model folder): a toy point-cloud data set (6 train / 3 val / 3 test
    shapes, 512 points, one view) and a tiny random BERT. Shared: read it, never write into it."""
    from openad_gym.affordance.toy import write_tiny_text_model, write_toy_dataset

    root = tmp_path_factory.mktemp("toy_detector_data")
    write_toy_dataset(root, {"train": 6, "val": 3, "test": 3}, n=512, views=1)
    return root, write_tiny_text_model(tmp_path_factory.mktemp("tiny_bert"), "bert")


@pytest.fixture
def sigint_raises():
    """SIGINT raises KeyboardInterrupt in this process for the test, as under a terminal (a shell
    that starts pytest in the background hands it SIGINT ignored); the old handler comes back after."""
    import signal

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)
