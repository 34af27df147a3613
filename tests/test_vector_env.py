"""Vector envs: the batched vector entry point (envs/vector.py), Gymnasium's sync and async modes
(the fork start method included), and the ``num_envs`` check."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest
import torch

import openad_gym  # noqa: F401  (registers the envs)
from openad_gym.envs.vector import OpenADVectorEnv, make_vec

SCRIPT = textwrap.dedent("""
    import gymnasium, numpy as np, openad_gym, torch
    assert torch.get_num_threads() == 2, torch.get_num_threads()
    env = gymnasium.make_vec("OpenADTouch-v0", num_envs=2, vectorization_mode="async", num_points=256)
    obs, info = env.reset(seed=0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert obs["region_points"].shape[0] == 2 and np.all(np.isfinite(reward))
    env.close()
    print("VECTOR-OK")
""")


@pytest.mark.slow  # heavy; CI runs it (.ci/run: -m slow)
def test_async_make_vec_with_the_default_fork_start_does_not_hang():
    """Issue 13.12: forked workers hung in the detector's first torch op (OpenMP pool after fork)."""
    env = {**os.environ, "OMP_NUM_THREADS": "2"}  # the hang needs a multi-threaded parent
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=240)
    assert out.returncode == 0 and "VECTOR-OK" in out.stdout, out.stderr[-2000:]


# Batched (vector entry point), sync and async vector envs -----------------------------------------

CHEAP = dict(obs_mode="state", perception="detector", num_points=256)
SEED = 7


def _actions(n_envs: int, steps: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (steps, n_envs, 4)).astype(np.float32)


def _replay_single(env_id: str, kwargs: dict, seed: int, actions: np.ndarray, max_steps: int) -> list[dict]:
    """One single env through ``actions`` with the vector env's next-step autoreset: obs after reset
    and after every step (a step after an episode ended is the autoreset)."""
    torch.set_num_threads(1)
    env = gym.make(env_id, max_episode_steps=max_steps, **kwargs)
    obs, _ = env.reset(seed=seed)
    out, done = [obs], False
    for a in actions:
        if done:
            obs, _ = env.reset()
            done = False
        else:
            obs, _, term, trunc, _ = env.step(a)
            done = term or trunc
        out.append(obs)
    env.close()
    return out


def _assert_rows(batch: dict, row: int, single: dict, where: str) -> None:
    assert sorted(batch) == sorted(single), where
    for key, val in single.items():
        np.testing.assert_allclose(batch[key][row], val, rtol=1e-6, atol=1e-6, err_msg=f"{where} {key}")


def test_batched_vector_env_scores_all_resets_in_one_pass_and_equals_single_envs(monkeypatch):
    """make_vec without a mode: one detector pass a reset (autoresets too); per-env seeds give
    exactly the single envs' episodes."""
    torch.set_num_threads(1)
    n, max_steps = 3, 3
    venv = gym.make_vec("OpenADTouch-v0", num_envs=n, max_episode_steps=max_steps, **CHEAP)
    assert isinstance(venv, OpenADVectorEnv) and venv.num_envs == n
    dets = venv.get_attr("detector")
    assert all(d is dets[0] for d in dets)  # one model for all sub-envs
    calls = []
    batched, single = venv.detector.predict_many, venv.detector.predict
    monkeypatch.setattr(venv.detector, "predict_many", lambda c, l, **k: calls.append(len(c)) or batched(c, l, **k))
    monkeypatch.setattr(venv.detector, "predict", lambda *a, **k: calls.append("single") or single(*a, **k))
    actions = _actions(n, 2 * max_steps + 2)
    obs, info = venv.reset(seed=SEED)
    assert calls == [n]
    seen = [obs]
    for a in actions:
        obs, reward, term, trunc, info = venv.step(a)
        assert reward.shape == (n,) and np.all(np.isfinite(reward))
        seen.append(obs)
    venv.close()
    # every max_steps-th step ends all episodes (time limit), the next one resets all three in one pass
    assert calls.count(n) == 3 and set(calls) <= {n, "single"}  # "single": a re-perception (object moved)
    assert obs["region_points"].shape == (n,) + venv.single_observation_space["region_points"].shape
    for i in range(n):
        ref = _replay_single("OpenADTouch-v0", CHEAP, SEED + i, actions[:, i], max_steps)
        for t, (b, s) in enumerate(zip(seen, ref)):
            _assert_rows(b, i, s, f"env {i} t {t}")


