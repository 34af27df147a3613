"""Scene snapshots (``reset(options={"scene": snapshot})``): a replayed scene is its first episode
again bit for bit, without drawing or perceiving; a bad snapshot is refused by name."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401
from openad_gym.envs import grasp as grasp_module

torch.set_num_threads(1)


def rollout(env, actions):
    out = []
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        out.append((obs, reward))
        if terminated or truncated:
            break
    return out


def same_obs(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("env_id", ["OpenADTouch-v0", "OpenADGrasp-v0"])
def test_a_replayed_scene_is_its_first_episode_again_bit_for_bit(env_id):
    env = gym.make(env_id, perception="oracle")
    first, _ = env.reset(seed=11)
    snap = env.unwrapped.scene_snapshot
    rng = np.random.default_rng(0)
    actions = [rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) for _ in range(25)]
    original = rollout(env, actions)
    env.reset(seed=12)  # another object in between: the replay rebuilds the scene
    assert env.unwrapped.episode.obj is not snap.episode.obj
    again, _ = env.reset(options={"scene": snap})
    assert same_obs(first, again)
    replay = rollout(env, actions)
    assert len(replay) == len(original)
    assert all(same_obs(a[0], b[0]) and a[1] == b[1] for a, b in zip(original, replay))
    env.reset(options={"scene": snap})  # the same object already in the scene: no rebuild, the same start
    assert same_obs(first, env.unwrapped._last_obs)
    env.close()


def test_a_replay_does_not_perceive_again_and_plans_the_same_proposal(monkeypatch):
    env = gym.make("OpenADGrasp-v0", perception="oracle")
    env.reset(seed=3)
    snap = env.unwrapped.scene_snapshot
    calls = {"perceive": 0, "plan": 0}
    perceiver = env.unwrapped.perceiver
    prepare, propose = perceiver.prepare, grasp_module.propose_grasp

    def counted_prepare(*a, **k):
        calls["perceive"] += 1
        return prepare(*a, **k)

    def counted_propose(*a, **k):
        calls["plan"] += 1
        return propose(*a, **k)

    monkeypatch.setattr(perceiver, "prepare", counted_prepare)
    monkeypatch.setattr(grasp_module, "propose_grasp", counted_propose)
    first = env.unwrapped.proposal
    env.reset(options={"scene": snap})
    assert calls == {"perceive": 0, "plan": 1}  # planned once, on the view as it was
    again = env.unwrapped.proposal
    np.testing.assert_array_equal(again.centre, first.centre)
    assert (again.yaw, again.width, again.side) == (first.yaw, first.width, first.side)
    env.reset(seed=4)
    assert calls["perceive"] >= 1 and calls["plan"] == 2
    env.close()


def test_a_bad_snapshot_or_a_replay_with_a_seed_is_refused_by_name():
    env = gym.make("OpenADTouch-v0", perception="oracle")
    other = gym.make("OpenADTouch-v0", perception="oracle")
    env.reset(seed=1)
    other.reset(seed=1)
    snap = env.unwrapped.scene_snapshot
    with pytest.raises(ValueError, match="SceneSnapshot.*got dict"):
        env.reset(options={"scene": {}})
    with pytest.raises(ValueError, match="without a seed.*seed 5"):
        env.reset(seed=5, options={"scene": snap})
    with pytest.raises(ValueError, match=r"other options.*\['category'\]"):
        env.reset(options={"scene": snap, "category": "Mug"})
    with pytest.raises(ValueError, match="taken by another env"):
        other.reset(options={"scene": snap})
    env.close()
    other.close()
