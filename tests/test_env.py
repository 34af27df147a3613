"""The Gymnasium envs: API checks (Gymnasium and SB3) for every obs_mode, vector envs,
determinism, reset options and bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401  (registers the envs)
from openad_gym.envs.registration import ENV_SPECS, register_all

torch.set_num_threads(1)
ORACLE = dict(perception="oracle", num_points=256)


def make(env_id: str = "OpenADTouch-v0", **kw) -> gym.Env:
    return gym.make(env_id, **{**ORACLE, **kw})


def test_registered_once_with_string_entry_points():
    register_all()
    register_all()  # idempotent
    for env_id, (entry, steps) in ENV_SPECS.items():
        spec = gym.spec(env_id)
        assert spec.entry_point == entry and isinstance(spec.entry_point, str)
        assert spec.max_episode_steps == steps


@pytest.mark.parametrize("obs_mode", ["state", "depth", "pointcloud"])
def test_gymnasium_check_env(obs_mode):
    from gymnasium.utils.env_checker import check_env

    env = make(obs_mode=obs_mode)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id,obs_mode", [("OpenADTouch-v0", "state"), ("OpenADGrasp-v0", "state"),
                                             ("OpenADTouch-v0", "depth"), ("OpenADTouch-v0", "pointcloud")])
def test_sb3_check_env(env_id, obs_mode):
    from stable_baselines3.common.env_checker import check_env

    env = make(env_id, obs_mode=obs_mode)
    check_env(env.unwrapped, warn=True)
    env.close()


def test_observation_contents_and_info_keys():
    env = make(obs_mode="depth")
    obs, info = env.reset(seed=3, options={"category": "Mug", "goal": "grasp"})
    assert env.observation_space.contains(obs)
    for key in ("is_success", "category", "goal", "affordance", "goal_seen", "contacts", "failure"):
        assert key in info
    assert info["category"] == "Mug" and info["goal"] == "grasp" and info["affordance"] == "grasp"
    assert info["goal_seen"] is True and info["failure"] is None
    assert obs["depth"].shape == (1, 48, 64) and obs["depth"].dtype == np.uint8
    assert obs["affordance_mask"].shape == obs["depth"].shape
    # the mask lies on the object: every masked pixel has a depth reading
    assert obs["affordance_mask"].any() and np.all(obs["depth"][obs["affordance_mask"] > 0] > 0)
    # oracle region: the handle's points, relative to the gripper, agree with the ground truth
    u = env.unwrapped
    assert 0 < obs["region_size"][0] < 1
    pos, mat = u.object_pose()
    truth_world = u.ground_truth.points @ mat.T + pos
    region_world = u.scene.tcp_mat @ obs["region_centroid"] + u.scene.tcp_pos
    assert np.min(np.linalg.norm(truth_world - region_world, axis=1)) < 0.03
    obs, r, term, trunc, info = env.step(np.zeros(4))
    assert env.observation_space.contains(obs) and isinstance(r, float)
    env.close()


def test_unseen_goal_scored_through_given_affordance():
    env = make()
    obs, info = env.reset(seed=0, options={"goal": "hold it by the loop", "affordance": "grasp"})
    assert info["goal"] == "hold it by the loop" and info["affordance"] == "grasp"
    assert info["goal_seen"] is False
    assert "grasp" in openad_gym.vocabulary.CATEGORY_AFFORDANCES[info["category"]]
    obs, info = env.reset(seed=0, options={"goal": "grab"})  # a known synonym: its affordance is known
    assert info["affordance"] == "grasp" and info["goal_seen"] is False
    env.close()


def test_same_seed_same_actions_same_rollout():
    def rollout():
        env = make(obs_mode="pointcloud")
        obs, _ = env.reset(seed=11)
        rng = np.random.default_rng(5)
        out = [obs]
        rewards = []
        for _ in range(15):
            obs, r, *_ = env.step(rng.uniform(-1, 1, 4))
            out.append(obs)
            rewards.append(r)
        env.close()
        return out, rewards

    a, ra = rollout()
    b, rb = rollout()
    assert ra == rb
    for oa, ob in zip(a, b):
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])


def test_draws_differ_across_seeds_and_stay_in_tabletop_set():
    env = make()
    cats = {env.reset(seed=s)[1]["category"] for s in range(12)}
    assert len(cats) >= 4
    assert cats <= set(openad_gym.vocabulary.TABLETOP_CATEGORIES)
    env.close()


def test_bad_input_is_a_clear_error():
    env = make()
    with pytest.raises(ValueError, match="unknown category 'Spaceship'"):
        env.reset(seed=0, options={"category": "Spaceship"})
    with pytest.raises(ValueError, match="non-empty"):
        env.reset(seed=0, options={"goal": "  "})
    with pytest.raises(ValueError, match="give its affordance"):
        env.reset(seed=0, options={"goal": "make it sing"})
    with pytest.raises(ValueError, match="cannot be scored on a Mug"):
        env.reset(seed=0, options={"category": "Mug", "goal": "cut"})
    with pytest.raises(ValueError, match="unknown reset option 'colour'"):
        env.reset(seed=0, options={"colour": "red"})
    env.reset(seed=0)  # the same env: refused resets leave it (and Gymnasium's checker) working
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan, 0, 0, 0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    obs, *_ = env.step(np.array([50.0, -50.0, 3.0, 9.0]))  # out of range: clipped, not an error
    assert env.observation_space.contains(obs)
    env.close()
    with pytest.raises(ValueError, match="unknown obs_mode"):
        make(obs_mode="rgbd")
    with pytest.raises(ValueError, match="unknown env keyword 'obsmode'"):
        make(obsmode="state")
    with pytest.raises(ValueError, match="unknown category"):
        make(categories=("Mug", "Teapot"))


@pytest.mark.parametrize("env_id", ["OpenADTouch-v0", "OpenADGrasp-v0"])
def test_a_refused_first_reset_leaves_the_env_working(env_id):
    """The ids register without Gymnasium's PassiveEnvChecker (it marks its first reset checked
    before calling the env, so a refused first reset broke every later step); check_env above
    checks the envs in full instead."""
    from gymnasium.wrappers import PassiveEnvChecker

    bad = {"category": "Hat", "goal": "wear"}  # unreachable for Touch, no Grasp goal
    env = make(env_id)
    wrapper = env
    while wrapper is not env.unwrapped:
        assert not isinstance(wrapper, PassiveEnvChecker)
        wrapper = wrapper.env
    for _ in range(2):  # refused twice in a row, by name
        with pytest.raises(ValueError, match="wear"):
            env.reset(seed=0, options=bad)
    obs, info = env.reset(seed=0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        assert env.observation_space.contains(obs) and np.isfinite(reward)
    env.close()


def test_reset_that_fails_after_the_rebuild_leaves_no_episode_to_step(monkeypatch):
    """A reset that raises once the scene was rebuilt for its draw leaves no stale episode behind."""
    import openad_gym.envs.base as base

    env = make()
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    capture = base.capture_object

    def broken(*args, **kwargs):
        raise RuntimeError("camera unplugged")

    monkeypatch.setattr(base, "capture_object", broken)
    with pytest.raises(RuntimeError, match="camera unplugged"):
        env.reset(seed=1)
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step(np.zeros(4, np.float32))
    monkeypatch.setattr(base, "capture_object", capture)
    obs, _ = env.reset(seed=1)
    obs, *_ = env.step(np.zeros(4, np.float32))
    assert env.observation_space.contains(obs)
    env.close()


def test_missing_checkpoint_says_how_to_get_one(tmp_path):
    with pytest.raises(FileNotFoundError, match="perception='oracle'"):
        gym.make("OpenADTouch-v0", checkpoint=str(tmp_path / "nope.pt"))


def test_object_off_table_truncates_with_failure():
    env = make()
    env.reset(seed=0)
    u = env.unwrapped
    adr = u.scene.object_qpos_adr
    u.scene.data.qpos[adr:adr + 3] = [2.0, 2.0, -0.5]  # the object falls beside the table
    obs, r, term, trunc, info = env.step(np.zeros(4))
    assert trunc and not term and info["failure"] == "object_off_table"
    assert env.observation_space.contains(obs)
    env.close()


def test_unstable_simulation_truncates_with_finite_obs():
    env = make()
    env.reset(seed=0)
    u = env.unwrapped
    u.scene.data.qvel[:] = 1e9  # a blown-up state
    obs, r, term, trunc, info = env.step(np.zeros(4))
    assert trunc and info["failure"] == "unstable_simulation"
    assert all(np.all(np.isfinite(v)) for v in obs.values())
    env.close()


def test_yaw_control_mode_turns_the_gripper():
    env = make(control_mode="pd_ee_delta_pos_yaw")
    assert env.action_space.shape == (5,)
    obs, _ = env.reset(seed=0)
    yaw0 = np.arctan2(obs["tcp_yaw"][1], obs["tcp_yaw"][0])
    for _ in range(8):
        obs, *_ = env.step(np.array([0, 0, 0, 1.0, -1.0]))
    yaw1 = np.arctan2(obs["tcp_yaw"][1], obs["tcp_yaw"][0])
    assert abs(yaw1 - yaw0) > 0.5
    env.close()


def test_actions_move_the_tool_and_the_gripper():
    env = make()
    obs, _ = env.reset(seed=0)
    z0, w0 = obs["tcp_pos"][2], obs["gripper"][0]
    for _ in range(5):
        obs, *_ = env.step(np.array([0, 0, 1.0, 1.0]))  # up, close
    assert obs["tcp_pos"][2] - z0 > 0.06  # about 2 cm a step
    assert obs["gripper"][0] < w0 - 0.5
    env.close()


def test_vector_envs():
    from gymnasium.vector import AsyncVectorEnv
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    fns = [lambda: make() for _ in range(2)]
    venv = AsyncVectorEnv(fns)
    obs, info = venv.reset(seed=0)
    assert obs["tcp_pos"].shape == (2, 3)
    obs, r, term, trunc, info = venv.step(np.zeros((2, 4)))
    assert r.shape == (2,)
    venv.close()
    sb = make_vec_env("openad_gym:OpenADTouch-v0", n_envs=2, vec_env_cls=SubprocVecEnv, env_kwargs=ORACLE)
    obs = sb.reset()
    obs, r, done, infos = sb.step(np.zeros((2, 4)))
    assert obs["region_points"].shape == (2, 48) and "is_success" in infos[0]
    sb.close()


def test_render_modes():
    env = make(render_mode="rgb_array", render_size=(96, 72))
    env.reset(seed=0, options={"category": "Mug", "goal": "grasp"})
    frame = env.render()
    assert frame.shape == (72, 96, 3) and frame.dtype == np.uint8
    env.close()
    env = make(render_mode="depth_array", render_size=(96, 72))
    env.reset(seed=0)
    depth = env.render()
    assert depth.shape == (72, 96) and np.all(depth > 0)
    env.close()


def test_unreachable_pairs_measure_unreachable():
    """envs/goals.py UNREACHABLE is a measurement: the env's reachability check finds no point."""
    from openad_gym.envs.goals import UNREACHABLE

    env = gym.make("OpenADTouch-v0", perception="oracle", num_points=256, reachable_goals=False)
    for category, affordance in sorted(UNREACHABLE):
        for seed in range(3):
            env.reset(seed=seed, options={"category": category, "affordance": affordance, "goal": affordance})
            assert len(env.unwrapped.episode.reachable) == 0, (category, affordance, seed)
    env.reset(seed=0, options={"category": "Hat", "affordance": "grasp", "goal": "grasp"})
    assert len(env.unwrapped.episode.reachable) > 0  # the brim of the same hat is reachable
    env.close()
