"""``openad-gym train --backend rllib``: RLlib PPO with env runners, its checkpoints, and the evaluator.

RLlib pins an older Gymnasium than the main venv's, so these tests run in ``.venv-rllib``
(``bash scripts/test.sh -m slow`` runs them there, after the main venv's slow tests; CI does);
elsewhere they are skipped.
A tiny run on the real ``OpenADTouch-v0`` (state observation, oracle perception): two
iterations of 100 env steps on one env runner, on a local ``ray.init(num_cpus=2)``.
"""

import json
from argparse import Namespace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("ray.rllib", reason="RLlib is not installed here (scripts/setup.sh makes .venv-rllib "
                                        "with it; pip install 'openad-gym[rllib]')")
import ray  # noqa: E402
import torch  # noqa: E402

pytestmark = pytest.mark.slow  # RLlib's own venv and a local Ray: CI runs these with the slow tests

from openad_gym.agents.envs import make_env  # noqa: E402
from openad_gym.agents.evaluate import EvalSettings, evaluate  # noqa: E402
from openad_gym.agents.policies import make_policy  # noqa: E402
from openad_gym.agents.rllib_policy import MODULE_PATH, RLlibPolicy, is_rllib_checkpoint  # noqa: E402
from openad_gym.agents.rllib_train import PROGRESS_FILE, RLlibSettings, train_from_args, train_rllib  # noqa: E402

ENV = "OpenADTouch-v0"
ENV_KWARGS = {"obs_mode": "state", "perception": "oracle"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    out = tmp_path_factory.mktemp("rllib") / "run"
    result = train_rllib(RLlibSettings(
        env_id=ENV, env_kwargs=ENV_KWARGS, timesteps=200, train_batch_size=100, minibatch_size=50,
        num_epochs=1, num_env_runners=1, hidden=(32, 32), checkpoint_every=1, seed=0, out=out,
        progress_bar=False))
    yield result
    ray.shutdown()


def test_training_writes_rllib_checkpoints_and_progress(run):
    assert run.iterations == 2 and run.num_timesteps >= 200
    assert [p.name for p in run.checkpoints] == ["checkpoint_000001"]
    for ckpt in run.checkpoints + [run.final]:
        assert is_rllib_checkpoint(ckpt) and (ckpt / MODULE_PATH).is_dir()
        meta = json.loads((ckpt / "policy.json").read_text())
        assert meta["env_id"] == ENV and meta["backend"] == "rllib" and meta["env_kwargs"] == ENV_KWARGS
        assert "tcp_pos" in meta["observation_space"]
    rows = [json.loads(line) for line in (run.out / PROGRESS_FILE).read_text().splitlines()]
    assert [r["iteration"] for r in rows] == [1, 2]
    assert rows[0]["env_steps"] < rows[1]["env_steps"] == run.num_timesteps
    assert all(r["episode_return_mean"] is not None for r in rows)  # 100-step episodes end within a batch


def test_training_changed_the_module_and_the_final_checkpoint_is_the_trained_one(run):
    env = make_env(ENV, ENV_KWARGS)
    try:
        obs, _ = env.reset(seed=0)
        first = RLlibPolicy(run.checkpoints[0], env.observation_space)
        final = RLlibPolicy(run.final, env.observation_space)
    finally:
        env.close()
    w1 = [p.detach().clone() for p in first.module.parameters()]
    w2 = [p.detach().clone() for p in final.module.parameters()]
    assert any(not torch.equal(a, b) for a, b in zip(w1, w2))
    a = final.act(obs)
    assert a.shape == (4,) and np.all(np.abs(a) <= 1.0)
    assert np.array_equal(a, final.act(obs))  # greedy: the same action every time
    sampled = [final.predict(obs, deterministic=False)[0] for _ in range(3)]
    assert not all(np.array_equal(sampled[0], s) for s in sampled[1:])


def test_evaluator_runs_the_checkpoint_locally_and_on_ray_alike(run, tmp_path):
    s = dict(env_id=ENV, policy=str(run.final), goals="train", episodes=2, seed=0, perceptions=("oracle",),
             progress_bar=False)
    local = evaluate(EvalSettings(out=tmp_path / "local", **s))
    assert len(local.records) == 2 and all(r.policy == f"rllib-ppo:{run.final}" for r in local.records)
    assert all(r.length > 0 for r in local.records)
    assert (tmp_path / "local" / "summary.json").is_file()
    spread = evaluate(EvalSettings(ray="local", ray_workers=1, **s))
    assert spread.records == local.records


def test_checkpoint_is_refused_on_another_observation(run):
    with pytest.raises(ValueError, match="obs_mode"):
        evaluate(EvalSettings(env_id=ENV, policy=str(run.final), episodes=1, perceptions=("oracle",),
                              env_kwargs={"obs_mode": "pointcloud"}, progress_bar=False))
    env = make_env(ENV, {"obs_mode": "pointcloud", "perception": "oracle"})
    try:
        with pytest.raises(ValueError, match="obs_mode='state' .* has obs_mode='pointcloud'"):
            make_policy(str(run.final), env, ENV)  # policy.json's keywords first
        with pytest.raises(ValueError, match="observation space"):
            make_policy(str(run.final), env, ENV, force=True)  # and the space check under --force too
    finally:
        env.close()


def test_resume_continues_the_iteration_count(run, tmp_path):
    out = tmp_path / "resumed"
    result = train_rllib(RLlibSettings(
        env_id=ENV, env_kwargs=ENV_KWARGS, timesteps=100, train_batch_size=100, minibatch_size=50,
        num_epochs=1, num_env_runners=1, hidden=(32, 32), checkpoint_every=0, out=out, resume=run.final,
        progress_bar=False))
    assert result.history[0]["iteration"] == 3 and result.num_timesteps > run.num_timesteps
    assert result.checkpoints == [] and is_rllib_checkpoint(result.final)


def _args(**kw) -> Namespace:
    base = dict(env=ENV, algo="ppo", timesteps=None, n_envs=None, seed=0, out=None, resume=None, env_kwargs={},
                vec_env=None, eval_freq=None, eval_episodes=None, checkpoint_freq=None, hyperparams=None,
                threads=1, no_progress=True, backend="rllib", ray=None)
    return Namespace(**{**base, **kw})


@pytest.mark.parametrize("kw, message", [
    ({"algo": "sac"}, "PPO only, got --algo 'sac'"),
    ({"vec_env": "subproc"}, "--vec-env is an option of the SB3 backend"),
    ({"hyperparams": Path("hp")}, "--hyperparams is an option of the SB3 backend"),
    ({"resume": Path("no_such_checkpoint")}, "no_such_checkpoint is not an RLlib checkpoint"),
    ({"timesteps": 0}, "timesteps .--timesteps. must be an integer >= 1, got 0"),
])
def test_bad_rllib_train_options_are_named(kw, message):
    with pytest.raises((ValueError, FileNotFoundError), match=message):
        train_from_args(_args(**kw))
