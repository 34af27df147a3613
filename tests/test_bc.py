"""``openad-gym demos bc``: behaviour cloning of a demos dataset into the PPO policy, then PPO from it."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("minari")

from stable_baselines3 import PPO  # noqa: E402

from openad_gym.agents.bc import BCSettings, behaviour_clone, demo_arrays, running_returns  # noqa: E402
from openad_gym.agents.demos import CollectSettings, collect, load_demos  # noqa: E402
from openad_gym.agents.evaluate import EvalSettings, evaluate  # noqa: E402
from openad_gym.agents.policies import SB3Policy  # noqa: E402
from openad_gym.agents.train import TrainSettings, train  # noqa: E402
from openad_gym.cli import main  # noqa: E402

torch.set_num_threads(1)
pytestmark = pytest.mark.xdist_group("bc")  # its module fixture is built once, on one worker


ENV = "OpenADTouch-v0"
ID = "openad/touch-scripted-v0"
TINY_YAML = """
OpenADTouch-v0:
  policy: MultiInputPolicy
  n_envs: 1
  n_timesteps: 128
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0}
  env_kwargs: {obs_mode: state, reward_mode: dense}
  callback:
    - openad_gym.agents.zoo.OpenADRunCallback: {eval_freq: 100000, eval_episodes: 2, checkpoint_freq: 100000}
  n_steps: 64
  batch_size: 32
  n_epochs: 1
  learning_rate: lin_3e-4
  gamma: 0.98
  policy_kwargs: {net_arch: [32, 32]}
"""


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """Three Touch episodes of the planner (oracle masks, state obs), failures kept; a tiny PPO file."""
    root = tmp_path_factory.mktemp("minari")
    collect(CollectSettings(env_id=ENV, episodes=3, seed=0, perception="oracle", root=root, keep_all=True,
                            progress_bar=False))
    hp = tmp_path_factory.mktemp("hp")
    (hp / "ppo.yaml").write_text(TINY_YAML)
    return root, hp


def _bc(demos, out: Path, **kw):
    root, hp = demos
    return behaviour_clone(BCSettings(**({"dataset": ID, "root": root, "out": out, "steps": 150, "batch_size": 64,
                                          "hyperparams_dir": hp, "progress_bar": False} | kw)))


def _demo_action_mse(policy: SB3Policy, arrays) -> float:
    """Mean squared error of the policy's deterministic actions on the demo observations."""
    obs = arrays.observations
    actions = np.stack([policy.act({k: v[i] for k, v in obs.items()}) for i in range(len(arrays.actions))])
    return float(((actions - arrays.actions) ** 2).mean())


def test_bc_lowers_the_loss_and_moves_the_actions_to_the_demos(demos, tmp_path):
    root, _ = demos
    result = _bc(demos, tmp_path / "bc")
    before, after = result.metrics["before"]["train"], result.metrics["after"]["train"]
    assert after["nll"] < before["nll"] - 0.5
    assert after["action_mse"] < 0.5 * before["action_mse"]
    assert after["value_mse"] < before["value_mse"]
    # measured again through the evaluator's policy loader, on the raw demo observations
    arrays = demo_arrays(load_demos(ID, root))
    cloned = _demo_action_mse(SB3Policy(tmp_path / "bc"), arrays)
    assert cloned == pytest.approx(after["action_mse"], rel=1e-3, abs=1e-5)
    _bc(demos, tmp_path / "fresh", steps=1, learning_rate=1e-12)  # the untrained policy, same seed
    assert cloned < 0.5 * _demo_action_mse(SB3Policy(tmp_path / "fresh"), arrays)
    assert min(result.metrics["log_std"]) >= np.log(0.2) - 1e-6  # the floor PPO explores from


