"""Policy folders to the huggingface_sb3 Hub layout and back, locally: the files huggingface_sb3
names, a model card whose model-index huggingface_hub reads, identical actions after the round
trip, the same evaluation from the imported folder, and clear refusals."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import json
import shutil
import zipfile

import numpy as np
import pytest
import torch

from openad_gym.agents.hub import export_hub, import_hub, model_name, read_report
from openad_gym.agents.policies import SB3Policy, shipped_policy_dir
from openad_gym.agents.policy_io import read_meta
from openad_gym.cli import main

torch.set_num_threads(1)
pytestmark = pytest.mark.xdist_group("hub")  # its module fixture is built once, on one worker


ENV = "OpenADTouch-v0"
REPO = "someone/ppo-OpenADTouch-v0"


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """A 2-episode evaluation of the shipped Touch policy with one recorded episode."""
    out = tmp_path_factory.mktemp("report")
    assert main(["evaluate", "--env", ENV, "--policy", "default", "--episodes", "2", "--seed", "11",
                 "--perception", "detector,oracle", "--out", str(out), "--video", "1", "--no-progress"]) == 0
    return out


def _sampled_obs(space, n=16):
    space.seed(123)
    return [space.sample() for _ in range(n)]


@pytest.mark.slow  # on a trained PPO folder; CI runs it (.ci/run: -m slow)
def test_export_writes_the_huggingface_sb3_layout(tmp_path, report):
    from huggingface_hub import metadata_load
    from huggingface_hub.repocard_data import model_index_to_eval_results

    src = shipped_policy_dir(ENV)
    out = tmp_path / "hub"
    assert main(["policy", "export-hub", str(src), str(out), "--repo-id", REPO, "--report", str(report)]) == 0
    name = model_name("ppo", ENV)
    assert name == "ppo-OpenADTouch-v0"
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["README.md", "config.json", "policy.json", f"{name}.zip", "replay.mp4", "results.json", "vec_normalize.pkl"])
    assert (out / f"{name}.zip").read_bytes() == (src / "model.zip").read_bytes()
    assert (out / "vec_normalize.pkl").read_bytes() == (src / "vecnormalize.pkl").read_bytes()
    # config.json: the zip's data JSON plus system_info
    with zipfile.ZipFile(src / "model.zip") as z:
        data = json.loads(z.read("data"))
    config = json.loads((out / "config.json").read_text())
    assert set(config) == set(data) | {"system_info"} and config["policy_class"] == data["policy_class"]
    # results.json: mean/std of the detector episodes' returns, and every run's success rate
    summary = json.loads((report / "summary.json").read_text())
    rets = np.array([e["ret"] for e in summary["episodes"] if e["perception"] == "detector"])
    results = json.loads((out / "results.json").read_text())
    assert results["mean_reward"] == pytest.approx(rets.mean()) and results["std_reward"] == pytest.approx(rets.std())
    assert results["n_eval_episodes"] == 2 and results["is_deterministic"] is True
    overall = {g["perception"]: g for g in summary["groups"] if g["group"] == "overall"}
    assert {r["perception"]: r["successes"] for r in results["success_rates"]} == \
        {p: g["successes"] for p, g in overall.items()}
    # the model card's header is what huggingface_hub reads as model metadata
    meta = metadata_load(out / "README.md")
    assert meta["library_name"] == "stable-baselines3" and ENV in meta["tags"]
    name_, evals = model_index_to_eval_results(meta["model-index"])
    assert name_ == "PPO"
    by_type = {}
    for e in evals:
        by_type.setdefault(e.metric_type, []).append(e)
    assert by_type["mean_reward"][0].metric_value == f"{rets.mean():.2f} +/- {rets.std():.2f}"
    assert by_type["mean_reward"][0].dataset_type == ENV
    assert sorted(e.metric_value for e in by_type["success_rate"]) == \
        sorted(round(100 * g["rate"], 2) for g in overall.values())


@pytest.mark.slow  # on a trained PPO folder; CI runs it (.ci/run: -m slow)
def test_round_trip_gives_the_same_policy_and_the_same_evaluation(tmp_path, report):
    src = shipped_policy_dir(ENV)
    hub = export_hub(src, tmp_path / "hub", REPO, [report]).out
    assert main(["policy", "import-hub", str(hub), str(tmp_path / "imported")]) == 0
    imported = tmp_path / "imported"
    assert sorted(p.name for p in imported.iterdir()) == ["card.md", "model.zip", "policy.json", "vecnormalize.pkl"]
    assert read_meta(imported) == read_meta(src)
    a, b = SB3Policy(src), SB3Policy(imported)
    assert np.array_equal(a.vecnorm.obs_rms["region_centroid"].mean, b.vecnorm.obs_rms["region_centroid"].mean)
    for obs in _sampled_obs(a.model.observation_space):
        assert np.array_equal(a.act(obs), b.act(obs))
    # `openad-gym evaluate --policy` runs the imported folder, episode for episode as the original
    assert main(["evaluate", "--env", ENV, "--policy", str(imported), "--episodes", "2", "--seed", "11",
                 "--perception", "detector,oracle", "--out", str(tmp_path / "ev"), "--no-progress"]) == 0
    again = json.loads((tmp_path / "ev" / "summary.json").read_text())["episodes"]
    first = json.loads((report / "summary.json").read_text())["episodes"]
    keys = ("perception", "seed", "goal", "category", "success", "length", "ret")
    assert [tuple(e[k] for k in keys) for e in again] == [tuple(e[k] for k in keys) for e in first]


@pytest.mark.slow  # on a trained PPO folder; CI runs it (.ci/run: -m slow)
def test_a_folder_without_our_policy_json_imports_from_its_zip_name(tmp_path, report):
    hub = export_hub(shipped_policy_dir(ENV), tmp_path / "hub", REPO, [report]).out
    (hub / "policy.json").unlink()  # as a plain huggingface_sb3 upload has it
    out = import_hub(hub, tmp_path / "plain")
    assert read_meta(out) == {"env_id": ENV, "algo": "ppo", "env_kwargs": {}}
    a, b = SB3Policy(shipped_policy_dir(ENV)), SB3Policy(out)
    for obs in _sampled_obs(a.model.observation_space, 4):
        assert np.array_equal(a.act(obs), b.act(obs))
    shutil.copyfile(hub / "ppo-OpenADTouch-v0.zip", hub / "sac-Other-v0.zip")
    with pytest.raises(ValueError, match=r"2 model zips \(\['ppo-OpenADTouch-v0.zip', 'sac-Other-v0.zip'\]\)"):
        import_hub(hub, tmp_path / "two")
    assert not (tmp_path / "two").exists()


def test_shipped_reports_are_the_default_and_bad_input_is_refused(tmp_path, capsys):
    src = shipped_policy_dir(ENV)
    res = export_hub(src, tmp_path / "hub", REPO)  # the shipped eval/train and eval/synonyms reports
    assert (res.headline.goals, res.headline.perception, res.headline.n) == ("train", "detector", 200)
    assert res.headline.rate == pytest.approx(read_report(src / "eval" / "train")[0].rate)
    assert "replay.mp4" not in res.files
    with pytest.raises(FileExistsError, match="exists; pass --overwrite"):
        export_hub(src, tmp_path / "hub", REPO)
    assert main(["policy", "export-hub", str(src), str(tmp_path / "x"), "--repo-id", "no-slash"]) == 2
    assert "--repo-id must be 'owner/name'" in capsys.readouterr().err
    bare = tmp_path / "bare"
    bare.mkdir()
    for f in ("model.zip", "policy.json"):
        shutil.copyfile(src / f, bare / f)
    # its policy.json says it normalised observations: without vecnormalize.pkl it is refused
    with pytest.raises(FileNotFoundError, match=r"bare has no vecnormalize\.pkl, but its policy\.json says"):
        export_hub(bare, tmp_path / "y", REPO, [src / "eval" / "train"])
    meta = json.loads((bare / "policy.json").read_text())
    (bare / "policy.json").write_text(json.dumps({**meta, "normalize": {}}))  # as if trained without
    with pytest.raises(FileNotFoundError, match="no evaluation report for .*bare.*--report DIR"):
        export_hub(bare, tmp_path / "y", REPO)
    exported = export_hub(bare, tmp_path / "y", REPO, [src / "eval" / "train"])
    assert "vec_normalize.pkl" not in exported.files  # none to ship
    assert sorted(p.name for p in import_hub(exported.out, tmp_path / "z").iterdir()) == \
        ["card.md", "model.zip", "policy.json"]
    assert not list(tmp_path.glob(".*tmp"))  # no temporary folders left behind


@pytest.mark.slow  # on a trained PPO folder; CI runs it (.ci/run: -m slow)
def test_a_report_of_another_env_or_another_policy_is_refused(tmp_path, report, capsys):
    from stable_baselines3 import PPO

    src = shipped_policy_dir(ENV)
    grasp = shipped_policy_dir("OpenADGrasp-v0") / "eval" / "train"  # a Grasp evaluation of another policy
    out = tmp_path / "hub"
    assert main(["policy", "export-hub", str(src), str(out), "--repo-id", REPO, "--report", str(grasp)]) == 2
    err = capsys.readouterr().err
    said = json.loads((grasp / "summary.json").read_text())["meta"]["policy"]
    assert f"evaluation report {grasp} is of policy {said!r} on OpenADGrasp-v0, not of {src} " \
           f"(trained on {ENV})" in err, err
    assert not out.exists()
    # another Touch policy (the shipped one with one weight changed), exported with the report of the shipped one
    other = tmp_path / "other"
    other.mkdir()
    for f in ("policy.json", "vecnormalize.pkl"):
        shutil.copyfile(src / f, other / f)
    model = PPO.load(str(src / "model.zip"), device="cpu")
    with torch.no_grad():
        next(model.policy.parameters()).add_(1.0)
    model.save(str(other / "model.zip"))
    with pytest.raises(ValueError, match=rf"report {report} is of policy 'default' \({src}, another model.zip\) "
                                         rf"on {ENV}, not of {other} \(trained on {ENV}\)"):
        export_hub(other, out, REPO, [report])
    # a baseline's report is never a trained policy's
    random_report = tmp_path / "random"
    assert main(["evaluate", "--env", ENV, "--policy", "random", "--episodes", "1", "--perception", "oracle",
                 "--out", str(random_report), "--no-progress"]) == 0
    with pytest.raises(ValueError, match=r"is of policy 'random' \(a baseline\)"):
        export_hub(src, out, REPO, [report, random_report])
    # a report naming a folder that is not here is not taken on trust
    summary = json.loads((report / "summary.json").read_text())
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "summary.json").write_text(json.dumps({**summary, "meta": {**summary["meta"], "policy": "runs/gone"}}))
    with pytest.raises(ValueError, match=r"is of policy 'runs/gone' \(not found here\)"):
        export_hub(src, out, REPO, [elsewhere])
    assert not out.exists()
    # the same policy given as another path (a copy of the folder, the folder's model.zip) is accepted
    copy_ = tmp_path / "copy"
    shutil.copytree(src, copy_, ignore=shutil.ignore_patterns("eval", "routes"))
    assert export_hub(copy_, out, REPO, [report]).headline.n == 2
    (elsewhere / "summary.json").write_text(json.dumps({**summary, "meta": {**summary["meta"],
                                                                           "policy": str(src / "model.zip")}}))
    assert export_hub(copy_, tmp_path / "hub2", REPO, [elsewhere]).headline.n == 2


@pytest.mark.slow  # on a trained PPO folder; CI runs it (.ci/run: -m slow)
def test_import_refuses_a_hub_folder_without_the_vecnormalize_it_needs(tmp_path, report):
    hub = export_hub(shipped_policy_dir(ENV), tmp_path / "hub", REPO, [report]).out
    (hub / "vec_normalize.pkl").unlink()
    out = tmp_path / "imported"
    with pytest.raises(FileNotFoundError, match=rf"{hub} has no vec_normalize\.pkl, but its policy\.json says"):
        import_hub(hub, out)
    assert not out.exists()


@pytest.mark.slow  # on a trained PPO folder; CI runs it (.ci/run: -m slow)
def test_a_partial_report_is_not_published(tmp_path, report):
    part = tmp_path / "partial"
    shutil.copytree(report, part)
    data = json.loads((part / "summary.json").read_text())
    data.update(partial=True, note="interrupted after 1 of 2 episodes")
    (part / "summary.json").write_text(json.dumps(data))
    with pytest.raises(ValueError, match="partial report .*interrupted after 1 of 2 episodes"):
        read_report(part)
