"""OpenADTouch-v0: the task is solvable (scripted ground-truth toucher), success and reward follow
the labelling function, and touching the wrong part is no success."""

from __future__ import annotations

import gymnasium as gym
import pytest
import numpy as np
import torch

import openad_gym  # noqa: F401
from openad_gym.envs.rewards import SUCCESS_BONUS
from openad_gym.envs.scripted import ScriptedToucher, run_scripted_touch

torch.set_num_threads(1)


def make(**kw):
    return gym.make("OpenADTouch-v0", perception="oracle", num_points=256, **kw)


def test_scripted_toucher_succeeds_in_95_percent():
    env = make()
    results = run_scripted_touch(env, episodes=20, seed=0)
    env.close()
    rate = np.mean([r["success"] for r in results])
    failed = [(r["category"], r["goal"]) for r in results if not r["success"]]
    assert rate >= 0.95, f"scripted touch success {rate:.2f}; failed: {failed}"
    assert len({r["category"] for r in results}) >= 6  # many categories, not one easy one


def test_success_step_pays_the_bonus_and_terminates():
    env = make()
    env.reset(seed=0, options={"category": "Mug", "goal": "grasp"})
    policy = ScriptedToucher(env.unwrapped)
    policy.reset()
    rewards, info = [], {}
    for _ in range(100):
        obs, r, terminated, truncated, info = env.step(policy.act())
        rewards.append(r)
        if terminated or truncated:
            break
    assert terminated and info["is_success"]
    assert rewards[-1] > SUCCESS_BONUS - 0.5 and all(r < 0 for r in rewards[:-1])
    # the successful contact really is on the handle: its ground-truth grasp score >= 0.5
    c = info["contacts"]
    assert c["in_region"] >= 1 and c["max_score"] >= 0.5
    # dense reward is minus the distance before contact: it grows as the finger closes in
    assert rewards[-2] > rewards[0]
    env.close()


def test_touching_another_part_is_no_success():
    env = make(terminate_on_success=False)
    env.reset(seed=0, options={"category": "Mug", "goal": "contain"})
    base = env.unwrapped
    # press the closed fingertips onto the outer wall at mid height, from outside
    pos, mat = base.object_pose()
    lo, hi = base.episode.obj.bounds()
    side = pos + mat @ np.array([hi[0] + 0.03, 0.0, 0.5 * hi[2]])
    press = pos + mat @ np.array([hi[0] - 0.01, 0.0, 0.5 * hi[2]])
    from openad_gym.envs.scripted import tip_action

    touched = False
    for wp in (side + np.array([0, 0, 0.15]), side, press):
        for _ in range(40):
            tip = base.fingertips().mean(axis=0)
            obs, r, term, trunc, info = env.step(tip_action(base, tip, wp, gripper=1.0))
            touched |= info["contacts"]["count"] > 0
            assert not info["is_success"]
    assert touched  # the fingers did touch the mug, just not its inside
    env.close()


def test_sparse_reward_is_zero_until_success():
    env = make(reward_mode="sparse")
    env.reset(seed=1)
    rs = [env.step(env.action_space.sample())[1] for _ in range(5)]
    assert all(r == 0.0 for r in rs)
    env.close()


