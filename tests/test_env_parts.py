"""The env's parts on their own: the sampler (shared with the evaluation), the transforms, the
depth-noise option, the retry seed."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import openad_gym  # noqa: F401
from openad_gym import transforms as T
from openad_gym.envs.config import EnvConfig
from openad_gym.envs.goals import training_goals
from openad_gym.envs.sampler import EpisodeSampler, check_options, retry_seed
from openad_gym.vocabulary import TABLETOP_CATEGORIES


def test_the_env_draws_with_its_sampler():
    env = gym.make("OpenADTouch-v0", perception="oracle", num_points=64)
    _, info = env.reset(seed=4)
    sampler = EpisodeSampler.from_config(EnvConfig(perception="oracle"), None, "OpenADTouchEnv")
    draw = sampler.draw(np.random.default_rng(4), {})  # gymnasium seeds np_random as default_rng(seed)
    assert (draw.category, draw.goal.phrase) == (info["category"], info["goal"])
    env.close()


def test_evaluation_plan_uses_the_env_rules():
    from openad_gym.agents.evaluate import plan_episodes

    sampler = EpisodeSampler(training_goals(), TABLETOP_CATEGORIES, require_drawable=False)
    assert plan_episodes(training_goals(), TABLETOP_CATEGORIES, 20, seed=3) == sampler.plan(20, seed=3)


def test_reset_options_are_checked():
    with pytest.raises(ValueError, match="unknown reset option 'colour'"):
        check_options({"colour": "red"})
    with pytest.raises(ValueError, match="must be a dict"):
        check_options(["Mug"])


def test_retry_seed_is_derived_from_the_episode_seed():
    assert retry_seed(5, 0) == 5 and retry_seed(None, 3) is None
    assert retry_seed(5, 1) == retry_seed(5, 1) != retry_seed(5, 2)
    assert 0 <= retry_seed(5, 1) < 2**63


def test_transforms_round_trip():
    rng = np.random.default_rng(0)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    mat = mat.reshape(3, 3)
    pos = rng.normal(size=3)
    pts = rng.normal(size=(10, 3))
    np.testing.assert_allclose(T.frame_to_world(T.world_to_frame(pts, pos, mat), pos, mat), pts, atol=1e-12)
    back = T.mat_to_quat(mat)  # the same rotation (a quaternion's sign is free), unit, w first
    np.testing.assert_allclose(back * np.sign(back[0] * q[0]), q, atol=1e-12)
    assert T.mat_to_quat(np.eye(3)).tolist() == [1.0, 0.0, 0.0, 0.0]
    cam = T.look_at_mat(np.array([1.0, 0.5, 1.2]), np.array([0.6, 0.0, 0.4]))
    fwd = -cam[:, 2]
    np.testing.assert_allclose(fwd, (np.array([-0.4, -0.5, -0.8])) / np.linalg.norm([0.4, 0.5, 0.8]))
    with pytest.raises(ValueError, match="coincide"):
        T.look_at_mat(np.zeros(3), np.zeros(3))


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5, math.pi / 2])
def test_one_yaw_convention(yaw):
    rot = T.tool_rotation(yaw)
    assert T.tool_yaw(rot) == pytest.approx(yaw)
    np.testing.assert_allclose(rot[:, 1], T.closing_axis(yaw), atol=1e-12)  # fingers close along tool y
    np.testing.assert_allclose(T.tool_rotation_cs(np.array([math.cos(yaw), math.sin(yaw)])), rot, atol=1e-12)


def test_depth_noise_is_an_env_option_seeded_by_the_env():
    def depths(noise: bool, seed: int) -> np.ndarray:
        env = gym.make("OpenADTouch-v0", perception="oracle", obs_mode="depth", num_points=64, depth_noise=noise)
        obs, _ = env.reset(seed=seed)
        out = [obs["depth"]]
        for _ in range(2):
            obs, *_ = env.step(np.zeros(4))
            out.append(obs["depth"])
        env.close()
        return np.stack(out)

    clean, noisy, again = depths(False, 1), depths(True, 1), depths(True, 1)
    assert noisy.shape == clean.shape and noisy.dtype == np.uint8
    assert (noisy != clean).mean() > 0.01  # the noise shows
    np.testing.assert_array_equal(noisy, again)  # and is the env's: the same seed, the same noise
    assert not np.array_equal(noisy[1], noisy[2])  # fresh noise each step
    with pytest.raises(ValueError, match="depth_noise must be True or False"):
        gym.make("OpenADTouch-v0", perception="oracle", depth_noise="yes")
