"""The grasp proposal in the Grasp observation: frames, a plan on a synthetic cloud, and the env:
following the proposal grasps and lifts; a failed grasp moves the next proposal away."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401
from openad_gym.envs.grasp_proposal import GraspProposal, half_turn, propose_grasp, yaw_of
from openad_gym.envs.scripted import tip_action
from openad_gym.transforms import closing_axis, rot_z

torch.set_num_threads(1)


def test_half_turn_wraps_to_a_half_open_half_turn():
    assert half_turn(0.3) == pytest.approx(0.3)
    assert half_turn(np.pi / 2 + 0.1) == pytest.approx(-np.pi / 2 + 0.1)
    assert half_turn(-np.pi / 2) == pytest.approx(-np.pi / 2)
    assert half_turn(np.pi) == pytest.approx(0.0, abs=1e-12)
    assert yaw_of(rot_z(0.7)) == pytest.approx(0.7)


def test_entries_are_in_the_gripper_frame_and_follow_the_object():
    p = GraspProposal(centre=np.array([0.1, 0.0, 0.05]), yaw=0.2, width=0.0425, score=0.8, feasible=True)
    obj_pos, obj_mat = np.array([0.6, 0.0, 0.0]), rot_z(np.pi / 2)  # the object turned a quarter turn
    tcp_pos = np.array([0.5, 0.0, 0.3])
    tcp_mat = rot_z(0.4) @ np.diag([1.0, -1.0, -1.0])  # a top-down tool (z down) at yaw 0.4
    e = p.entries(tcp_pos, tcp_mat, 0.4, obj_pos, obj_mat)
    world = obj_pos + obj_mat @ p.centre  # (0.6, 0.1, 0.05)
    np.testing.assert_allclose(tcp_mat @ e["grasp_offset"], world - tcp_pos, atol=1e-6)
    # grasp yaw in the world: pi/2 + 0.2; still to turn from 0.4: pi/2 - 0.2 -> wrapped to -0.2 + ... in half turns
    assert e["grasp_plan"][0] == pytest.approx(half_turn(np.pi / 2 + 0.2 - 0.4) / (np.pi / 2), abs=1e-6)
    np.testing.assert_allclose(e["grasp_plan"][1:], [0.5, 0.8, 1.0], atol=1e-6)
    assert all(v.dtype == np.float32 for v in e.values())


def bar_cloud(n: int = 3000, seed: int = 0) -> np.ndarray:
    """A 3 cm x 12 cm x 4 cm bar standing on z = 0 (long along x), surface points."""
    rng = np.random.default_rng(seed)
    half, centre = np.array([0.06, 0.015, 0.02]), np.array([0.0, 0.0, 0.02])
    pts = rng.uniform(-half, half, (n, 3))
    axis = rng.integers(3, size=n)
    pts[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -1.0, 1.0) * half[axis]
    return pts + centre


def test_proposal_closes_across_the_bar_and_moves_with_its_pose():
    pts = bar_cloud()
    scores = (pts[:, 2] > 0.025).astype(float)  # the top 1.5 cm are the region
    for yaw in (0.0, 0.6):
        obj_pos, obj_mat = np.array([0.6, 0.05, 0.0]), rot_z(yaw)
        kw = dict(camera_pos=np.array([1.15, 0.0, 0.5]), table_z=0.0, tcp_yaw=0.0)
        # the heights below the top only: the tool centre 6 mm above a part's top (GRASP_DEPTHS)
        # makes the narrowest-part ranking take the bar's end, where the slice under the pads'
        # lower 11.5 mm reads narrowest (closing across its corner)
        p = propose_grasp(pts, scores, obj_pos, obj_mat, np.array([0.0, 0.0, 0.02]), depths=(0.006, 0.012, 0.024), **kw)
        assert p.feasible and p.score > 0.5 and 0.028 < p.width < 0.04
        assert abs(p.centre[1]) < 0.005 and 0.02 < p.centre[2] < 0.05  # over the bar, in its frame
        across = closing_axis(p.yaw)  # object frame: the fingers close across the 3 cm side (y)
        assert abs(across[1]) >= np.cos(np.pi / 16) - 1e-9, (yaw, p.yaw)  # within half a yaw step (8 over pi)
        end = propose_grasp(pts, scores, obj_pos, obj_mat, np.array([0.0, 0.0, 0.02]), **kw)
        assert end.feasible and abs(abs(end.centre[0]) - 0.06) < 0.005 and end.centre[2] > 0.04


def follow(env, steps: int = 120, hover: float | None = None, seed: int = 1004):
    """Go where the proposal says (8 cm above it until over it), turn to its yaw, then trigger."""
    base = env.unwrapped
    obs, info = env.reset(seed=seed)
    for _ in range(steps):
        off = base.scene.tcp_mat @ obs["grasp_offset"]
        turn = float(obs["grasp_plan"][0]) * np.pi / 2
        over = np.linalg.norm(off[:2]) < 0.008 and abs(turn) < 0.05
        d = off.copy() if over else np.array([off[0], off[1], max(off[2] + 0.08, 0.0)])
        if hover is not None:
            d[2] = off[2] + hover
        a = np.zeros(5)
        a[:3] = np.clip(d / 0.02, -1, 1)
        a[3] = np.clip(turn / 0.15, -1, 1)
        a[4] = 1.0 if over and abs(d[2]) < 0.005 else -1.0
        obs, r, term, trunc, info = env.step(a.astype(np.float32))
        if term or trunc or info["grasp_attempts"]:
            break
    return obs, info


def test_following_the_proposal_grasps_and_lifts():
    env = gym.make("OpenADGrasp-v0", perception="oracle", grasp_proposal=True, grasp_approach="top")
    assert {"grasp_offset", "grasp_plan"} <= set(env.observation_space.spaces)
    obs, info = follow(env, seed=1006)  # a knife's handle
    assert obs in env.observation_space
    assert info["is_success"] and info["grasp_attempts"] == 1 and info["height_gain"] >= 0.05
    env.close()


def test_a_failed_grasp_moves_the_next_proposal_away():
    env = gym.make("OpenADGrasp-v0", perception="oracle", grasp_proposal=True, grasp_approach="top")
    base = env.unwrapped
    obs, info = follow(env, hover=0.06)  # over the proposal, but 6 cm too high: the gate ignores the trigger
    assert not info["is_success"] and info["grasp_attempts"] == 0 and not base.tried
    # down to 1.9 cm above the part's perceived top under the pads: the gate's margin takes it, the pads
    # (1.75 cm half height) close over it and fail
    scene = base.scene
    pos, mat = base.object_pose()
    local = (pos + base.view.points @ mat.T - scene.tcp_pos) @ scene.tcp_mat
    under = (np.abs(local[:, 0]) < 0.016) & (np.abs(local[:, 1]) < 0.04)
    target = scene.tcp_pos + np.array([0.0, 0.0, 0.019 - local[under, 2].min()])
    for _ in range(60):
        a = tip_action(base, scene.tcp_pos, target, 0.0)
        obs, r, term, trunc, info = env.step(np.array([*a[:3], 0.0, -1.0], dtype=np.float32))
        if np.linalg.norm(scene.tcp_pos - target) < 0.002:
            break
    obs, r, term, trunc, info = env.step(np.array([0, 0, 0, 0, 1.0], dtype=np.float32))
    assert not info["is_success"] and info["grasp_attempts"] == 1
    tried = base.tried.centres[0]
    pos, mat = base.object_pose()
    after = pos + mat @ base.proposal.centre
    assert np.linalg.norm(after[:2] - tried[:2]) >= 0.02
    env.close()


def test_grasp_proposal_is_for_grasp_only():
    with pytest.raises(ValueError, match="grasp_proposal=True is for OpenADGrasp-v0 only"):
        gym.make("OpenADTouch-v0", perception="oracle", grasp_proposal=True)


def test_near_entry_is_the_gap_to_the_command_and_the_yaw_on_a_centimetre_scale():
    from openad_gym.envs.grasp_proposal import NEAR_SCALE, NEAR_YAW, near_entry

    proposal, command = np.array([0.6, 0.1, 0.3]), np.array([0.595, 0.4, 0.3])
    near = near_entry(proposal, command, turn=NEAR_YAW)["grasp_near"]  # the turn in rad
    np.testing.assert_allclose(near, [np.tanh(0.5), -1.0, 0.0, np.tanh(1.0)], atol=1e-6)
    assert NEAR_SCALE == 0.01 and near.dtype == np.float32
    # 5 mm and 3 cm off are 0.46 apart here, against 0.025 m in the raw offset
    far = near_entry(proposal, command - np.array([0.025, 0.0, 0.0]), 0.0)["grasp_near"]
    assert far[0] - near[0] > 0.5


def test_proposal_near_follows_the_proposal_in_the_env():
    env = gym.make("OpenADGrasp-v0", perception="oracle", proposal_near=True, grasp_approach="top")
    base = env.unwrapped
    assert "grasp_near" in env.observation_space.spaces
    obs, _ = env.reset(seed=0)
    assert np.abs(obs["grasp_near"][:3]).max() > 0.99  # from home, centimetres away: saturated
    for _ in range(25):  # steer the commanded target at the proposal along grasp_near's (world) axes
        pos, mat = base.object_pose()
        gap = base.proposal.world_centre(pos, mat) - base.control.target
        np.testing.assert_allclose(obs["grasp_near"][:3], np.tanh(gap / 0.01), atol=1e-5)
        assert obs in env.observation_space
        move = np.arctanh(np.clip(obs["grasp_near"][:3], -0.999, 0.999)) * 0.01 / base.cfg.max_delta
        obs, *_ = env.step(np.array([*np.clip(move, -1, 1), 0.0, -1.0], dtype=np.float32))
    assert np.abs(obs["grasp_near"][:3]).max() < 0.5  # the command within about 5 mm of the proposal
    assert np.linalg.norm(obs["grasp_offset"]) < 0.012  # and the tool close behind it
    env.close()


def test_proposal_near_needs_the_proposal_and_the_grasp_env():
    with pytest.raises(ValueError, match="proposal_near=True.*needs grasp_proposal=True"):
        gym.make("OpenADGrasp-v0", perception="oracle", grasp_proposal=False, proposal_near=True)
    with pytest.raises(ValueError, match="proposal_near=True is for OpenADGrasp-v0 only"):
        gym.make("OpenADTouch-v0", perception="oracle", proposal_near=True)
    with pytest.raises(ValueError, match="proposal_near must be True or False, got 'yes'"):
        gym.make("OpenADGrasp-v0", perception="oracle", proposal_near="yes")


def test_under_auto_a_body_gets_a_horizontal_proposal_and_a_cap_a_top_down_one():
    env = gym.make("OpenADGrasp-v0", perception="oracle", grasp_approach="auto")
    assert env.observation_space["grasp_side"].shape == (1,)
    sides = {}
    for goal in ("wrap_grasp", "openable"):
        obs, _ = env.reset(seed=1, options={"category": "Bottle", "goal": goal, "object_pose": (0.6, 0.0, 0.0)})
        p = env.unwrapped.proposal
        assert env.observation_space.contains(obs) and p.feasible
        sides[goal] = (p.side, float(obs["grasp_side"][0]))
        base = env.unwrapped
        pos, mat = base.scene.object_frame()
        turn = p.turn(base.scene.tcp_yaw(), mat)  # within a whole turn when horizontal, half a turn if not
        assert abs(obs["grasp_plan"][0] * (np.pi if p.side else np.pi / 2) - turn) < 1e-5
    assert sides == {"wrap_grasp": (True, 1.0), "openable": (False, 0.0)}
    top = gym.make("OpenADGrasp-v0", perception="oracle", grasp_approach="top")
    assert "grasp_side" not in top.observation_space.spaces  # top-down alone: nothing to tell
    top.close()
    env.close()


def test_an_unknown_approach_is_refused_by_name():
    from openad_gym.control.view_planner import ScoredView, TriedGrasps, plan_on_view

    pts = np.random.default_rng(0).normal(size=(64, 3)) * 0.02
    view = ScoredView(pts, np.ones(64), np.zeros(3), np.ones(3), 0.0, np.zeros(2))
    with pytest.raises(ValueError, match="unknown approach 'diagonal'"):
        plan_on_view(view, 0.0, TriedGrasps(), approach="diagonal")
