"""OpenADGrasp-v0: a scripted grasp of a bottle's body succeeds (both pads in the region, lifted
5 cm, held 0.5 s); a grasp at the wrong region does not; the hold timer is exact."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401
from openad_gym.envs.scripted import tip_action
from openad_gym.envs.success import GraspTracker

torch.set_num_threads(1)


def scripted_grasp(env, grasp_z: float, steps: int = 200):
    """Open, go over the object's centre, down to tool height ``grasp_z`` (object frame), close, lift.

    The fingers are 6.5 cm long, so a top-down grasp holds at most the top ~5 cm of an object.
    """
    base = env.unwrapped
    pos, mat = base.object_pose()
    lo, hi = base.episode.obj.bounds()
    centre = pos + mat @ ((np.asarray(lo) + np.asarray(hi)) / 2.0)
    top = pos[2] + hi[2]
    grasp = np.array([centre[0], centre[1], pos[2] + max(grasp_z, hi[2] - 0.045)])
    plan = [(np.array([*centre[:2], top + 0.12]), -1.0, 0.006), (grasp, -1.0, 0.006), (grasp, 1.0, None),
            (grasp + np.array([0, 0, 0.12]), 1.0, None)]
    infos, phase, closing = [], 0, 0
    for _ in range(steps):
        target, grip, tol = plan[phase]
        obs, r, term, trunc, info = env.step(tip_action(base, base.scene.tcp_pos, target, grip))
        infos.append(info)
        if term or trunc:
            break
        if phase == 2:
            closing += 1
            if closing >= 8:
                phase = 3
        elif phase < 2 and np.linalg.norm(base.scene.tcp_pos - target) < tol:
            phase += 1
    return infos


def neck_height(env) -> float:
    """Object-frame height of the bottle's grasp region (its neck), from the ground truth."""
    from openad_gym.envs.ground_truth import GroundTruthRegion

    region = GroundTruthRegion.build(env.unwrapped.episode.obj, "grasp", np.random.default_rng(0))
    return float(np.median(region.points[:, 2]))


def test_grasping_the_neck_and_lifting_succeeds():
    # the gripper closed by the action (not the default grasp primitive): the success check itself
    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=256, control_mode="pd_ee_delta_pos",
                   grasp_approach="top")
    env.reset(seed=3, options={"category": "Bottle", "goal": "grab", "object_pose": (0.6, 0.0, 0.0)})
    infos = scripted_grasp(env, neck_height(env))
    last = infos[-1]
    assert last["is_success"], {k: last[k] for k in ("grasped", "height_gain", "held_for", "contacts")}
    assert last["height_gain"] >= 0.05 and last["held_for"] >= 0.5 - 1e-9
    assert sorted(last["contacts"]["pads"]) == [0, 1]
    env.close()


def test_grasping_outside_the_goal_region_is_no_success():
    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=256, terminate_on_success=False,
                   control_mode="pd_ee_delta_pos", grasp_approach="top")
    # the goal is the body (wrap_grasp, not a Grasp goal: lifted here only to test the success
    # check), the fingers take the neck
    env.unwrapped.task_affordances = None
    env.reset(seed=3, options={"category": "Bottle", "goal": "wrap_grasp", "object_pose": (0.6, 0.0, 0.0)})
    infos = scripted_grasp(env, neck_height(env))
    assert max(i["height_gain"] for i in infos) >= 0.05  # it was lifted ...
    assert not any(i["is_success"] for i in infos)  # ... but not at the cap
    env.close()


def test_hold_timer_needs_uninterrupted_lifted_grasp():
    t = GraspTracker(dt=0.05)
    assert not any(t.update(True, 0.06) for _ in range(9))  # 0.45 s
    assert t.update(True, 0.06)  # 0.5 s
    t.reset()
    for _ in range(9):
        t.update(True, 0.06)
    assert not t.update(True, 0.04)  # dropped below 5 cm: the timer restarts
    assert t.held_for == 0.0
    assert not t.update(False, 0.2)


