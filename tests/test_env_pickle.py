"""Copies of the envs (pickle, copy.deepcopy), made through gymnasium.make: a copy taken mid-episode
steps on exactly as the original (same observations, rewards, flags and infos for the same
actions), through its next resets too, and stepping one never moves the other."""

from __future__ import annotations

import copy
import io
import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401  (registers the envs)

torch.set_num_threads(1)
ORACLE = dict(perception="oracle", num_points=256)


def _same(a, b, where: str) -> None:
    """Exact equality of two step/reset outputs (dicts, arrays, numbers, strings)."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def _copies(env: gym.Env) -> list[gym.Env]:
    return [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]


def _step_all(envs: list[gym.Env], actions: list[np.ndarray]) -> list:
    """Step every env with each action in turn (interleaved: a shared state would show)."""
    outs = []
    for a in actions:
        results = [e.step(a) for e in envs]
        for other in results[1:]:
            _same(results[0], other, f"step {len(outs)}")
        outs.append(results[0])
        if results[0][2] or results[0][3]:
            break
    return outs


class _NoModules(pickle.Pickler):
    """A pickler that fails on any torch module (the detector must not travel with the env)."""

    def persistent_id(self, obj):
        assert not isinstance(obj, torch.nn.Module), f"a {type(obj).__name__} was pickled with the env"
        return None


def _mid_episode(env_id: str, **kw) -> gym.Env:
    env = gym.make(env_id, **{**ORACLE, **kw})
    env.reset(seed=1)  # an episode before: the scene has swapped its object once already
    env.step(np.zeros(env.action_space.shape, np.float32))
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(3):
        env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
    return env


@pytest.mark.parametrize("kw", [dict(obs_mode="state"), dict(obs_mode="depth", depth_noise=True)])
def test_touch_copy_mid_episode_steps_on_as_the_original(kw):
    env = _mid_episode("OpenADTouch-v0", **kw)
    envs = [env, *_copies(env)]
    rng = np.random.default_rng(1)
    actions = [rng.uniform(-1, 1, 4).astype(np.float32) for _ in range(12)]
    assert len(_step_all(envs, actions)) == 12
    resets = [e.reset() for e in envs]  # no seed: the copied RNG draws the same next episode
    _same(resets[0], resets[1], "reset")
    _same(resets[0], resets[2], "reset")
    _step_all(envs, actions[:4])
    for e in envs:
        e.close()


def test_grasp_copy_runs_the_primitive_as_the_original():
    from openad_gym.agents.scripted_grasp import ScriptedGraspPolicy

    # the registered defaults but a top-down gripper; the planner brings the open pads to its grasp
    env = gym.make("OpenADGrasp-v0", **ORACLE, grasp_approach="top")
    assert env.unwrapped.cfg.control_mode == "pd_ee_delta_pos_yaw_grasp"
    obs, info = env.reset(seed=2)
    planner = ScriptedGraspPolicy()
    planner.reset(env, obs, info)
    for _ in range(150):
        action = np.asarray(planner.act(obs), np.float32)
        if action[-1] > 0:
            break
        obs, *_ = env.step(action)
    assert action[-1] > 0, "the planner never triggered a grasp"
    envs = [env, *_copies(env)]  # copied just before the trigger
    still = np.zeros_like(action)
    outs = _step_all(envs, [action, still, still])
    assert outs[0][4]["grasp_attempts"] == 1  # the primitive ran in the original and in both copies
    for e in envs:
        e.close()


def test_copy_before_the_first_reset_and_after_the_end():
    env = gym.make("OpenADTouch-v0", **ORACLE)
    envs = [env, *_copies(env)]
    resets = [e.reset(seed=5) for e in envs]
    _same(resets[0], resets[1], "reset")
    _same(resets[0], resets[2], "reset")
    env.unwrapped._ended = True  # as a terminating step leaves it
    for c in _copies(env):
        with pytest.raises(RuntimeError, match="the episode has ended"):
            c.step(np.zeros(4, np.float32))
    with pytest.raises(TypeError, match="use copy.deepcopy"):
        copy.copy(env.unwrapped)
    env.close()


def test_detector_env_copy_loads_the_detector_again(tmp_path):
    """The detector is loaded again from its checkpoint, not carried: the pickle stays small."""
    from openad_gym.affordance.checkpoint import save_checkpoint
    from openad_gym.affordance.model import ModelConfig, OpenADModel
    from openad_gym.vocabulary import TRAIN_LABELS

    torch.manual_seed(0)
    model = OpenADModel(ModelConfig(head="linear")).eval()  # closed set: no text encoder to load
    path = save_checkpoint(tmp_path / "linear.pt", {"model_config": model.cfg.to_dict(),
                                                    "state_dict": model.state_dict(), "labels": list(TRAIN_LABELS)})
    env = gym.make("OpenADTouch-v0", checkpoint=str(path), num_points=256)
    env.reset(seed=4)
    buf = io.BytesIO()
    _NoModules(buf).dump(env)
    twin = pickle.loads(buf.getvalue())
    assert twin.unwrapped.detector is not env.unwrapped.detector
    rng = np.random.default_rng(2)
    assert len(_step_all([env, twin], [rng.uniform(-1, 1, 4).astype(np.float32) for _ in range(6)])) == 6
    env.close()
    twin.close()
