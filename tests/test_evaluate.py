"""Evaluation on the toy env: paired perception runs, report files, recordings, clear errors."""

import json
import os
import stat

import numpy as np
import pytest
import torch

from openad_gym.agents.evaluate import EvalSettings, evaluate, plan_episodes
from openad_gym.agents.train import TrainSettings, train
from openad_gym.envs.goals import synonym_goals, training_goals
from openad_gym.vocabulary import CATEGORY_AFFORDANCES
from conftest import TOY_CATEGORIES, TOY_ID, TOY_OTHER_ID, register_toy, write_toy_hyperparams

torch.set_num_threads(1)
register_toy()


def test_plan_cycles_goals_and_picks_categories_that_carry_them():
    plans = plan_episodes(training_goals(), TOY_CATEGORIES, 30, seed=1)
    usable = {g.phrase for g in training_goals()
              if any(g.affordance in CATEGORY_AFFORDANCES[c] for c in TOY_CATEGORIES)}
    assert {p.goal.phrase for p in plans} == usable
    assert all(p.goal.affordance in CATEGORY_AFFORDANCES[p.category] for p in plans)
    assert [p.seed for p in plans] == list(range(1, 31))
    assert plans == plan_episodes(training_goals(), TOY_CATEGORIES, 30, seed=1)


def test_scripted_detector_vs_oracle_side_by_side(tmp_path):
    res = evaluate(EvalSettings(env_id=TOY_ID, policy="scripted", goals="all", episodes=20, seed=0,
                                perceptions=("detector", "oracle"), out=tmp_path, progress_bar=False))
    det = [r for r in res.records if r.perception == "detector"]
    ora = [r for r in res.records if r.perception == "oracle"]
    assert [(r.goal, r.category, r.seed) for r in det] == [(r.goal, r.category, r.seed) for r in ora]
    assert all(r.success for r in ora)
    # the toy "detector" misplaces unseen phrases by 3 cm (> 1.5 cm tolerance): those fail
    assert all(r.success == r.seen for r in det)
    data = json.loads((tmp_path / "summary.json").read_text())
    groups = {(g["perception"], g["group"], g["key"]): g for g in data["groups"]}
    assert groups[("oracle", "overall", "all")]["rate"] == 1.0
    assert groups[("detector", "seen", "unseen")]["rate"] == 0.0
    assert (tmp_path / "success.csv").is_file() and (tmp_path / "success.png").is_file()
    assert "detector" in res.table and "oracle" in res.table


def test_random_policy_and_video_recording(tmp_path):
    res = evaluate(EvalSettings(env_id=TOY_ID, policy="random", goals="train", episodes=3, seed=0,
                                out=tmp_path, video=1, progress_bar=False))
    assert len(res.records) == 3 and all(r.length == 40 or r.success for r in res.records)
    assert len(list((tmp_path / "videos").glob("*.mp4"))) == 1
    assert len(list((tmp_path / "videos").glob("*_strip.png"))) == 1


def test_policy_for_another_observation_space_is_refused(tmp_path):
    hp = tmp_path / "hp"
    hp.mkdir()
    write_toy_hyperparams(hp)
    run = train(TrainSettings(env_id=TOY_ID, timesteps=256, out=tmp_path / "run", hyperparams_dir=hp,
                              env_kwargs={"extra_obs": 2}, progress_bar=False))
    # a keyword that changes the observation space is refused by name before any env is made ...
    with pytest.raises(ValueError, match="trained with extra_obs=2, but --env-kwargs sets extra_obs=3"):
        evaluate(EvalSettings(env_id=TOY_ID, policy=str(run.final), episodes=1, progress_bar=False,
                              env_kwargs={"extra_obs": 3}))
    # ... and with --force the space check still stops it
    with pytest.raises(ValueError, match="another observation space.*'extra'"):
        evaluate(EvalSettings(env_id=TOY_ID, policy=str(run.final), episodes=1, progress_bar=False,
                              env_kwargs={"extra_obs": 3}, force=True))
    # by default the env is made with the policy's own env kwargs (policy.json), so it runs,
    # and the trained policy acts through its VecNormalize statistics
    res = evaluate(EvalSettings(env_id=TOY_ID, policy=str(run.final), episodes=2, progress_bar=False))
    assert len(res.records) == 2 and res.records[0].policy.startswith("ppo:")


