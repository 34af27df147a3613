"""The privileged teacher: Touch's ground-truth toucher in the evaluator's protocol."""

import gymnasium as gym
import pytest

import openad_gym  # noqa: F401
from openad_gym.agents.evaluate import env_categories, env_task_affordances, load_goals, plan_episodes, run_episode
from openad_gym.agents.policies import make_policy
from openad_gym.agents.privileged import GroundTruthTouchPolicy


def test_the_ground_truth_toucher_touches_the_true_region_from_the_evaluator():
    env = gym.make("OpenADTouch-v0", perception="oracle")
    policy = make_policy("ground-truth", env, "OpenADTouch-v0")
    assert isinstance(policy, GroundTruthTouchPolicy)
    plans = plan_episodes(load_goals("train"), env_categories(env), 2, 0, env_task_affordances(env))
    records = [run_episode(env, policy, plan, "oracle") for plan in plans]
    assert all(r.success for r in records) and all(r.policy == "ground-truth-touch" for r in records)
    env.close()


def test_it_is_refused_on_grasp_and_needs_a_reset():
    with pytest.raises(ValueError, match="'OpenADGrasp-v0' is not a Touch env"):
        GroundTruthTouchPolicy("OpenADGrasp-v0")
    with pytest.raises(RuntimeError, match="before reset"):
        GroundTruthTouchPolicy("OpenADTouch-v0").act(None)
