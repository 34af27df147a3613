"""Learning curves (agents/curves.py): training writes curves.csv rows on fixed validation
episodes; a resumed run's file is an uninterrupted one's; ``openad-gym curves`` gathers seeds
into one file and a plot with the mean and the min-max band."""

from __future__ import annotations

import pytest
import torch

from openad_gym.agents.curves import (CURVE_COLUMNS, CurveSettings, collect_curves, curve_bands, read_curve_rows,
                                      write_curve_rows)
from openad_gym.agents.evaluate import EvalSettings, evaluate
from openad_gym.agents.train import train
from openad_gym.cli import main

torch.set_num_threads(1)
CURVE = CurveSettings(route="toy_route", every=256, episodes=6)


@pytest.fixture
def settings(toy_settings):
    """``settings(out, **kw)``: the toy env's TrainSettings with curve=CURVE."""
    return lambda out, **kw: toy_settings(out, curve=CURVE, **kw)


def test_training_scores_the_same_validation_episodes_at_each_point(settings, toy_env_id, tmp_path):
    out = tmp_path / "run"
    train(settings(out))  # 512 steps, rollouts of 256
    rows = read_curve_rows(out / "curves.csv")
    assert [r["timesteps"] for r in rows] == [0, 256, 512]
    assert {(r["route"], r["seed"], r["goals"], r["perception"], r["episodes"]) for r in rows} == {
        ("toy_route", 3, "train", "detector", 6)}
    # the last point is the final policy scored by the evaluator on the same plan (seeds 5000+)
    report = evaluate(EvalSettings(env_id=toy_env_id, policy=str(out / "final"), episodes=6, seed=5000,
                                   progress_bar=False))
    assert rows[-1]["successes"] == sum(r.success for r in report.records)
    assert rows[-1]["success_rate"] == pytest.approx(rows[-1]["successes"] / 6)


def test_a_resumed_run_keeps_the_rows_up_to_its_checkpoint(settings, tmp_path):
    out = tmp_path / "run"
    train(settings(out, timesteps=256))
    rows = read_curve_rows(out / "curves.csv")
    assert [r["timesteps"] for r in rows] == [0, 256]
    # a row written after the checkpoint (a run that went on past it and was killed) is dropped
    write_curve_rows(out / "curves.csv", rows + [{**rows[-1], "timesteps": 384, "success_rate": 1.0,
                                                  "successes": 6}])
    train(settings(out, timesteps=512, resume=out / "checkpoints" / "step_256"))
    assert [r["timesteps"] for r in read_curve_rows(out / "curves.csv")] == [0, 256, 512]


def test_resuming_under_another_route_is_refused_before_anything_is_written(settings, tmp_path):
    out = tmp_path / "run"
    train(settings(out, timesteps=256))
    before = sorted(p.name for p in out.iterdir())
    s = settings(out, timesteps=512, resume=out)
    s.curve = CurveSettings(route="other", every=256, episodes=6)
    with pytest.raises(ValueError, match="route 'toy_route' seed 3, not of route 'other'"):
        train(s)
    assert sorted(p.name for p in out.iterdir()) == before


def rows_of(route: str, seed: int, rates: list[float]) -> list[dict]:
    return [{"route": route, "seed": seed, "timesteps": 100 * i, "success_rate": r, "goals": "train",
             "perception": "detector", "episodes": 50, "successes": round(50 * r)} for i, r in enumerate(rates)]


def test_curves_gathers_seeds_into_one_file_and_a_band(tmp_path, capsys):
    runs = []
    for seed, rates in ((0, [0.0, 0.2, 0.6]), (1, [0.0, 0.4, 0.8]), (2, [0.0, 0.3, 0.7])):
        runs.append(tmp_path / f"s{seed}")
        runs[-1].mkdir()
        write_curve_rows(runs[-1] / "curves.csv", rows_of("ppo_scratch", seed, rates))
    assert main(["curves", *map(str, runs), "--out", str(tmp_path / "policy")]) == 0
    assert "ppo_scratch: 3 seed(s), at 200 steps 70.0% (min 60.0%, max 80.0%)" in capsys.readouterr().out
    rows = read_curve_rows(tmp_path / "policy" / "curves.csv")
    assert len(rows) == 9 and tuple(rows[0]) == CURVE_COLUMNS
    band = curve_bands(rows)["ppo_scratch"]
    assert band[1] == pytest.approx((100, 0.3, 0.2, 0.4, 3))
    assert (tmp_path / "policy" / "curves.png").read_bytes()[:4] == b"\x89PNG"
    with pytest.raises(ValueError, match="route 'ppo_scratch' seed 0 is in both"):
        collect_curves([runs[0], runs[0]], tmp_path / "again")
    with pytest.raises(FileNotFoundError, match="no curves.csv in"):
        collect_curves([tmp_path / "policy" / "missing"], tmp_path / "again")


def test_a_curves_file_with_other_columns_is_named(tmp_path):
    bad = tmp_path / "curves.csv"
    bad.write_text("route,seed,step\nx,0,1\n")
    with pytest.raises(ValueError, match="curves.csv has columns"):
        read_curve_rows(bad)


@pytest.mark.parametrize("bad, match", [({"every": 0}, "every"), ({"episodes": 1.5}, "episodes"),
                                        ({"route": "a,b"}, "route")])
def test_bad_curve_settings_are_named(bad, match):
    with pytest.raises(ValueError, match=match):
        CurveSettings(**bad)