def test_normalisation_statistics_come_from_the_demos(demos, tmp_path):
    root, _ = demos
    _bc(demos, tmp_path / "bc", steps=2)
    with open(tmp_path / "bc" / "vecnormalize.pkl", "rb") as f:
        vecnorm = pickle.load(f)
    arrays = demo_arrays(load_demos(ID, root))
    for key in ("tcp_pos", "region_centroid", "joint_pos"):
        # SB3's running statistics start from a prior (mean 0, variance 1, weight 1e-4) that the
        # demo steps are pooled with: the expected values pool it too
        obs = arrays.observations[key].astype(np.float64)
        n, prior = len(obs), vecnorm.obs_rms[key].count - len(obs)
        mean, var = obs.mean(0), obs.var(0)
        pooled_var = (prior * 1.0 + n * var + mean ** 2 * prior * n / (prior + n)) / (prior + n)
        np.testing.assert_allclose(vecnorm.obs_rms[key].mean, n * mean / (prior + n), rtol=1e-4, atol=1e-7)
        np.testing.assert_allclose(vecnorm.obs_rms[key].var, pooled_var, rtol=1e-3, atol=1e-8)
    returns = running_returns(arrays.rewards, arrays.episode, 0.98)
    assert vecnorm.ret_rms.var == pytest.approx(returns.var(), rel=1e-3)


