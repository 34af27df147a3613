"""Hyperparameter files: the shipped ones load, schedules parse, bad names give clear errors."""

import pytest

from openad_gym.agents.config import ALGOS, algo_class, load_algo_config, parse_schedule


@pytest.mark.parametrize("env_id", ["OpenADTouch-v0", "OpenADGrasp-v0"])
def test_shipped_hyperparams_follow_the_probe(env_id):
    cfg = load_algo_config(env_id, "ppo")
    assert cfg.policy == "MultiInputPolicy"
    assert cfg.algo_kwargs["policy_kwargs"]["net_arch"] == [256, 256]
    assert cfg.normalize["norm_obs"] and cfg.normalize["norm_reward"]
    assert cfg.algo_kwargs["batch_size"] == 256 and cfg.algo_kwargs["n_steps"] == 1024
    lr = cfg.sb3_kwargs()["learning_rate"]
    assert lr(1.0) == pytest.approx(3e-4) and lr(0.5) == pytest.approx(1.5e-4)
    assert 0.98 <= cfg.algo_kwargs["gamma"] <= 0.99


def test_schedule_parsing():
    assert parse_schedule(1e-3) == 1e-3
    assert parse_schedule("2e-4") == 2e-4
    with pytest.raises(ValueError, match="lin_abc"):
        parse_schedule("lin_abc")


def test_unknown_algo_and_env_are_named():
    with pytest.raises(ValueError, match="unknown algo 'dqn'"):
        load_algo_config("OpenADTouch-v0", "dqn")
    with pytest.raises(ValueError, match="'Nope-v0'"):
        load_algo_config("Nope-v0", "ppo")


def test_every_algo_name_has_one_sb3_class():
    from stable_baselines3 import PPO, SAC

    assert {a: algo_class(a) for a in ALGOS} == {"ppo": PPO, "sac": SAC}
    assert algo_class("PPO") is PPO
    with pytest.raises(ValueError, match="unknown algo 'a2c'; known: ppo, sac"):
        algo_class("a2c")