def test_grasp_goals_are_the_graspable_affordances():
    from openad_gym.envs.grasp import GRASP_AFFORDANCES

    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=256, goal_set="all", grasp_approach="top")
    assert {g.affordance for g in env.unwrapped.goals} == set(GRASP_AFFORDANCES)
    for s in range(6):
        env.reset(seed=s)
        assert env.unwrapped.episode.goal.affordance in GRASP_AFFORDANCES
    with pytest.raises(ValueError, match="'press' .* not a OpenADGraspEnv goal"):
        env.reset(seed=0, options={"category": "Keyboard", "affordance": "press", "goal": "press"})
    with pytest.raises(ValueError, match="'wrap' .* not a OpenADGraspEnv goal"):
        env.reset(seed=0, options={"category": "Bottle", "goal": "wrap"})
    env.close()
    default = gym.make("OpenADGrasp-v0", perception="oracle", num_points=256, goal_set="all")
    assert {g.affordance for g in default.unwrapped.goals} == set(GRASP_AFFORDANCES) | {"wrap_grasp"}  # bodies too
    default.close()


def primitive_grasp(env, grasp_z: float, max_moves: int = 120):
    """Under the grasp primitive: go over the centre with the open gripper, down, then trigger."""
    base = env.unwrapped
    pos, mat = base.object_pose()
    lo, hi = base.episode.obj.bounds()
    centre = pos + mat @ ((np.asarray(lo) + np.asarray(hi)) / 2.0)
    grasp = np.array([centre[0], centre[1], pos[2] + max(grasp_z, hi[2] - 0.045)])
    rewards = []
    for target in (np.array([*centre[:2], pos[2] + hi[2] + 0.12]), grasp):
        for _ in range(max_moves):
            a = tip_action(base, base.scene.tcp_pos, target, 0.0)
            _, r, *_ = env.step(np.array([*a[:3], 0.0, -1.0], dtype=np.float32))
            rewards.append(r)
            if np.linalg.norm(base.scene.tcp_pos - target) < 0.006:
                break
    obs, r, term, trunc, info = env.step(np.array([0, 0, 0, 0, 1.0], dtype=np.float32))
    return rewards, r, term, trunc, info


def test_grasp_primitive_closes_lifts_and_holds_in_one_step():
    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=256, control_mode="pd_ee_delta_pos_yaw_grasp",
                   grasp_approach="top")
    assert env.action_space.shape == (5,)
    env.reset(seed=3, options={"category": "Bottle", "goal": "grab", "object_pose": (0.6, 0.0, 0.0)})
    rewards, r, term, trunc, info = primitive_grasp(env, neck_height(env))
    assert all(x <= 0 for x in rewards)  # moving pays minus the distance, never a bonus
    assert info["is_success"] and term and not trunc, {k: info[k] for k in ("grasped", "height_gain", "held_for")}
    assert r > 9.0 and info["grasp_attempts"] == 1 and info["height_gain"] >= 0.05
    env.close()


def test_grasp_primitive_is_for_grasp_only():
    with pytest.raises(ValueError, match="for OpenADGrasp-v0 only"):
        gym.make("OpenADTouch-v0", perception="oracle", control_mode="pd_ee_delta_pos_yaw_grasp")


def test_ik_reaches_a_horizontal_tool_pose():
    from openad_gym.control.ik import side_quat
    from openad_gym.transforms import closing_axis, tool_yaw

    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=256, control_mode="pd_ee_delta_pos_yaw",
                   grasp_approach="top")
    env.reset(seed=0, options={"category": "Bottle", "goal": "grab", "object_pose": (0.6, 0.0, 0.0)})
    ctrl = env.unwrapped.controller
    target = np.array([0.6, 0.08, 0.06])  # a body's height, beside the robot's line
    result = ctrl.solve(target, quat=side_quat(np.pi / 4), max_iterations=300)
    assert result.converged and result.position_error < 2e-3
    pos, _ = ctrl.tcp_pose(result.q)
    np.testing.assert_allclose(pos, target, atol=2e-3)
    ctrl.configuration.update(result.q)
    rot = ctrl.configuration.get_transform_frame_to_world("tcp", "site").rotation().as_matrix()
    np.testing.assert_allclose(rot[:, 2], [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0], atol=0.03)  # approach
    np.testing.assert_allclose(rot[:, 1], closing_axis(np.pi / 4), atol=0.03)  # fingers close horizontally
    assert abs(tool_yaw(rot) - np.pi / 4) < 0.03


