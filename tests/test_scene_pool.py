"""Scene snapshots and the training-time scene pool (envs/scene_pool.py): a replayed scene is its
first episode again bit for bit, without drawing or perceiving; only unseeded, optionless resets
are pooled; a bad snapshot or pool setting is refused by name."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401
from openad_gym.envs import grasp as grasp_module
from openad_gym.envs.scene_pool import ScenePool, ScenePoolConfig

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


def test_a_replay_does_not_perceive_or_plan_again(monkeypatch):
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
    env.reset(options={"scene": snap})
    assert calls == {"perceive": 0, "plan": 0}
    env.reset(seed=4)
    assert calls["perceive"] >= 1 and calls["plan"] == 1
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


def test_the_pool_replays_each_scene_reuse_times_and_passes_seeded_resets_through():
    env = ScenePool(gym.make("OpenADTouch-v0", perception="oracle"), size=2, reuse=3)
    env.reset(seed=0)  # seeded: passed through, never pooled
    assert (env.fresh_resets, env.replayed_resets) == (0, 0)
    objs = []
    for _ in range(8):
        env.reset()
        objs.append(env.unwrapped.episode.obj)
    # slots fill fresh (A, B), then alternate A, B, A, B (each now served 3 times), then fresh again
    assert objs[2] is objs[0] and objs[3] is objs[1] and objs[4] is objs[0] and objs[5] is objs[1]
    assert objs[6] is not objs[0] and objs[7] is not objs[1]
    assert (env.fresh_resets, env.replayed_resets) == (4, 4)
    env.reset(options={"category": "Mug"})  # options: passed through
    assert env.unwrapped.episode.category == "Mug" and env.fresh_resets == 4
    env.close()


def test_pool_settings_are_checked_by_name():
    with pytest.raises(ValueError, match="size must be an int >= 1, got 0"):
        ScenePoolConfig(size=0)
    with pytest.raises(ValueError, match="reuse must be an int >= 1, got 2.5"):
        ScenePoolConfig(reuse=2.5)
    with pytest.raises(ValueError, match="needs an openad-gym env"):
        ScenePool(gym.make("CartPole-v1"))


def test_the_pool_is_read_from_the_zoo_file_and_put_on_training_envs_only(tmp_path):
    import yaml

    from openad_gym.agents.config import ENV_WRAPPER, SCENE_POOL, load_algo_config
    from openad_gym.agents.train import TrainSettings, build_vec_env, resolve_config

    section = {"policy": "MultiInputPolicy", "n_timesteps": 1000, "env_kwargs": {"perception": "oracle"},
               "env_wrapper": [ENV_WRAPPER, {SCENE_POOL: {"size": 3, "reuse": 2}}]}
    (tmp_path / "ppo.yaml").write_text(yaml.safe_dump({"OpenADTouch-v0": section}))
    assert load_algo_config("OpenADTouch-v0", "ppo", tmp_path).scene_pool == {"size": 3, "reuse": 2}
    cfg = resolve_config(TrainSettings("OpenADTouch-v0", hyperparams_dir=tmp_path))
    train = build_vec_env(cfg, 1, 0, training=True)
    evaluation = build_vec_env(cfg, 1, 0, training=False)
    assert train.get_attr("config")[0] == ScenePoolConfig(3, 2)  # the pool's config, through Monitor
    assert not evaluation.env_is_wrapped(ScenePool)[0] and train.env_is_wrapped(ScenePool)[0]
    off = resolve_config(TrainSettings("OpenADTouch-v0", hyperparams_dir=tmp_path, scene_pool="off"))
    assert off.scene_pool is None
    assert resolve_config(TrainSettings("OpenADTouch-v0", hyperparams_dir=tmp_path,
                                        scene_pool="5,1")).scene_pool == {"size": 5, "reuse": 1}
    train.close()
    evaluation.close()


@pytest.mark.parametrize("wrapper,message", [
    ([ "openad_gym.agents.wrappers.RecoverEnvErrors", {"openad_gym.envs.scene_pool.ScenePool": {"size": 0}}],
     "scene pool size must be an int >= 1, got 0"),
    ([ "openad_gym.agents.wrappers.RecoverEnvErrors", {"openad_gym.envs.scene_pool.ScenePool": {"sizes": 2}}],
     "unexpected keyword argument 'sizes'"),
    (["openad_gym.envs.scene_pool.ScenePool"], "optionally followed by"),
], ids=["size", "keyword", "order"])
def test_a_bad_pool_section_is_refused_by_name(tmp_path, wrapper, message):
    import yaml

    from openad_gym.agents.config import load_algo_config

    (tmp_path / "ppo.yaml").write_text(yaml.safe_dump({"OpenADTouch-v0": {"policy": "MultiInputPolicy",
                                                                            "env_wrapper": wrapper}}))
    with pytest.raises(ValueError, match=message):
        load_algo_config("OpenADTouch-v0", "ppo", tmp_path)


@pytest.mark.parametrize("text", ["8", "8,x", "0,4", "8,4,2"])
def test_a_bad_scene_pool_flag_is_refused_by_name(text):
    from openad_gym.agents.train import TrainSettings

    with pytest.raises(ValueError, match="scene"):
        TrainSettings("OpenADTouch-v0", scene_pool=text)


def test_a_pickled_pool_replays_its_scenes_in_the_copy():
    import pickle

    env = ScenePool(gym.make("OpenADTouch-v0", perception="oracle"), size=1, reuse=3)
    first, _ = env.reset()
    copy = pickle.loads(pickle.dumps(env))  # what a checkpoint's training state holds (agents/resume.py)
    again, _ = copy.reset()
    assert copy.replayed_resets == 1 and same_obs(first, again)
    env.close()
    copy.close()
