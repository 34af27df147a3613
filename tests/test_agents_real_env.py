"""The agents layer on the real OpenADTouch-v0 / OpenADGrasp-v0 (oracle perception, few steps)."""

import gymnasium as gym
import pytest
import torch

import openad_gym  # noqa: F401
from openad_gym.agents.evaluate import EvalSettings, evaluate
from openad_gym.agents.train import TrainSettings, train

torch.set_num_threads(1)
pytestmark = pytest.mark.skipif("OpenADTouch-v0" not in gym.registry, reason="openad-gym envs not registered")


@pytest.mark.parametrize("env_id", ["OpenADTouch-v0", "OpenADGrasp-v0"])
def test_scripted_baseline_runs_on_the_real_env(env_id, tmp_path):
    res = evaluate(EvalSettings(env_id=env_id, policy="scripted", goals="train", episodes=2, seed=0,
                                perceptions=("oracle",), out=tmp_path, progress_bar=False))
    assert len(res.records) == 2
    assert all(r.category and r.goal and r.length > 0 for r in res.records)
    assert (tmp_path / "summary.json").is_file()


def test_ppo_trains_briefly_on_touch_and_evaluates(tmp_path):
    run = train(TrainSettings(env_id="OpenADTouch-v0", timesteps=256, n_envs=1, seed=0, out=tmp_path / "run",
                              env_kwargs={"perception": "oracle"}, eval_freq=256, eval_episodes=1,
                              checkpoint_freq=256, progress_bar=False))
    assert run.num_timesteps >= 256 and (run.final / "model.zip").is_file()
    res = evaluate(EvalSettings(env_id="OpenADTouch-v0", policy=str(run.final), episodes=1,
                                perceptions=("oracle",), progress_bar=False))
    assert res.records[0].policy.startswith("ppo:")
