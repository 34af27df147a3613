"""The scripted baselines: frames, target choice, phase sequences, retries, the env they need."""

import gymnasium as gym
import numpy as np
import pytest

import openad_gym  # noqa: F401
from openad_gym.agents.scripted import gripper_to_world, pick_target, scripted_policy
from openad_gym.agents.scripted_grasp import ScriptedGraspPolicy
from openad_gym.agents.scripted_touch import ScriptedTouchPolicy
from conftest import ToyTouchEnv


def test_tool_frame_points_down_and_turns_with_yaw():
    r0 = gripper_to_world(np.array([1.0, 0.0]))
    np.testing.assert_allclose(r0 @ [0, 0, 1], [0, 0, -1])   # tool z = world -z
    np.testing.assert_allclose(r0 @ [1, 0, 0], [-1, 0, 0])   # tool x = world -x at yaw 0
    r90 = gripper_to_world(np.array([0.0, 1.0]))
    np.testing.assert_allclose(r90 @ [0, 1, 0], [-1, 0, 0], atol=1e-12)  # fingers turn with yaw
    assert np.allclose(r90.T @ r90, np.eye(3))


def test_target_is_a_good_region_point_nearest_the_centroid():
    obs = {"region_centroid": np.zeros(3),
           "region_points": np.array([[0.1, 0, 0], [0.02, 0, 0], [0.01, 0, 0]]),
           "region_scores": np.array([0.9, 0.8, 0.1])}
    np.testing.assert_allclose(pick_target(obs), [0.02, 0, 0])  # 0.01 scores too low


def test_the_factory_gives_each_task_its_policy_and_refuses_another_env_by_name():
    assert isinstance(scripted_policy("OpenADGrasp-v0"), ScriptedGraspPolicy)
    assert isinstance(scripted_policy("OpenADTouch-v0"), ScriptedTouchPolicy)
    with pytest.raises(ValueError, match="no scripted baseline for env 'CartPole-v1'"):
        scripted_policy("CartPole-v1")
    class Bare(gym.Env):
        observation_space = gym.spaces.Box(-1, 1, (3,))
        action_space = gym.spaces.Box(-1, 1, (4,))

    with pytest.raises(TypeError, match="Bare lacks perceived_scene, tool_frame, cfg.max_delta"):
        ScriptedTouchPolicy().reset(Bare(), np.zeros(3), {})


def test_on_a_view_too_sparse_to_plan_on_the_touch_policy_steers_by_the_region_summary():
    env = ToyTouchEnv(perception="oracle")  # its perceived_scene() holds no points
    obs, info = env.reset(seed=0)
    pol = ScriptedTouchPolicy()
    pol.reset(env, obs, info)
    assert pol.target is None
    for _ in range(60):
        obs, r, term, trunc, info = env.step(pol.act(obs))
        if term:
            break
    assert info["is_success"]  # the toy is done once the tip passes within 1.5 cm of its target


def test_grasp_phases_run_in_order_with_the_gripper_in_the_action():
    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=512, control_mode="pd_ee_delta_pos",
                   grasp_approach="top", command_obs=False, grasp_proposal=False, proposal_near=False)
    pol = ScriptedGraspPolicy()
    obs, info = env.reset(seed=0)
    pol.reset(env, obs, info)
    assert pol.target_yaw is None and not pol.side  # no yaw rate in the action: the tool keeps its yaw
    phases = []
    for _ in range(120):
        action = pol.act(obs)
        phases.append(pol.phase.name)
        assert action.shape == (4,) and np.all(np.abs(action) <= 1)
        obs, r, term, trunc, info = env.step(action)
        if term or trunc:
            break
    order = list(dict.fromkeys(phases))
    assert order[:4] == ["approach", "descend", "close", "lift"]
    assert obs["gripper"][0] < 0.5  # closed on the part (+1 closes)
    env.close()