def test_bad_goal_files_and_arguments(tmp_path):
    empty = tmp_path / "empty.txt"
    empty.write_text("")
    bad = tmp_path / "bad.txt"
    bad.write_text("grab the handle\n")
    unknown = tmp_path / "unknown.json"
    unknown.write_text('{"hold it": "squeeze"}')
    s = dict(env_id=TOY_ID, policy="random", episodes=1, progress_bar=False)
    with pytest.raises(ValueError, match="empty"):
        evaluate(EvalSettings(goals=str(empty), **s))
    with pytest.raises(ValueError, match="line 1"):
        evaluate(EvalSettings(goals=str(bad), **s))
    with pytest.raises(ValueError, match="squeeze"):
        evaluate(EvalSettings(goals=str(unknown), **s))
    with pytest.raises(FileNotFoundError, match="nofile.txt"):
        evaluate(EvalSettings(goals=str(tmp_path / "nofile.txt"), **s))
    with pytest.raises(ValueError, match="unknown perception 'lidar'"):
        evaluate(EvalSettings(perceptions=("lidar",), **s))
    with pytest.raises(ValueError, match="unknown env id"):
        evaluate(EvalSettings(**{**s, "env_id": "Nope-v0"}))
    with pytest.raises(FileNotFoundError, match="policy not found"):
        evaluate(EvalSettings(**{**s, "policy": str(tmp_path / "nope")}))


def test_goal_file_with_custom_phrases(tmp_path):
    goals = tmp_path / "g.txt"
    goals.write_text("# my goals\npick up the mug by the handle: grasp\nfill it: contain\n")
    res = evaluate(EvalSettings(env_id=TOY_ID, policy="scripted", goals=str(goals), episodes=4,
                                perceptions=("oracle",), progress_bar=False))
    assert {r.goal for r in res.records} == {"pick up the mug by the handle", "fill it"}
    assert not any(r.seen for r in res.records)
    assert np.mean([r.success for r in res.records]) == 1.0


def test_plan_leaves_out_unreachable_pairs_and_other_tasks_goals():
    from openad_gym.vocabulary import TABLETOP_CATEGORIES

    plans = plan_episodes(training_goals(), TABLETOP_CATEGORIES, 200, seed=0)
    assert "wear" not in {p.goal.phrase for p in plans}  # only a hat carries it, inside the crown
    assert not any(p.category == "Microwave" and p.goal.affordance == "contain" for p in plans)
    grasp = plan_episodes(training_goals(), TABLETOP_CATEGORIES, 50, seed=0,
                          task_affordances=("grasp", "lift", "openable", "pourable"))
    assert {p.goal.phrase for p in grasp} == {"grasp", "lift", "openable", "pourable"}


@pytest.fixture(scope="module")
def toy_policy(tmp_path_factory):
    """A 256-step PPO policy folder for the toy env (trained once for this module)."""
    root = tmp_path_factory.mktemp("policy")
    hp = root / "hp"
    hp.mkdir()
    write_toy_hyperparams(hp)
    run = train(TrainSettings(env_id=TOY_ID, timesteps=256, out=root / "run", hyperparams_dir=hp,
                              env_kwargs={"reward_mode": "sparse"}, progress_bar=False))
    return run.final


def test_policy_on_another_env_id_is_refused_unless_forced(toy_policy, tmp_path, capsys):
    from openad_gym.cli import main

    with pytest.raises(ValueError, match=f"trained on {TOY_ID}, not {TOY_OTHER_ID}.*--force"):
        evaluate(EvalSettings(env_id=TOY_OTHER_ID, policy=str(toy_policy), episodes=1, progress_bar=False))
    out = tmp_path / "ev"
    assert main(["evaluate", "--env", TOY_OTHER_ID, "--policy", str(toy_policy), "--episodes", "1",
                 "--out", str(out), "--no-progress"]) == 2
    assert f"trained on {TOY_ID}, not {TOY_OTHER_ID}" in capsys.readouterr().err and not out.exists()
    res = evaluate(EvalSettings(env_id=TOY_OTHER_ID, policy=str(toy_policy), episodes=1, progress_bar=False,
                                force=True))
    assert len(res.records) == 1 and "running it anyway" in capsys.readouterr().err