def test_reset_mask_resets_only_the_masked_envs():
    torch.set_num_threads(1)
    venv = gym.make_vec("OpenADTouch-v0", num_envs=2, **CHEAP)
    obs0, _ = venv.reset(seed=SEED)
    obs1, info = venv.reset(seed=[None, SEED + 10], options={"reset_mask": np.array([False, True])})
    np.testing.assert_array_equal(obs1["region_points"][0], obs0["region_points"][0])
    assert info["_goal"].tolist() == [False, True]
    ref = gym.make("OpenADTouch-v0", **CHEAP)
    np.testing.assert_allclose(obs1["region_points"][1], ref.reset(seed=SEED + 10)[0]["region_points"], atol=1e-6)
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.array([False, False])})
    ref.close()
    venv.close()


def test_async_make_vec_with_four_envs_equals_single_envs():
    """Issue 14: make_vec(num_envs=4, vectorization_mode="async"): batch shapes, per-env seeds."""
    torch.set_num_threads(1)
    n = 4
    venv = gym.make_vec("OpenADTouch-v0", num_envs=n, vectorization_mode="async", **CHEAP)
    actions = _actions(n, 2, seed=1)
    obs, info = venv.reset(seed=SEED)
    seen = [obs]
    for a in actions:
        obs, reward, term, trunc, info = venv.step(a)
        assert reward.shape == term.shape == trunc.shape == (n,)
        seen.append(obs)
    for key, space in venv.single_observation_space.items():
        assert obs[key].shape == (n,) + space.shape and obs[key].dtype == space.dtype, key
    obs, info = venv.reset(seed=SEED + 100)
    assert info["goal"].shape == (n,)
    venv.close()
    for i in range(n):
        ref = _replay_single("OpenADTouch-v0", CHEAP, SEED + i, actions[:, i], 100)
        for t, (b, s) in enumerate(zip(seen, ref)):
            _assert_rows(b, i, s, f"env {i} t {t}")


@pytest.mark.parametrize("num_envs", [0, -2])
def test_num_envs_below_one_is_a_value_error_naming_it(num_envs):
    """Gymnasium's make_vec itself (default mode: our vector entry point) and make_vec for every mode."""
    msg = f"num_envs must be an integer >= 1, got {num_envs}"
    with pytest.raises(ValueError, match=msg):
        gym.make_vec("OpenADTouch-v0", num_envs=num_envs, **CHEAP)
    with pytest.raises(ValueError, match=msg):
        gym.make_vec("OpenADGrasp-v0", num_envs=num_envs, vectorization_mode="vector_entry_point", **CHEAP)
    for mode in (None, "vector_entry_point", "sync", "async"):
        with pytest.raises(ValueError, match=msg):
            make_vec("OpenADTouch-v0", num_envs=num_envs, vectorization_mode=mode, **CHEAP)
    with pytest.raises(ValueError, match="got 2.0"):
        make_vec("OpenADTouch-v0", num_envs=2.0)
    with pytest.raises(ValueError, match="unknown vectorization_mode 'batched'"):
        make_vec("OpenADTouch-v0", num_envs=2, vectorization_mode="batched")


def test_batched_same_step_autoreset_matches_gymnasiums_sync_vector_env():
    """The batched env is a drop-in for SyncVectorEnv: rewards, ends, infos and final_obs agree."""
    torch.set_num_threads(1)
    n, max_steps = 2, 2
    ours = gym.make_vec("OpenADTouch-v0", num_envs=n, max_episode_steps=max_steps,
                        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, **CHEAP)
    ref = gym.make_vec("OpenADTouch-v0", num_envs=n, vectorization_mode="sync", max_episode_steps=max_steps,
                       vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}, **CHEAP)
    assert isinstance(ours, OpenADVectorEnv) and not isinstance(ref, OpenADVectorEnv)
    (o1, i1), (o2, i2) = ours.reset(seed=SEED), ref.reset(seed=SEED)
    assert i1["goal"].tolist() == i2["goal"].tolist()
    truncated_at = []
    for t, a in enumerate(_actions(n, max_steps + 1, seed=2)):
        o1, r1, te1, tr1, i1 = ours.step(a)
        o2, r2, te2, tr2, i2 = ref.step(a)
        np.testing.assert_allclose(r1, r2, rtol=1e-6, atol=1e-7)
        assert te1.tolist() == te2.tolist() and tr1.tolist() == tr2.tolist()
        truncated_at += [t] if tr1.all() else []
        assert sorted(i1) == sorted(i2)
        for key in o2:
            np.testing.assert_allclose(o1[key], o2[key], rtol=1e-6, atol=1e-6, err_msg=key)
        if "final_obs" in i2:
            for j in np.flatnonzero(i2["_final_obs"]):
                for key in o2:
                    np.testing.assert_allclose(i1["final_obs"][j][key], i2["final_obs"][j][key], atol=1e-6)
    assert truncated_at == [max_steps - 1]  # both hit the time limit there, were reset, then stepped on
    ours.close()
    ref.close()
