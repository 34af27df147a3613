"""Policy folders that cannot run as they were trained are refused by name (issue 27 items 3, 4,
12a): a ``policy.json`` that is not JSON, or lacks ``env_id`` / ``env_kwargs``, and a folder whose
``policy.json`` says it normalised observations but has no ``vecnormalize.pkl``. Each case is a
copy of a shipped policy folder with the one defect."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch

from openad_gym.agents.policies import SB3Policy, shipped_policy_dir
from openad_gym.agents.policy_io import (REQUIRED_META_KEYS, VECNORM_FILE, check_policy_folder, normalizes_obs,
                                         read_meta)
from openad_gym.cli import main
from openad_gym.envs.registration import GRASP_ID, TOUCH_ID

torch.set_num_threads(1)


def _copy(env_id, dest):
    """A copy of the shipped policy folder of ``env_id`` (its files, not its eval/ reports)."""
    dest.mkdir()
    for f in shipped_policy_dir(env_id).iterdir():
        if f.is_file():
            shutil.copyfile(f, dest / f.name)
    return dest


def _edit_meta(folder, edit):
    meta = json.loads((folder / "policy.json").read_text())
    edit(meta)
    (folder / "policy.json").write_text(json.dumps(meta))


def test_a_corrupt_policy_json_names_the_file(tmp_path):
    folder = _copy(TOUCH_ID, tmp_path / "corrupt")
    (folder / "policy.json").write_text('{"env_id": }')
    pattern = rf"policy folder {folder}: policy\.json is not valid JSON \(Expecting value: line 1 column 12"
    with pytest.raises(ValueError, match=pattern):
        read_meta(folder)
    with pytest.raises(ValueError, match=pattern):
        SB3Policy(folder)
    (folder / "policy.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"policy\.json holds a JSON list, not an object"):
        read_meta(folder)


@pytest.mark.parametrize("key", REQUIRED_META_KEYS)
def test_a_policy_json_without_env_id_or_env_kwargs_is_refused_by_name(tmp_path, capsys, key):
    # the story: a Grasp clone whose policy.json had no env_kwargs ran under the default control mode
    folder = _copy(GRASP_ID, tmp_path / "clone")
    _edit_meta(folder, lambda meta: meta.pop(key))
    pattern = rf"policy folder {folder}: policy\.json has no '{key}'"
    with pytest.raises(ValueError, match=pattern):
        SB3Policy(folder)
    out = tmp_path / "ev"
    assert main(["evaluate", "--env", GRASP_ID, "--policy", str(folder), "--episodes", "1",
                 "--perception", "oracle", "--out", str(out), "--no-progress"]) == 2
    assert f"policy.json has no '{key}'" in capsys.readouterr().err and not out.exists()


def test_a_policy_folder_without_policy_json_is_refused(tmp_path):
    folder = _copy(TOUCH_ID, tmp_path / "bare")
    (folder / "policy.json").unlink()
    with pytest.raises(FileNotFoundError, match=rf"policy folder {folder} has no policy\.json"):
        SB3Policy(folder)
    assert read_meta(folder) == {}  # a reader that only looks (a best/ not written yet) still gets {}


def test_wrong_types_for_the_required_keys_are_named(tmp_path):
    folder = _copy(TOUCH_ID, tmp_path / "typed")
    _edit_meta(folder, lambda meta: meta.update(env_kwargs="obs_mode=state"))
    with pytest.raises(ValueError, match=r"env_kwargs 'obs_mode=state', not a mapping"):
        read_meta(folder)
    _edit_meta(folder, lambda meta: meta.update(env_kwargs={}, env_id=""))
    with pytest.raises(ValueError, match=r"has env_id '', not an env id"):
        read_meta(folder)


def test_a_missing_vecnormalize_is_refused_when_policy_json_says_it_normalised(tmp_path):
    folder = _copy(TOUCH_ID, tmp_path / "nonorm")
    (folder / VECNORM_FILE).unlink()
    assert read_meta(folder)["normalize"]["norm_obs"] is True
    with pytest.raises(FileNotFoundError, match=rf"policy folder {folder} has no vecnormalize\.pkl, but its "
                                                r"policy\.json says it was trained on normalised observations"):
        SB3Policy(folder)
    with pytest.raises(FileNotFoundError, match=r"has no vecnormalize\.pkl"):
        check_policy_folder(folder)
    # a policy trained without observation normalisation needs no statistics
    _edit_meta(folder, lambda meta: meta.update(normalize={"norm_obs": False, "norm_reward": True}))
    policy = SB3Policy(folder)
    assert policy.vecnorm is None
    obs = policy.model.observation_space.sample()
    assert np.asarray(policy.act(obs)).shape == policy.model.action_space.shape


def test_normalizes_obs_reads_the_normalize_entry_as_vecnormalize_does():
    assert normalizes_obs({"normalize": {"norm_obs": True, "norm_reward": True}})
    assert normalizes_obs({"normalize": {"norm_reward": True}})  # VecNormalize's norm_obs defaults to True
    assert normalizes_obs({"normalize": True})
    assert not normalizes_obs({"normalize": {"norm_obs": False, "norm_reward": True}})
    assert not normalizes_obs({"normalize": {}}) and not normalizes_obs({"normalize": False})
    assert not normalizes_obs({})


def test_ship_refuses_a_folder_that_cannot_run_as_trained(tmp_path):
    from openad_gym.agents.ship import ship_policy

    folder = _copy(TOUCH_ID, tmp_path / "nonorm")
    (folder / VECNORM_FILE).unlink()
    dest = tmp_path / "shipped" / TOUCH_ID
    with pytest.raises(FileNotFoundError, match=r"has no vecnormalize\.pkl"):
        ship_policy(folder, TOUCH_ID, tmp_path, [], dest=dest)
    good = _copy(TOUCH_ID, tmp_path / "good")
    with pytest.raises(ValueError, match=rf"policy {good} was trained on {TOUCH_ID} \(its policy\.json\), "
                                         rf"not {GRASP_ID}"):
        ship_policy(good, GRASP_ID, tmp_path, [], dest=dest)
    assert not (tmp_path / "shipped").exists()  # refused before anything is written