def test_the_touch_policy_plans_on_the_perceived_view_and_presses_in():
    env = gym.make("OpenADTouch-v0", perception="oracle", num_points=512)
    pol = ScriptedTouchPolicy()
    obs, info = env.reset(seed=0)
    pol.reset(env, obs, info)
    scene = env.unwrapped.perceived_scene()
    assert scene.plannable
    assert np.min(np.linalg.norm(scene.points - pol.target, axis=1)) < 1e-9  # a perceived point
    for _ in range(100):
        obs, r, term, trunc, info = env.step(pol.act(obs))
        if term or trunc:
            break
    assert pol.phase.name == "press" and info["is_success"]
    env.close()


def test_auto_approach_grasps_a_body_from_the_side_and_a_cap_from_above():
    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=512, control_mode="pd_ee_delta_pos_yaw",
                   grasp_approach="auto")
    pol = ScriptedGraspPolicy()
    chosen = {}
    for goal in ("wrap_grasp", "openable"):
        obs, info = env.reset(seed=1, options={"category": "Bottle", "goal": goal, "object_pose": (0.6, 0.0, 0.0)})
        pol.reset(env, obs, info)
        action = pol.act(obs)
        assert action.shape == (6,) and action[4] in (-1.0, 1.0)
        chosen[goal] = pol.side
    assert chosen == {"wrap_grasp": True, "openable": False}


def test_under_the_grasp_primitive_each_grasp_is_one_trigger_and_a_failure_is_retried_elsewhere():
    from openad_gym.agents.evaluate import env_categories, env_task_affordances, load_goals, plan_episodes
    from openad_gym.envs.sampler import plan_options

    env = gym.make("OpenADGrasp-v0", perception="oracle", control_mode="pd_ee_delta_pos_yaw_grasp",
                   grasp_approach="top")
    plan = plan_episodes(load_goals("train"), env_categories(env), 11, 1000, env_task_affordances(env))[10]
    obs, info = env.reset(seed=plan.seed, options=plan_options(plan))  # the first grasp fails
    pol = ScriptedGraspPolicy()
    pol.reset(env, obs, info)
    triggers, centres = 0, []
    for _ in range(200):
        action = pol.act(obs)
        if action[-1] > 0 and env.unwrapped._trigger_open():  # a trigger the gate honours (envs/grasp_gate.py)
            triggers += 1
            centres.append(pol.target.copy())
        obs, r, term, trunc, info = env.step(action)
        assert triggers == info["grasp_attempts"]  # each honoured trigger is one attempt
        if term or trunc:
            break
    assert info["is_success"] and triggers >= 2
    assert np.linalg.norm(centres[-1][:2] - centres[0][:2]) >= 0.02  # the retry went elsewhere
    env.close()


def test_after_a_failed_horizontal_grasp_the_tool_backs_out_without_knocking_the_body():
    env = gym.make("OpenADGrasp-v0", perception="oracle", grasp_approach="auto",
                   goal_set=[("wrap_grasp", "wrap_grasp")])
    obs, info = env.reset(seed=3059, options={"category": "Vase"})  # its first neck grasp slips
    base = env.unwrapped
    rest = base.scene.data.xpos[base.scene.object_body_id].copy()
    pol = ScriptedGraspPolicy()
    pol.reset(env, obs, info)
    assert pol.side
    failed_at, moved, axes = None, [], []
    for t in range(200):
        obs, r, term, trunc, info = env.step(pol.act(obs))
        if failed_at is None and info["grasp_attempts"] == 1:
            failed_at = t
        if failed_at is not None:
            if (t > failed_at and pol.back_out is None) or term or trunc:  # out: the next approach begins
                break
            moved.append(np.linalg.norm(base.scene.data.xpos[base.scene.object_body_id] - rest))
            axes.append(base.scene.data.site_xmat[base.scene.tcp_site_id].reshape(3, 3)[2, 2])
    assert failed_at is not None and not info["is_success"]
    assert len(moved) >= 2 and max(moved) < 0.01  # the vase still stands where it stood
    assert max(abs(a) for a in axes) < 0.1  # the tool stays horizontal while it backs out
    env.close()
