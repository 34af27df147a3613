"""``gymnasium.make(id)`` with no keywords is the configuration each shipped policy was trained on,
the shipped policy runs an episode there through ``load_policy``, and a policy loaded against an
env whose task keywords differ from its ``policy.json`` is refused by name (issue 10 item 4)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401
from openad_gym.agents.policies import load_policy, shipped_policy_dir
from openad_gym.agents.policy_io import EVALUATION_KEYWORDS, MODEL_FILE, check_policy_folder, read_meta, same_value
from openad_gym.envs.registration import ENV_DEFAULTS, ENV_SPECS, GRASP_ID, TOUCH_ID

torch.set_num_threads(1)

SHIPPED = sorted(p.name for p in shipped_policy_dir(TOUCH_ID).parent.iterdir() if (p / MODEL_FILE).is_file())


def test_every_env_id_ships_a_policy():
    assert SHIPPED == sorted(ENV_SPECS)


def test_every_policy_json_under_assets_loads_with_what_it_needs():
    # every shipped folder (routes and baselines included, wherever one holds a policy.json) names
    # its env id and env keywords and holds the vecnormalize.pkl its normalize entry asks for
    assets = shipped_policy_dir(TOUCH_ID).parent.parent
    found = sorted(assets.rglob("policy.json"))
    assert {p.parent.name for p in found} >= set(SHIPPED), found
    for path in found:
        meta = check_policy_folder(path.parent)
        assert meta["env_id"] in ENV_SPECS, path


@pytest.mark.parametrize("env_id", SHIPPED)
def test_shipped_policy_runs_an_episode_on_the_make_defaults(env_id):
    meta = read_meta(shipped_policy_dir(env_id))
    assert meta["env_id"] == env_id
    env = gym.make(env_id)  # no keywords: the shipped detector, the policy's configuration
    try:
        cfg = env.unwrapped.cfg
        for key, value in meta["env_kwargs"].items():  # evaluation keywords included: their defaults too
            assert same_value(getattr(cfg, key), value), (key, getattr(cfg, key), value)
        policy = load_policy("default", env)
        obs, info = env.reset(seed=1000)
        policy.reset(env, obs, info)
        for steps in range(1, env.spec.max_episode_steps + 1):
            action = policy.act(obs)
            assert env.action_space.contains(np.asarray(action, dtype=np.float32))
            obs, reward, terminated, truncated, info = env.step(action)
            assert np.isfinite(reward)
            if terminated or truncated:
                break
        assert terminated or truncated  # within the registered time limit
    finally:
        env.close()


@pytest.mark.parametrize("env_id", SHIPPED)
def test_the_card_one_liner_is_the_make_defaults(env_id):
    from openad_gym.agents.ship import make_line

    folder = shipped_policy_dir(env_id)
    assert make_line(env_id, read_meta(folder)["env_kwargs"]) == f'gymnasium.make("{env_id}")'
    assert f'load_policy("default", gymnasium.make("{env_id}"))' in (folder / "card.md").read_text()


def test_grasp_defaults_to_the_primitive_the_proposal_and_body_grasps_whichever_way_it_is_made():
    from openad_gym.envs.config import GRASP_PRIMITIVE
    from openad_gym.envs.grasp import OpenADGraspEnv

    assert ENV_DEFAULTS == {TOUCH_ID: {}, GRASP_ID: {"control_mode": GRASP_PRIMITIVE, "grasp_proposal": True,
                                                     "command_obs": True, "proposal_near": True,
                                                     "grasp_approach": "auto"}}
    assert gym.spec(GRASP_ID).kwargs == ENV_DEFAULTS[GRASP_ID]
    made = gym.make(GRASP_ID, perception="oracle", num_points=128)
    direct = OpenADGraspEnv(perception="oracle", num_points=128)
    vec = gym.make_vec(GRASP_ID, num_envs=1, perception="oracle", num_points=128)
    assert made.unwrapped.cfg.control_mode == direct.cfg.control_mode == GRASP_PRIMITIVE
    # dx, dy, dz, yaw rate, orientation (> 0 horizontal), trigger
    assert made.action_space.shape == direct.action_space.shape == vec.single_action_space.shape == (6,)
    for space in (made.observation_space, direct.observation_space, vec.single_observation_space):
        assert {"grasp_offset", "grasp_plan", "tcp_command", "grasp_side"} <= set(space.spaces)
    for env in (made, direct):  # bodies are goals, however the env was made
        assert "wrap_grasp" in env.unwrapped.task_affordances
        assert "wrap_grasp" in {g.affordance for g in env.unwrapped.goals}
    old = gym.make(GRASP_ID, perception="oracle", num_points=128, control_mode="pd_ee_delta_pos", grasp_approach="top")
    assert old.action_space.shape == (4,)  # the explicit keywords still win
    for env in (made, direct, vec, old):
        env.close()


def test_a_mismatched_env_is_refused_naming_the_keyword_and_both_values():
    env = gym.make(GRASP_ID, perception="oracle", num_points=128, control_mode="pd_ee_delta_pos", grasp_approach="top")
    with pytest.raises(ValueError, match=r"trained with control_mode='pd_ee_delta_pos_yaw_grasp' \(its policy\.json\), "
                                         r"but this OpenADGrasp-v0 has control_mode='pd_ee_delta_pos'"):
        load_policy("default", env)
    env.close()
    # the same spaces, another task: only the keyword check can tell
    env = gym.make(GRASP_ID, perception="oracle", num_points=128, reward_mode="sparse")
    with pytest.raises(ValueError, match=r"reward_mode='dense' .* has reward_mode='sparse'"):
        load_policy(shipped_policy_dir(GRASP_ID), env)
    env.close()


def test_a_policy_for_another_action_is_refused_even_under_force():
    from openad_gym.agents.policies import make_policy

    # the same observation entries, one action entry fewer (no orientation entry: horizontal only)
    env = gym.make(GRASP_ID, perception="oracle", num_points=128, control_mode="pd_ee_delta_pos_yaw_grasp",
                   grasp_approach="side")
    with pytest.raises(ValueError, match=r"acts with shape \(6,\), but this env takes actions of shape \(5,\)"):
        make_policy("default", env, GRASP_ID, force=True)  # no policy.json keyword check: the spaces still
    env.close()


def test_another_env_id_is_refused_and_evaluation_keywords_may_differ():
    env = gym.make(GRASP_ID, perception="oracle", num_points=128)
    with pytest.raises(ValueError, match="trained on OpenADTouch-v0, not OpenADGrasp-v0"):
        load_policy(shipped_policy_dir(TOUCH_ID), env)
    env.close()
    assert {"perception", "goal_set", "categories"} <= EVALUATION_KEYWORDS
    env = gym.make(TOUCH_ID, perception="oracle", goal_set="synonyms", categories=["Mug"])
    assert load_policy("default", env).name.startswith("shipped PPO")
    env.close()
    env = gym.make(GRASP_ID, perception="oracle", num_points=128)
    assert load_policy("default", env).name == f"shipped BC ({GRASP_ID})"  # behaviour-cloned: said so
    env.close()


def test_the_default_policy_needs_an_env_that_names_its_id():
    from openad_gym.envs.touch import OpenADTouchEnv

    env = OpenADTouchEnv(perception="oracle")  # made by its class: no spec, no id
    with pytest.raises(ValueError, match="needs an env made by gymnasium.make"):
        load_policy("default", env)
    env.close()
