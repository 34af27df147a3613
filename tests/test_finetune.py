"""Fine-tuning levers on the toy env: the frozen actor, the anchor to the clone, the learning rate."""

import pytest
import torch

from openad_gym.agents.callbacks import checkpoint_dirs
from openad_gym.agents.finetune import FineTuneConfig, actor_parameters
from openad_gym.agents.train import train
from stable_baselines3 import PPO

torch.set_num_threads(1)


def actor_and_critic(folder):
    policy = PPO.load(str(folder / "model.zip"), device="cpu").policy
    actor = torch.cat([p.detach().flatten() for p in actor_parameters(policy)])
    critic = torch.cat([p.detach().flatten() for p in list(policy.mlp_extractor.value_net.parameters())
                        + list(policy.value_net.parameters())])
    return actor, critic


@pytest.fixture
def clone(toy_settings, tmp_path):
    """A short toy run's last checkpoint: the policy fine-tuning starts from."""
    out = tmp_path / "clone_run"
    train(toy_settings(out, timesteps=256))
    return checkpoint_dirs(out / "checkpoints")[-1]


def test_critic_warmup_leaves_the_actor_as_it_was_until_its_step(toy_settings, clone, tmp_path):
    actor0, critic0 = actor_and_critic(clone)
    train(toy_settings(tmp_path / "warm", timesteps=256 + 512, resume=clone,
                       finetune=FineTuneConfig(critic_warmup=10_000)))
    actor1, critic1 = actor_and_critic(tmp_path / "warm" / "final")
    assert torch.equal(actor0, actor1)  # no gradient reached the actor
    assert not torch.equal(critic0, critic1)  # the critic learned
    # (SB3's last update of a linear schedule has learning rate 0: two updates follow the warm-up)
    train(toy_settings(tmp_path / "short", timesteps=256 + 768, resume=clone,
                       finetune=FineTuneConfig(critic_warmup=256 + 256)))
    actor2, _ = actor_and_critic(tmp_path / "short" / "final")
    assert not torch.equal(actor0, actor2)  # after its step the actor learns again


def kl_to(clone, folder, env_id, n=128):
    """Mean KL(clone || policy of ``folder``) over ``n`` observations of random play, normalised as the clone's."""
    import pickle

    import gymnasium as gym
    import numpy as np

    with open(clone / "vecnormalize.pkl", "rb") as f:
        norm = pickle.load(f)
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    batch = []
    for _ in range(n):
        batch.append(norm.normalize_obs(obs))
        obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        if term or trunc:
            obs, _ = env.reset()
    stacked = {k: np.stack([b[k] for b in batch]) for k in batch[0]}
    a = PPO.load(str(clone / "model.zip"), device="cpu").policy
    b = PPO.load(str(folder / "model.zip"), device="cpu").policy
    with torch.no_grad():
        t, _ = a.obs_to_tensor(stacked)
        kl = torch.distributions.kl_divergence(a.get_distribution(t).distribution, b.get_distribution(t).distribution)
    return float(kl.sum(-1).mean())


def test_the_anchor_keeps_the_policy_nearer_the_clone(toy_settings, toy_env_id, clone, tmp_path):
    lr = dict(learning_rate=3e-3)  # a fast drift, so the pull shows within a few updates
    train(toy_settings(tmp_path / "free", timesteps=256 + 1024, resume=clone, freeze_normalization=True,
                       finetune=FineTuneConfig(**lr)))
    train(toy_settings(tmp_path / "anchored", timesteps=256 + 1024, resume=clone, freeze_normalization=True,
                       finetune=FineTuneConfig(anchor=clone, anchor_coef=10.0, anchor_epochs=4, **lr)))
    free = kl_to(clone, tmp_path / "free" / "final", toy_env_id)
    anchored = kl_to(clone, tmp_path / "anchored" / "final", toy_env_id)
    assert anchored < 0.5 * free, (anchored, free)


def test_the_learning_rate_is_the_runs(toy_settings, clone, tmp_path):
    train(toy_settings(tmp_path / "lr", timesteps=256 + 256, resume=clone, finetune=FineTuneConfig(learning_rate=1e-5)))
    model = PPO.load(str(tmp_path / "lr" / "final" / "model.zip"), device="cpu")
    assert model.lr_schedule(0.5) == pytest.approx(1e-5)


def test_bad_levers_are_named(toy_settings, clone, tmp_path):
    with pytest.raises(ValueError, match="critic_warmup .* got -1"):
        FineTuneConfig(critic_warmup=-1)
    with pytest.raises(ValueError, match="anchor_coef .* got 0"):
        FineTuneConfig(anchor_coef=0)
    with pytest.raises(ValueError, match="learning_rate .* got 2"):
        FineTuneConfig(learning_rate=2.0)
    with pytest.raises(FileNotFoundError, match="anchor .*nowhere is not a policy folder with a model.zip"):
        FineTuneConfig(anchor=tmp_path / "nowhere")
    with pytest.raises(ValueError, match="fine-tune the policy a run resumes from; pass --resume"):
        toy_settings(tmp_path / "x", finetune=FineTuneConfig(critic_warmup=100))


def test_an_anchored_fine_tune_resumed_from_a_checkpoint_ends_as_the_unbroken_one(toy_settings, clone, tmp_path):
    levers = FineTuneConfig(critic_warmup=512, anchor=clone, anchor_coef=5.0, learning_rate=1e-3)
    budget = 256 + 1024
    train(toy_settings(tmp_path / "whole", timesteps=budget, resume=clone, freeze_normalization=True,
                       finetune=levers))
    middle = [c for c in checkpoint_dirs(tmp_path / "whole" / "checkpoints") if c.name == "step_768"]
    assert middle  # after the warm-up, with anchor phases before and after it
    train(toy_settings(tmp_path / "again", timesteps=budget, resume=middle[0], freeze_normalization=True,
                       finetune=levers))
    whole = torch.cat([*actor_and_critic(tmp_path / "whole" / "final")])
    again = torch.cat([*actor_and_critic(tmp_path / "again" / "final")])
    assert torch.equal(whole, again)