def test_the_policy_is_the_ppo_yaml_one_and_deterministic(demos, tmp_path):
    root, _ = demos
    behaviour_clone(BCSettings(dataset=ID, root=root, out=tmp_path / "a", steps=3, batch_size=32, progress_bar=False))
    model = PPO.load(str(tmp_path / "a" / "model.zip"), device="cpu")
    assert type(model.policy).__name__ == "MultiInputActorCriticPolicy"  # PPO's "MultiInputPolicy"
    widths = [m.out_features for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    assert widths == [256, 256]  # agents/hyperparams/ppo.yaml: net_arch [256, 256]
    assert (model.n_steps, model.batch_size, model.n_epochs, model.gamma) == (1024, 256, 10, 0.98)
    meta = SB3Policy(tmp_path / "a").meta
    assert meta["env_kwargs"] == {"obs_mode": "state", "reward_mode": "dense"} and meta["num_timesteps"] == 0
    assert meta["kind"] == "bc" and meta["bc"]["dataset"] == ID
    behaviour_clone(BCSettings(dataset=ID, root=root, out=tmp_path / "b", steps=3, batch_size=32, progress_bar=False))
    other = PPO.load(str(tmp_path / "b" / "model.zip"), device="cpu").policy.state_dict()
    assert all(torch.equal(v, other[k]) for k, v in model.policy.state_dict().items())


def test_ppo_fine_tunes_and_evaluate_runs_the_cloned_policy(demos, tmp_path):
    _, hp = demos
    _bc(demos, tmp_path / "bc", steps=20)
    with open(tmp_path / "bc" / "vecnormalize.pkl", "rb") as f:
        count_bc = pickle.load(f).obs_rms["tcp_pos"].count
    run = train(TrainSettings(env_id=ENV, resume=tmp_path / "bc", out=tmp_path / "ft", timesteps=128,
                              env_kwargs={"perception": "oracle"}, hyperparams_dir=hp, progress_bar=False))
    assert run.num_timesteps == 128 and (run.final / "model.zip").is_file()
    with open(run.final / "vecnormalize.pkl", "rb") as f:
        count_ft = pickle.load(f).obs_rms["tcp_pos"].count
    assert count_bc < count_ft <= count_bc + 130  # PPO went on from the demos' statistics
    result = evaluate(EvalSettings(env_id=ENV, policy=str(tmp_path / "bc"), episodes=2, perceptions=("oracle",),
                                   progress_bar=False))
    assert len(result.records) == 2 and result.records[0].policy.startswith("ppo:")


def test_bad_settings_and_cli(demos, tmp_path, capsys):
    root, hp = demos
    with pytest.raises(ValueError, match="steps .*got 0"):
        BCSettings(dataset=ID, out=tmp_path / "x", steps=0)
    with pytest.raises(ValueError, match="holdout .*got 1.0"):
        BCSettings(dataset=ID, out=tmp_path / "x", holdout=1.0)
    with pytest.raises(FileNotFoundError, match="no Minari dataset 'openad/none-v0'"):
        _bc(demos, tmp_path / "x", dataset="openad/none-v0")
    (tmp_path / "taken").mkdir()
    with pytest.raises(FileExistsError, match="taken already exists.*--overwrite"):
        _bc(demos, tmp_path / "taken")
    assert main(["demos", "bc", "--dataset", ID, "--root", str(root), "--out", str(tmp_path / "cli"),
                 "--steps", "5", "--batch-size", "32", "--hyperparams", str(hp), "--no-progress"]) == 0
    assert "train: nll" in capsys.readouterr().out
    assert main(["demos", "bc", "--dataset", ID, "--root", str(root), "--out", str(tmp_path / "cli"),
                 "--steps", "5"]) == 2
    assert "already exists" in capsys.readouterr().err


def test_several_datasets_are_cloned_together_and_must_share_the_env(demos, tmp_path):
    root, _ = demos
    collect(CollectSettings(env_id=ENV, episodes=2, seed=3, perception="oracle", root=root, keep_all=True,
                            dataset_id="openad/touch-more-v0", progress_bar=False))
    both = _bc(demos, tmp_path / "both", dataset=[ID, "openad/touch-more-v0"], steps=5, holdout=0.0)
    assert both.metrics["dataset"] == [ID, "openad/touch-more-v0"] and both.metrics["episodes"] == 5
    a, b = (demo_arrays(load_demos(i, root)) for i in (ID, "openad/touch-more-v0"))
    joined = demo_arrays(load_demos(ID, root), load_demos("openad/touch-more-v0", root))
    assert joined.episodes == 5 and len(joined.actions) == len(a.actions) + len(b.actions)
    assert sorted(set(joined.episode.tolist())) == [0, 1, 2, 3, 4]  # the second part's episodes run on
    np.testing.assert_array_equal(joined.actions[len(a.actions):], b.actions)
    collect(CollectSettings(env_id=ENV, episodes=1, seed=0, perception="oracle", root=root, keep_all=True,
                            dataset_id="openad/touch-yaw-v0", env_kwargs={"control_mode": "pd_ee_delta_pos_yaw"},
                            progress_bar=False))
    with pytest.raises(ValueError, match="openad/touch-yaw-v0 was collected on .*clone datasets of one env"):
        _bc(demos, tmp_path / "mixed", dataset=[ID, "openad/touch-yaw-v0"], steps=5)


def _no_training(*args, **kwargs):
    pytest.fail("a model was built before the bad setting was refused")


def test_a_holdout_share_is_honoured_at_any_count_or_refused_by_name_before_training(demos, tmp_path, monkeypatch,
                                                                                    capsys):
    root, hp = demos  # 3 episodes
    held = _bc(demos, tmp_path / "half", holdout=0.5, steps=5)  # round(1.5) = 2 held out, 1 to train on
    m = held.metrics
    assert (m["episodes"], m["train_episodes"], m["held_out_episodes"]) == (3, 1, 2) and "held_out" in m["after"]
    assert _bc(demos, tmp_path / "default", steps=1).metrics["held_out_episodes"] == 0  # the default: none below 5
    monkeypatch.setattr("stable_baselines3.PPO", _no_training)
    with pytest.raises(ValueError, match=r"--holdout 0.9 holds out 3 of the 3 episodes, leaving none to train on"):
        _bc(demos, tmp_path / "all", holdout=0.9)
    with pytest.raises(ValueError, match=r"--holdout 0.1 of 3 episodes holds out round\(0.1 x 3\) = 0"):
        _bc(demos, tmp_path / "none", holdout=0.1)
    args = ["demos", "bc", "--dataset", ID, "--root", str(root), "--hyperparams", str(hp), "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "cli"), "--holdout", "0.9"]) == 2
    assert "--holdout 0.9 holds out 3 of the 3 episodes" in capsys.readouterr().err
    assert not any(p.name in ("all", "none", "cli") for p in tmp_path.iterdir())
    monkeypatch.undo()
    assert main([*args, "--out", str(tmp_path / "cli"), "--steps", "1"]) == 0
    assert "held_out: none (3 episodes; without --holdout none are held out below 5)" in capsys.readouterr().out


def test_an_out_that_is_a_file_or_under_one_is_refused_before_training(demos, tmp_path, monkeypatch):
    monkeypatch.setattr("stable_baselines3.PPO", _no_training)
    afile = tmp_path / "afile"
    afile.write_text("not a policy")
    with pytest.raises(FileExistsError, match=f"--out {afile} is a file, not a folder"):
        _bc(demos, afile, overwrite=True)
    with pytest.raises(NotADirectoryError, match=f"--out {afile}/bc: {afile} is a file, not a folder"):
        _bc(demos, afile / "bc")
    assert afile.read_text() == "not a policy" and sorted(tmp_path.iterdir()) == [afile]
