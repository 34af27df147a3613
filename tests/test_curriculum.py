"""The Grasp start-state curriculum: the reset option start="pregrasp", the wrapper that draws it,
the schedule and the callback that sets it, and the trainer's checks."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv

import openad_gym  # noqa: F401
from openad_gym.agents.curriculum import PregraspCurriculum, PregraspStarts, pregrasp_share
from openad_gym.agents.train import TrainSettings
from openad_gym.envs.grasp import PREGRASP_HEIGHT

torch.set_num_threads(1)


def test_share_falls_linearly_to_zero():
    assert pregrasp_share(0, 0.5, 100) == 0.5
    assert pregrasp_share(50, 0.5, 100) == pytest.approx(0.25)
    assert pregrasp_share(100, 0.5, 100) == 0.0 and pregrasp_share(150, 0.5, 100) == 0.0
    assert pregrasp_share(0, 0.5, 0) == 0.0


def test_pregrasp_start_puts_the_open_tool_over_the_proposal():
    env = gym.make("OpenADGrasp-v0", perception="oracle", grasp_proposal=True, grasp_approach="top")
    # seed 1006: a knife by its handle (from the pregrasp start one trigger lifts 4 of the 12
    # episodes from seed 1000, oracle masks; seed 1004's mug did until the planner's grasps from
    # above a part's top)
    home_obs, home_info = env.reset(seed=1006)
    assert "start" not in home_info
    obs, info = env.reset(seed=1006, options={"start": "pregrasp"})
    assert info["start"] == "pregrasp" and info["category"] == home_info["category"]
    base = env.unwrapped
    offset = base.scene.tcp_mat @ obs["grasp_offset"]  # world frame: the proposal is straight below
    np.testing.assert_allclose(offset, [0.0, 0.0, -PREGRASP_HEIGHT], atol=0.01)
    assert abs(obs["grasp_plan"][0]) < 0.05 and obs["gripper"][0] > 0.9  # turned to the yaw, open
    assert np.linalg.norm(home_obs["grasp_offset"]) > 0.1  # from home it is far
    # going straight down and grasping there lifts the object
    for _ in range(10):
        off = base.scene.tcp_mat @ obs["grasp_offset"]
        if np.linalg.norm(off) < 0.005:
            break
        obs, *_ = env.step(np.array([*np.clip(off / 0.02, -1, 1), 0.0, -1.0], dtype=np.float32))
    obs, r, term, trunc, info = env.step(np.array([0, 0, 0, 0, 1.0], dtype=np.float32))
    assert info["is_success"] and term
    env.close()


def test_bad_start_values_are_named():
    env = gym.make("OpenADGrasp-v0", perception="oracle")
    with pytest.raises(ValueError, match="start must be one of .*'sideways'"):
        env.reset(seed=0, options={"start": "sideways"})
    env.close()
    touch = gym.make("OpenADTouch-v0", perception="oracle")
    with pytest.raises(ValueError, match="unknown reset option 'start'"):
        touch.reset(seed=0, options={"start": "pregrasp"})
    touch.close()


class _Recorder(gym.Env):
    """Records the reset options it gets."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))

    def __init__(self):
        self.options: list[dict | None] = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.options.append(options)
        return np.zeros(1, np.float32), {}

    def step(self, action):
        return np.zeros(1, np.float32), 0.0, True, False, {}


def test_wrapper_draws_the_share_and_is_seeded():
    def starts(seed: int, share: float) -> list[bool]:
        inner = _Recorder()
        env = PregraspStarts(inner, share=share)
        env.reset(seed=seed, options={"category": "Mug"})
        for _ in range(399):
            env.reset()
        assert all(o is None or o.get("category", "Mug") == "Mug" for o in inner.options)
        return [bool(o and o.get("start") == "pregrasp") for o in inner.options]

    a = starts(3, 0.25)
    assert a == starts(3, 0.25)  # same seed, same starts
    assert 0.18 < np.mean(a) < 0.32
    assert not any(starts(3, 0.0))
    with pytest.raises(ValueError, match="from 0 to 1, got 1.5"):
        PregraspStarts(_Recorder(), share=1.5)


def test_callback_sets_the_share_from_the_step_count():
    venv = DummyVecEnv([lambda: PregraspStarts(_Recorder(), share=0.5) for _ in range(2)])
    cb = PregraspCurriculum(0.5, 1000)
    cb.model = SimpleNamespace(num_timesteps=750, logger=configure(None, []), get_env=lambda: venv)
    cb.on_rollout_start()
    assert venv.get_attr("share") == [pytest.approx(0.125)] * 2


def test_trainer_refuses_a_curriculum_it_cannot_run():
    with pytest.raises(ValueError, match="curriculum for OpenADGrasp-v0"):
        TrainSettings(env_id="OpenADTouch-v0", pregrasp_starts=0.5, pregrasp_until=1000)
    with pytest.raises(ValueError, match="pregrasp_until"):
        TrainSettings(env_id="OpenADGrasp-v0", pregrasp_starts=0.5, pregrasp_until=0)
    with pytest.raises(ValueError, match="pregrasp_starts .* from 0 to 1"):
        TrainSettings(env_id="OpenADGrasp-v0", pregrasp_starts=2.0, pregrasp_until=10)