def test_side_grasp_of_a_bottle_body_lifts_it():
    from openad_gym.agents.scripted_grasp import ScriptedGraspPolicy

    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=512, control_mode="pd_ee_delta_pos_yaw",
                   grasp_approach="side")
    obs, info = env.reset(seed=1, options={"category": "Bottle", "goal": "wrap_grasp", "object_pose": (0.6, 0.05, 0.0)})
    base = env.unwrapped
    rot = base.scene.data.site_xmat[base.scene.tcp_site_id].reshape(3, 3)
    assert abs(rot[2, 2]) < 0.05  # the tool starts horizontal
    pol = ScriptedGraspPolicy()
    pol.reset(env, obs, info)
    assert pol.side
    gains, success = [], False
    for _ in range(150):
        obs, r, term, trunc, info = env.step(pol.act(obs))
        gains.append(info["height_gain"])
        if term or trunc:
            success = info["is_success"]
            break
    assert success and max(gains) >= 0.05
    assert info["contacts"]["pads"] == [0, 1] and info["contacts"]["in_region"] > 0  # held by the body


def test_auto_approach_turns_the_tool_over_with_its_action_entry():
    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=256, control_mode="pd_ee_delta_pos_yaw",
                   grasp_approach="auto")
    assert env.action_space.shape == (6,)  # dx, dy, dz, yaw rate, orientation (> 0 horizontal), gripper
    env.reset(seed=0, options={"category": "Bottle", "goal": "grab", "object_pose": (0.6, 0.0, 0.0)})
    base = env.unwrapped
    tool_z = lambda: base.scene.data.site_xmat[base.scene.tcp_site_id].reshape(3, 3)[:, 2].copy()  # noqa: E731
    assert tool_z()[2] < -0.99  # top-down at first
    up_front = np.array([0.62, -0.28, 0.15]) - base.scene.tcp_pos
    for _ in range(25):  # top-down, out front (where the iiwa can hold the tool horizontal)
        env.step(np.array([*np.clip(up_front / 0.02, -1, 1), 0.0, -1.0, -1.0], dtype=np.float32))
        up_front = np.array([0.62, -0.28, 0.15]) - base.scene.tcp_pos
    for _ in range(25):
        env.step(np.array([0, 0, 0, 0, 1.0, -1.0], dtype=np.float32))
    assert abs(tool_z()[2]) < 0.05  # horizontal
    for _ in range(25):
        env.step(np.array([0, 0, 0, 0, -1.0, -1.0], dtype=np.float32))
    assert tool_z()[2] < -0.99  # and back down


def test_body_goals_are_drawn_only_on_bodies_a_horizontal_grasp_can_span():
    from openad_gym.control.grasp_planner import body_fits

    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=256, grasp_approach="auto",
                   goal_set=[("wrap_grasp", "wrap_grasp"), ("grasp", "grasp")])
    base = env.unwrapped
    for s in range(3):
        env.reset(seed=s, options={"category": "Mug", "goal": "wrap_grasp"})
        points, _ = base.episode.truth.world(*base.scene.object_frame())
        assert body_fits(points, base.scene_cfg.table_top_z)
    mug = dict(height=0.1, wall=0.004, handle_clearance=0.025, handle_radius=0.006, handle_span=0.5, segments=16)
    # a mug 10 cm across is refused for its body, not for its handle (grasp); a 7 cm one is taken
    env.reset(seed=0, options={"category": "Mug", "goal": "wrap_grasp", "object_params": {**mug, "radius": 0.048}})
    assert not base._task_drawable(base.episode)
    env.reset(seed=0, options={"category": "Mug", "goal": "grasp", "object_params": {**mug, "radius": 0.048}})
    assert base._task_drawable(base.episode)
    env.reset(seed=0, options={"category": "Mug", "goal": "wrap_grasp", "object_params": {**mug, "radius": 0.033}})
    assert base._task_drawable(base.episode)
    env.close()
