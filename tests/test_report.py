"""Wilson intervals against hand-computed values; grouping; report files."""

import csv
import json

import pytest

from openad_gym.agents.report import EpisodeRecord, format_table, summarize, wilson_interval, write_report


@pytest.mark.parametrize("k,n,lo,hi", [
    # by hand: p=k/n, c=(p+z^2/2n)/(1+z^2/n), h=z/(1+z^2/n)*sqrt(p(1-p)/n+z^2/4n^2), z=1.96
    (8, 10, 0.4902, 0.9433),
    (0, 10, 0.0, 0.2775),
    (10, 10, 0.7225, 1.0),
    (50, 100, 0.4038, 0.5962),
    (1, 1, 0.2065, 1.0),
])
def test_wilson_matches_hand_computed_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=1e-4)
    assert b == pytest.approx(hi, abs=1e-4)


def test_wilson_rejects_impossible_counts():
    with pytest.raises(ValueError, match="successes=11"):
        wilson_interval(11, 10)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def _rec(i, goal, seen, cat, success, perception="detector"):
    return EpisodeRecord(i, i, "p", perception, goal, goal if seen else "grasp", seen, cat, success, 10 + i, float(i))


def test_summary_groups_by_goal_category_and_seen():
    recs = [_rec(0, "grasp", True, "Mug", True), _rec(1, "grasp", True, "Mug", False),
            _rec(2, "grab", False, "Knife", False), _rec(3, "grab", False, "Mug", False),
            _rec(4, "grasp", True, "Mug", True, perception="oracle")]
    rows = {(r.perception, r.group, r.key): r for r in summarize(recs)}
    assert rows[("detector", "overall", "all")].n == 4
    assert rows[("detector", "overall", "all")].successes == 1
    assert rows[("detector", "goal", "grasp")].rate == 0.5
    assert rows[("detector", "seen", "unseen")].rate == 0.0
    assert rows[("detector", "category", "Mug")].n == 3
    assert rows[("detector", "category", "Mug")].mean_length == pytest.approx((10 + 11 + 13) / 3)
    assert rows[("oracle", "overall", "all")].rate == 1.0
    assert "oracle" in format_table(list(rows.values()))


def test_write_report_writes_json_csv_and_chart(tmp_path):
    recs = [_rec(i, g, g == "grasp", "Mug", i % 2 == 0) for i, g in enumerate(["grasp", "grab"] * 3)]
    paths = write_report(recs, tmp_path / "rep", {"x": 1})
    data = json.loads(paths["json"].read_text())
    assert data["meta"] == {"x": 1} and len(data["episodes"]) == 6
    rows = list(csv.DictReader(paths["csv"].open()))
    grasp = next(r for r in rows if r["group"] == "goal" and r["key"] == "grasp")
    assert int(grasp["n"]) == 3 and int(grasp["successes"]) == 3
    assert paths["chart"].read_bytes()[:4] == b"\x89PNG"
    assert not list((tmp_path / "rep").glob(".*tmp"))  # no temp files left behind


def test_interval_contains_the_rate_and_all_zero_charts_draw(tmp_path):
    from openad_gym.agents.report import plot_success

    for k, n in [(0, 7), (0, 100), (3, 3), (1, 3)]:
        lo, hi = wilson_interval(k, n)
        assert lo <= k / n <= hi
    recs = [_rec(i, "grasp", True, "Mug", False) for i in range(7)]
    assert plot_success(summarize(recs), tmp_path / "c.png").is_file()


def test_report_files_are_mode_0644_under_a_private_umask(tmp_path):
    import os
    import stat

    recs = [_rec(i, "grasp", True, "Mug", i % 2 == 0) for i in range(4)]
    old = os.umask(0o077)
    try:
        paths = write_report(recs, tmp_path / "rep", {"x": 1})
    finally:
        os.umask(old)
    assert set(paths) == {"json", "csv", "episodes_csv", "chart"}
    for path in paths.values():
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, path


def test_a_phrase_of_two_affordances_gets_a_row_for_each(tmp_path):
    recs = [EpisodeRecord(i, i, "p", "oracle", "grasp", aff, aff == "grasp", "Mug", ok, 10, 0.0)
            for i, (aff, ok) in enumerate([("grasp", True), ("grasp", True), ("pourable", False)])]
    rows = [r for r in summarize(recs) if r.group == "goal"]
    assert [(r.key, r.affordance, r.n, r.successes) for r in rows] == [("grasp", "grasp", 2, 2),
                                                                       ("grasp", "pourable", 1, 0)]
    paths = write_report(recs, tmp_path / "rep")
    goal_rows = [r for r in csv.DictReader(paths["csv"].open()) if r["group"] == "goal"]
    assert [(r["key"], r["affordance"], r["n"]) for r in goal_rows] == [("grasp", "grasp", "2"),
                                                                        ("grasp", "pourable", "1")]


def test_partial_report_says_so(tmp_path):
    recs = [_rec(i, "grasp", True, "Mug", i % 2 == 0) for i in range(3)]
    whole = json.loads(write_report(recs, tmp_path / "whole")["json"].read_text())
    assert whole["partial"] is False and whole["episodes_done"] == 3 and "note" not in whole
    part = json.loads(write_report(recs, tmp_path / "part", {"x": 1}, planned=10)["json"].read_text())
    assert part["partial"] is True and (part["episodes_done"], part["episodes_planned"]) == (3, 10)
    assert part["note"].startswith("PARTIAL REPORT") and "after 3 of 10 episodes" in part["note"]
    assert part["meta"] == {"x": 1} and len(part["episodes"]) == 3
