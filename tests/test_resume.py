"""Exact resume (agents/resume.py): a run cut into stints ends with the same weights and the same
normalisation statistics as one unbroken run of the same budget."""

from __future__ import annotations

import pickle
import shutil

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from openad_gym.agents import resume
from openad_gym.agents.callbacks import checkpoint_dirs
from openad_gym.agents.train import train

torch.set_num_threads(1)
BUDGET = 768  # three 256-step rollouts of the toy recipe (2 envs x 128 steps)


@pytest.fixture
def settings(toy_settings):
    """``settings(out, **kw)``: the toy env's TrainSettings with timesteps=BUDGET."""
    return lambda out, **kw: toy_settings(out, timesteps=BUDGET, **kw)


def weights(folder) -> dict[str, torch.Tensor]:
    return PPO.load(str(folder / "model.zip"), device="cpu").policy.state_dict()


def same_run(a, b) -> bool:
    wa, wb = weights(a), weights(b)
    same_weights = wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
    na, nb = (pickle.loads((f / "vecnormalize.pkl").read_bytes()) for f in (a, b))
    same_stats = all(np.array_equal(na.obs_rms[k].mean, nb.obs_rms[k].mean) for k in na.obs_rms)
    return same_weights and same_stats and np.array_equal(na.ret_rms.var, nb.ret_rms.var)


def test_a_run_resumed_from_a_periodic_checkpoint_ends_as_the_unbroken_run(settings, tmp_path):
    straight = train(settings(tmp_path / "straight"))
    step_256 = tmp_path / "straight" / "checkpoints" / "step_256"
    assert (step_256 / resume.STATE_FILE).is_file()
    resumed = train(settings(tmp_path / "resumed", resume=step_256))
    assert resumed.num_timesteps == straight.num_timesteps == BUDGET
    assert same_run(tmp_path / "straight" / "final", tmp_path / "resumed" / "final")


def test_an_interrupted_run_resumed_ends_as_the_unbroken_run(settings, tmp_path, monkeypatch):
    from openad_gym.agents.callbacks import AtomicCheckpointCallback

    train(settings(tmp_path / "straight"))
    out = tmp_path / "cut"

    def ctrl_c_at_300(self):  # Ctrl-C in the middle of the second rollout (not in the env: its state is kept)
        if self.num_timesteps >= 300:
            raise KeyboardInterrupt
        return True

    with monkeypatch.context() as m:
        m.setattr(AtomicCheckpointCallback, "_on_step", ctrl_c_at_300)
        cut = train(settings(out))
    assert cut.interrupted and cut.num_timesteps == 256
    assert (checkpoint_dirs(out / "checkpoints")[-1] / resume.STATE_FILE).is_file()
    res = train(settings(out, resume=out))
    assert res.num_timesteps == BUDGET and not res.interrupted
    assert same_run(tmp_path / "straight" / "final", out / "final")


def test_weights_without_a_state_still_resume_and_a_broken_state_is_named(settings, tmp_path):
    train(settings(tmp_path / "straight"))
    plain = shutil.copytree(tmp_path / "straight" / "checkpoints" / "step_256", tmp_path / "plain")
    (plain / resume.STATE_FILE).unlink()
    res = train(settings(tmp_path / "from_plain", resume=plain))
    assert res.num_timesteps == BUDGET  # the envs start over on a new seed: trained, not the same run
    broken = shutil.copytree(tmp_path / "straight" / "checkpoints" / "step_256", tmp_path / "broken")
    (broken / resume.STATE_FILE).write_bytes(b"not a pickle")
    with pytest.raises(ValueError, match=rf"{broken / resume.STATE_FILE} is not a readable training state"):
        train(settings(tmp_path / "from_broken", resume=broken))
    assert not (tmp_path / "from_broken").exists()


def test_a_resume_with_other_env_keywords_says_it_trains_on_new_envs(settings, tmp_path, capsys):
    train(settings(tmp_path / "straight"))
    step_256 = tmp_path / "straight" / "checkpoints" / "step_256"
    res = train(settings(tmp_path / "other", resume=step_256, env_kwargs={"extra_obs": 0, "crash_at": 0}))
    assert res.num_timesteps == BUDGET
    err = capsys.readouterr().err
    assert f"resuming {step_256} from its weights alone (the envs start over): env_kwargs {{}} -> " in err


def test_a_state_recorded_before_an_option_was_retired_resumes_exactly_at_its_off_value():
    from types import SimpleNamespace

    from openad_gym.agents.resume import mismatch

    recipe = {"env_id": "OpenADTouch-v0", "env_kwargs": {}, "n_envs": 2}
    assert mismatch(SimpleNamespace(recipe={**recipe, "pregrasp_starts": 0.0, "scene_pool": None}), recipe) is None
    assert mismatch(SimpleNamespace(recipe={**recipe, "scene_pool": {"size": 8, "reuse": 4}}), recipe) == \
        "scene_pool {'size': 8, 'reuse': 4} -> None"
    why = mismatch(SimpleNamespace(recipe={**recipe, "pregrasp_starts": 0.5}), recipe)
    assert why == "pregrasp_starts 0.5 -> None"
    assert mismatch(SimpleNamespace(recipe={**recipe, "n_envs": 4}), recipe) == "n_envs 4 -> 2"
