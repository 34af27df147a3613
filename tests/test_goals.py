"""Goal sets: training labels, synonyms, files, user lists, and the per-category filter."""

from __future__ import annotations

import json

import numpy as np
import pytest

from openad_gym.envs.goals import (Goal, goals_for_category, load_goal_file, resolve_goal_set, synonym_goals,
                                   training_goals)
from openad_gym.vocabulary import AFFORDANCES, SYNONYM_LABELS


def test_training_goals_are_the_18_labels_and_seen():
    goals = training_goals()
    assert [g.phrase for g in goals] == list(AFFORDANCES)
    assert all(g.seen and g.phrase == g.affordance for g in goals)


def test_synonyms_map_to_their_training_class_and_are_unseen():
    goals = synonym_goals()
    assert len(goals) == 18
    by_phrase = {g.phrase: g.affordance for g in goals}
    assert by_phrase["grab"] == "grasp" and by_phrase["take a seat"] == "sittable" and by_phrase["jab"] == "stab"
    assert not any(g.seen for g in goals)
    assert "none" not in by_phrase and set(by_phrase) <= set(SYNONYM_LABELS)


def test_resolve_all_and_unknown():
    assert len(resolve_goal_set("all")) == 36
    with pytest.raises(ValueError, match="unknown goal_set 'bogus'"):
        resolve_goal_set("bogus")
    with pytest.raises(ValueError, match="empty list"):
        resolve_goal_set([])


def test_user_list_and_bad_affordance():
    goals = resolve_goal_set([("pick it up by the handle", "grasp"), ("grasp", "grasp")])
    assert goals[0].affordance == "grasp" and not goals[0].seen and goals[1].seen
    with pytest.raises(ValueError, match="unknown affordance 'hold'"):
        Goal("hold it", "hold", False)
    with pytest.raises(ValueError, match="non-empty"):
        Goal("  ", "grasp", False)


def test_goal_files(tmp_path):
    j = tmp_path / "g.json"
    j.write_text(json.dumps({"sip from": "pourable", "press": "press"}))
    goals = load_goal_file(j)
    assert [(g.phrase, g.affordance, g.seen) for g in goals] == [("sip from", "pourable", False),
                                                                ("press", "press", True)]
    t = tmp_path / "g.txt"
    t.write_text("# comment\nhold the handle: grasp\n\nfill: contain\n")
    assert [g.phrase for g in resolve_goal_set(str(t))] == ["hold the handle", "fill"]
    bad = tmp_path / "bad.txt"
    bad.write_text("no colon here\n")
    with pytest.raises(ValueError, match="line 1"):
        load_goal_file(bad)
    with pytest.raises(FileNotFoundError):
        load_goal_file(tmp_path / "missing.json")


def test_goals_for_category_keeps_only_its_affordances():
    mug = goals_for_category(resolve_goal_set("all"), "Mug")
    assert {g.affordance for g in mug} == {"contain", "pourable", "wrap_grasp", "grasp"}
    assert {g.phrase for g in mug} >= {"grasp", "grab", "pour", "wrap"}


def test_unreachable_pairs_are_never_drawn():
    from openad_gym.envs.goals import UNREACHABLE, can_draw

    assert ("Hat", "wear") in UNREACHABLE and not can_draw("Hat", "wear")
    assert can_draw("Hat", "grasp") and not can_draw("Hat", "cut")
    hat_goals = {g.affordance for g in goals_for_category(training_goals(), "Hat")}
    assert hat_goals == {"grasp"}


def test_restrict_goals_to_a_task():
    from openad_gym.envs.goals import restrict_goals

    kept = restrict_goals(synonym_goals(), ("grasp", "pourable"), "Grasp")
    assert [g.phrase for g in kept] == ["grab", "pour"]
    assert restrict_goals(training_goals(), None, "Touch") == training_goals()
    with pytest.raises(ValueError, match="none of the goals .*'display'.*grasp, pourable"):
        restrict_goals([Goal("display", "display", True)], ("grasp", "pourable"), "Grasp")


def test_wrap_grasp_goals_are_drawn_only_when_the_side_approach_is_enabled():
    import gymnasium as gym

    import openad_gym  # noqa: F401
    from openad_gym.envs.grasp import GRASP_AFFORDANCES, grasp_affordances

    assert "wrap_grasp" not in GRASP_AFFORDANCES and grasp_affordances("top") == GRASP_AFFORDANCES
    drawn = {}
    for approach in ("top", "side", "auto"):
        env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=128, control_mode="pd_ee_delta_pos_yaw",
                       grasp_approach=approach, categories=("Bottle", "Mug"), reachable_goals=False)
        u = env.unwrapped
        assert set(u.task_affordances) == set(grasp_affordances(approach))
        drawn[approach] = {u.sampler.draw(np.random.default_rng(s), {}).goal.affordance for s in range(40)}
        if approach == "top":
            with pytest.raises(ValueError, match="'wrap_grasp' .* not a OpenADGraspEnv goal"):
                env.reset(seed=0, options={"category": "Bottle", "goal": "wrap_grasp"})
        else:
            env.reset(seed=0, options={"category": "Bottle", "goal": "wrap_grasp"})
            assert u.episode.goal.affordance == "wrap_grasp"
    assert "wrap_grasp" not in drawn["top"]
    assert "wrap_grasp" in drawn["side"] and "wrap_grasp" in drawn["auto"]