def test_env_keywords_that_differ_from_policy_json_are_named(toy_policy):
    s = dict(env_id=TOY_ID, policy=str(toy_policy), episodes=1, progress_bar=False)
    # a keyword policy.json lists, given another value
    with pytest.raises(ValueError, match="reward_mode='sparse'.*sets reward_mode='dense'"):
        evaluate(EvalSettings(env_kwargs={"reward_mode": "dense"}, **s))
    # a keyword policy.json does not list: the policy trained with the env's default
    with pytest.raises(ValueError, match=r"obs_mode='state' \(the env's default\).*sets obs_mode='pixels'"):
        evaluate(EvalSettings(env_kwargs={"obs_mode": "pixels"}, **s))
    # the same values as policy.json / the default are fine, and so is --force
    res = evaluate(EvalSettings(env_kwargs={"reward_mode": "sparse", "obs_mode": "state"}, **s))
    assert len(res.records) == 1
    res = evaluate(EvalSettings(env_kwargs={"reward_mode": "dense"}, force=True, **s))
    assert len(res.records) == 1
    # perception is an evaluation choice, but it is --perception's to set
    assert len(evaluate(EvalSettings(perceptions=("oracle",), **s)).records) == 1
    with pytest.raises(ValueError, match="perception='oracle'.*--perception"):
        evaluate(EvalSettings(env_kwargs={"perception": "oracle"}, **s))


def test_policy_check_rule_keeps_evaluation_choices_free():
    from openad_gym.agents.evaluate import EVALUATION_KEYWORDS, check_policy_env

    meta = {"env_id": TOY_ID, "env_kwargs": {"obs_mode": "state", "perception": "detector",
                                              "goal_set": "train", "categories": ["Mug"]}}
    check_policy_env(meta, TOY_ID, {"goal_set": "synonyms", "categories": ("Knife",), "render_mode": "rgb_array"})
    check_policy_env({**meta, "env_kwargs": {"categories": ["Mug"], "control_mode": "x"}}, TOY_ID,
                     {"control_mode": "x"})
    with pytest.raises(ValueError, match="control_mode"):
        check_policy_env(meta, TOY_ID, {"control_mode": "pd_ee_delta_pos_yaw"})
    assert {"perception", "goal_set"} <= EVALUATION_KEYWORDS
    assert not {"obs_mode", "control_mode", "reward_mode"} & EVALUATION_KEYWORDS


@pytest.mark.parametrize("field,value,message", [
    ("episodes", 0, "episodes \\(--episodes\\) must be an integer >= 1, got 0"),
    ("episodes", -3, "got -3"),
    ("seed", -1, "seed \\(--seed\\) must be an integer >= 0, got -1"),
    ("video", -1, "video \\(--video\\) must be an integer >= 0, got -1"),
    ("perceptions", (), "no perception mode given"),
])
def test_bad_numbers_are_refused_by_name(field, value, message):
    with pytest.raises(ValueError, match=message):
        EvalSettings(env_id=TOY_ID, policy="random", progress_bar=False, **{field: value})


def test_saved_policy_and_report_files_are_world_readable(tmp_path):
    """Policy folders are 0755 with 0644 files, report files 0644, even under a private umask."""
    hp = tmp_path / "hp"
    hp.mkdir()
    write_toy_hyperparams(hp)
    old = os.umask(0o077)
    try:
        run = train(TrainSettings(env_id=TOY_ID, timesteps=256, out=tmp_path / "run", hyperparams_dir=hp,
                                  progress_bar=False))
        evaluate(EvalSettings(env_id=TOY_ID, policy=str(run.final), episodes=2, out=tmp_path / "ev",
                              video=1, progress_bar=False))
    finally:
        os.umask(old)

    def mode(path):
        return stat.S_IMODE(path.stat().st_mode)

    for folder in (run.final, tmp_path / "run" / "best", tmp_path / "run" / "checkpoints" / "step_256"):
        assert mode(folder) == 0o755, folder
        names = sorted(p.name for p in folder.iterdir())
        state = ["training_state.pkl"] if folder.parent.name == "checkpoints" else []  # agents/resume.py
        assert names == sorted(["model.zip", "policy.json", "vecnormalize.pkl", *state]), names
        for f in folder.iterdir():
            assert mode(f) == 0o644, f
    report = [tmp_path / "ev" / n for n in ("summary.json", "success.csv", "episodes.csv", "success.png")]
    report += sorted((tmp_path / "ev" / "videos").iterdir())
    assert len(report) == 6
    for f in report:
        assert f.is_file() and mode(f) == 0o644, f
    assert mode(tmp_path / "run" / "run.json") == 0o644


