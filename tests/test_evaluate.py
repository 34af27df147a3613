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
        assert names == ["model.zip", "policy.json", "vecnormalize.pkl"], names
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