def test_grasp_never_draws_a_bowl_body_touch_still_does():
    """A bowl's body is wider than the stroke: Grasp (side approach) never draws it, Touch may."""
    import gymnasium as gym

    from openad_gym.agents.evaluate import env_categories, env_task_affordances, env_unreachable, plan_episodes
    from openad_gym.envs.goals import GRASP_UNREACHABLE, UNREACHABLE, can_draw

    assert ("Bowl", "wrap_grasp") in GRASP_UNREACHABLE and UNREACHABLE < GRASP_UNREACHABLE
    assert can_draw("Bowl", "wrap_grasp") and not can_draw("Bowl", "wrap_grasp", GRASP_UNREACHABLE)
    env = gym.make("OpenADGrasp-v0", perception="oracle", control_mode="pd_ee_delta_pos_yaw", grasp_approach="side")
    base = env.unwrapped
    plans = plan_episodes([Goal("wrap_grasp", "wrap_grasp", True)], env_categories(env), 40, 0,
                          env_task_affordances(env), env_unreachable(env))
    cats = {p.category for p in plans}
    assert "Bowl" not in cats and {"Bottle", "Mug"} <= cats
    with pytest.raises(ValueError, match=r"on a Bowl is out of OpenADGraspEnv's reach: no grasp can take"):
        base.sampler.choose_goal(np.random.default_rng(0), {"category": "Bowl", "goal": "wrap_grasp"})
    env.close()
    touch = gym.make("OpenADTouch-v0", perception="oracle").unwrapped
    assert "Bowl" in {c for c, g in [touch.sampler.choose_goal(np.random.default_rng(s), {"goal": "wrap_grasp"})
                                     for s in range(40)]}


def test_one_phrase_for_two_affordances_is_seen_only_for_its_own(tmp_path):
    t = tmp_path / "g.txt"
    t.write_text("grasp: grasp\ngrasp: pourable\ngrab: grasp\n")
    goals = load_goal_file(t)
    assert [(g.phrase, g.affordance, g.seen) for g in goals] == [
        ("grasp", "grasp", True), ("grasp", "pourable", False), ("grab", "grasp", False)]
    assert resolve_goal_set([("grasp", "pourable"), ("grasp", "grasp")])[0].seen is False
    twice = tmp_path / "twice.txt"
    twice.write_text("grasp: grasp\n# again\ngrasp : grasp\n")
    with pytest.raises(ValueError, match=r"twice.txt, line 3: 'grasp': grasp repeats line 1"):
        load_goal_file(twice)
    j = tmp_path / "g.json"
    j.write_text('{"grasp": "grasp", "grasp": "pourable"}')  # json.loads alone keeps only the last
    with pytest.raises(ValueError, match=r"g.json: phrase 'grasp' is given 2 times"):
        load_goal_file(j)


def test_goal_file_encodings(tmp_path):
    bom = tmp_path / "bom.txt"
    bom.write_bytes("grasp: grasp\nhold the mug: grasp\n".encode("utf-8-sig"))
    assert [(g.phrase, g.seen) for g in load_goal_file(bom)] == [("grasp", True), ("hold the mug", False)]
    bom_json = tmp_path / "bom.json"
    bom_json.write_bytes(json.dumps({"press": "press"}).encode("utf-8-sig"))
    assert [(g.phrase, g.seen) for g in load_goal_file(bom_json)] == [("press", True)]
    latin = tmp_path / "latin.txt"
    latin.write_bytes("tenir la tasse à l'anse: grasp\n".encode("latin-1"))
    with pytest.raises(ValueError, match=r"goal file .*latin.txt is not UTF-8 text"):
        load_goal_file(latin)


def test_a_reset_option_goal_is_seen_only_for_its_own_affordance():
    import gymnasium as gym

    import openad_gym  # noqa: F401

    env = gym.make("OpenADGrasp-v0", perception="oracle", num_points=256)
    _, info = env.reset(seed=0, options={"category": "Mug", "goal": "grasp", "affordance": "pourable"})
    assert info["goal_seen"] is False  # "grasp" was trained as grasp, not as pourable
    _, info = env.reset(seed=0, options={"category": "Mug", "goal": "grasp", "affordance": "grasp"})
    assert info["goal_seen"] is True
    env.close()