def test_run_episode_hands_every_steps_info_to_on_info():
    import gymnasium as gym

    import openad_gym  # noqa: F401
    from openad_gym.agents.evaluate import env_categories, load_goals, run_episode
    from openad_gym.agents.policies import make_policy

    env = gym.make("OpenADTouch-v0", perception="oracle", num_points=256)
    plan = plan_episodes(load_goals("train"), env_categories(env), 1, 7)[0]
    infos: list[dict] = []
    rec = run_episode(env, make_policy("random", env, "OpenADTouch-v0"), plan, "oracle", on_info=infos.append)
    assert len(infos) == rec.length and rec.length > 0
    assert infos[-1]["is_success"] == rec.success and all("distance" in i for i in infos)
    env.close()


def test_a_repeated_perception_mode_is_refused_by_name(capsys):
    with pytest.raises(ValueError, match="perception 'oracle' is given 2 times"):
        EvalSettings(env_id=TOY_ID, policy="random", perceptions=("oracle", "oracle"), progress_bar=False)
    from openad_gym.cli import main

    assert main(["evaluate", "--env", TOY_ID, "--policy", "random", "--episodes", "3",
                 "--perception", "detector,oracle,detector", "--no-progress"]) == 2
    assert "perception 'detector' is given 2 times" in capsys.readouterr().err


def test_one_phrase_scored_as_two_affordances_is_two_goals(tmp_path):
    goals = tmp_path / "g.txt"
    goals.write_text("grasp: grasp\ngrasp: pourable\n")  # the toy reports goal_seen for any training word
    res = evaluate(EvalSettings(env_id=TOY_ID, policy="scripted", goals=str(goals), episodes=4,
                                perceptions=("oracle",), out=tmp_path / "ev", progress_bar=False))
    assert sorted((r.affordance, r.seen) for r in res.records) == [("grasp", True), ("grasp", True),
                                                                   ("pourable", False), ("pourable", False)]
    data = json.loads((tmp_path / "ev" / "summary.json").read_text())
    goal_rows = [(g["key"], g["affordance"], g["n"]) for g in data["groups"] if g["group"] == "goal"]
    assert goal_rows == [("grasp", "grasp", 2), ("grasp", "pourable", 2)]
    seen = {g["key"]: g["n"] for g in data["groups"] if g["group"] == "seen"}
    assert seen == {"seen": 2, "unseen": 2}


def _never_called(env):
    raise AssertionError("an episode ran before --out was checked")


