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


def test_env_keywords_are_read_from_the_env_config():
    from openad_gym.agents.envs import check_env_kwargs, env_keywords

    touch = env_keywords("OpenADTouch-v0")
    assert touch is not None and touch["control_mode"] == "pd_ee_delta_pos" and touch["obs_mode"] == "state"
    assert "render_mode" in touch and "perception" in touch
    check_env_kwargs("OpenADGrasp-v0", {"control_mode": "pd_ee_delta_pos_yaw", "max_episode_steps": 5})
    with pytest.raises(ValueError, match="unknown env keyword 'foo' for OpenADGrasp-v0; known: .*obs_mode"):
        check_env_kwargs("OpenADGrasp-v0", {"foo": 1})


def test_shipped_touch_policy_is_refused_on_grasp(capsys):
    from openad_gym.agents.policies import shipped_policy_dir
    from openad_gym.cli import main

    touch = shipped_policy_dir("OpenADTouch-v0")
    if not (touch / "policy.json").is_file():
        pytest.skip("no shipped Touch policy")
    assert main(["evaluate", "--env", "OpenADGrasp-v0", "--policy", str(touch), "--episodes", "1"]) == 2
    assert "trained on OpenADTouch-v0, not OpenADGrasp-v0" in capsys.readouterr().err