def test_out_is_checked_before_any_episode(tmp_path, capsys):
    from openad_gym.cli import main

    s = dict(env_id=TOY_ID, episodes=2, perceptions=("oracle",), progress_bar=False)
    afile = tmp_path / "report.txt"
    afile.write_text("not a folder\n")
    with pytest.raises(FileExistsError, match=f"--out {afile} is a file, not a folder"):
        evaluate(EvalSettings(out=afile, **s), policy_factory=_never_called)
    with pytest.raises(NotADirectoryError, match=f"--out {afile / 'sub' / 'deeper'}: {afile} is a file"):
        evaluate(EvalSettings(out=afile / "sub" / "deeper", **s), policy_factory=_never_called)
    for out in (afile, afile / "sub"):
        assert main(["evaluate", "--env", TOY_ID, "--policy", "random", "--perception", "oracle",
                     "--out", str(out), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert f"openad-gym: error: --out {out}" in err and "Traceback" not in err, err
    assert afile.read_text() == "not a folder\n" and sorted(p.name for p in tmp_path.iterdir()) == ["report.txt"]


def test_a_reused_out_is_refused_or_replaced_whole(tmp_path, capsys):
    from openad_gym.cli import main

    out = tmp_path / "ev"
    s = dict(env_id=TOY_ID, policy="random", perceptions=("oracle",), out=out, progress_bar=False)
    evaluate(EvalSettings(episodes=2, video=1, **s))
    assert len(list((out / "videos").glob("*.mp4"))) == 1
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    with pytest.raises(FileExistsError, match=f"--out {out} already holds files.*--overwrite"):
        evaluate(EvalSettings(episodes=3, **s), policy_factory=_never_called)
    assert main(["evaluate", "--env", TOY_ID, "--policy", "random", "--perception", "oracle", "--episodes", "3",
                 "--out", str(out), "--no-progress"]) == 2
    assert f"--out {out} already holds files" in capsys.readouterr().err
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
    assert main(["evaluate", "--env", TOY_ID, "--policy", "random", "--perception", "oracle", "--episodes", "3",
                 "--out", str(out), "--overwrite", "--no-progress"]) == 0
    assert not (out / "videos").exists()  # the old report's recordings went with it
    assert len(json.loads((out / "summary.json").read_text())["episodes"]) == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ev"]  # no temporary or old folder left


def test_ctrl_c_writes_a_partial_report_and_exits_130(tmp_path, capsys, sigint_raises):
    import signal

    from openad_gym.cli import main

    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # a real Ctrl-C below
    s = dict(env_id=TOY_ID, policy="random", episodes=5, perceptions=("detector", "oracle"), progress_bar=False)
    whole = evaluate(EvalSettings(**s))
    out = tmp_path / "ev"
    # the random policy runs the toy's 40 steps: a SIGINT at step 100 falls in the third episode
    res = evaluate(EvalSettings(out=out, video=1, env_kwargs={"sigint_at": 100}, **s))
    assert res.interrupted and res.planned == 10
    assert res.records == whole.records[:2]
    assert res.table.splitlines()[0].startswith("PARTIAL REPORT") and "after 2 of 10 episodes" in res.table
    data = json.loads((out / "summary.json").read_text())
    assert data["partial"] is True and (data["episodes_done"], data["episodes_planned"]) == (2, 10)
    assert len(data["episodes"]) == 2 and len(list((out / "videos").glob("*.mp4"))) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ev"]
    args = ["evaluate", "--env", TOY_ID, "--policy", "random", "--episodes", "5", "--perception", "oracle",
            "--out", str(out), "--overwrite", "--no-progress"]
    assert main(args + ["--env-kwargs", '{"sigint_at": 130}']) == 130
    captured = capsys.readouterr()
    assert captured.err.strip().splitlines()[-1] == (
        f"openad-gym: evaluate interrupted after 3 of 5 episodes; partial report in {out}")
    assert "PARTIAL REPORT" in captured.out and "Traceback" not in captured.err
    assert json.loads((out / "summary.json").read_text())["episodes_done"] == 3
    # interrupted before any episode ended: nothing to report, the earlier report is left as it was
    assert main(args + ["--env-kwargs", '{"sigint_at": 5}']) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "openad-gym: interrupted"
    assert json.loads((out / "summary.json").read_text())["episodes_done"] == 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ev"]


def test_a_report_records_the_commit_versions_and_checkpoint_hashes(tmp_path):
    from openad_gym.affordance.detector import default_checkpoint_path
    from openad_gym.affordance.text import sha256_file

    evaluate(EvalSettings(env_id=TOY_ID, policy="random", episodes=2, perceptions=("oracle",),
                          out=tmp_path / "ev", progress_bar=False))
    prov = json.loads((tmp_path / "ev" / "summary.json").read_text())["meta"]["provenance"]
    assert prov["versions"]["torch"] and prov["versions"]["mujoco"] and "commit" in prov
    assert prov["checkpoint"]["sha256"] == sha256_file(default_checkpoint_path())
    assert prov["files"] == {}  # a baseline has no model.zip
