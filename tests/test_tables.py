"""Generated results tables: the docs and cards match their raw files, and a drift is caught."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import pytest

from openad_gym.agents import tables
from openad_gym.cli import main
from openad_gym.envs.config import CONTROL_MODES, EnvConfig
from openad_gym.envs.sampler import RESET_OPTIONS

REPO = Path(__file__).resolve().parents[1]


def _summary(goals: str, rates: dict[str, tuple[int, int]]) -> dict:
    groups = [{"perception": p, "group": "overall", "key": "all", "n": n, "successes": k, "rate": k / n,
               "ci_low": k / n - 0.1, "ci_high": k / n + 0.1, "mean_length": 12.5} for p, (k, n) in rates.items()]
    return {"meta": {"goals": goals, "seed": 1000, "perceptions": list(rates)}, "groups": groups}


def _write(path: Path, data: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))
    return path


def test_the_repos_docs_and_cards_match_their_files():
    assert tables.sync_docs(check=True) == []
    for folder in sorted((REPO / "assets" / "policies").iterdir()):
        assert tables.sync_card(folder, check=True) == [], folder


def test_a_row_reads_its_summary_and_a_missing_perception_says_so(tmp_path):
    _write(tmp_path / "a" / "summary.json", _summary("synonyms", {"detector": (30, 40)}))
    text = tables.policy_table([tables.PolicyRow("P", "a/summary.json")], tmp_path)
    row = text.splitlines()[2]
    assert row.startswith("| P | OpenAD synonyms | 75.0% [65.0, 85.0] | not run | 40 | 1000 |")
    with pytest.raises(FileNotFoundError, match="b/summary.json does not exist"):
        tables.policy_table([tables.PolicyRow("P", "b/summary.json")], tmp_path)


def _stage(rows: dict[str, tuple[float, float]], commit: str, decomposition: dict | None = None) -> dict:
    out = {"rows": [{"perception": p, "native_success": a, "mesh_success": b, "difference_points": round(b - a, 1)}
                    for p, (a, b) in rows.items()], "provenance": {"commit": commit}}
    return out if decomposition is None else {**out, "decomposition": decomposition}


def test_the_object_routes_table_reads_the_default_and_each_route_and_refuses_unrecorded_settings(tmp_path):
    settings = {"threshold": 0.02, "max_convex_hull": -1, "resolution": 1000, "mcts_iterations": 60, "seed": 0,
                "preprocess": "off"}
    base = tmp_path / "rt"
    current = {"defaults": settings, "objects": {}}
    _write(base / "touch.json", _stage({"detector": (72.0, 70.0), "oracle": (73.0, 72.5)}, "a" * 40, current))
    _write(base / "grasp.json", _stage({"detector": (68.0, 66.0), "oracle": (75.5, 74.0)}, "a" * 40, current))
    _write(base / "routes" / "old" / "grasp.json", _stage({"oracle": (75.5, 67.0)}, "b" * 40))
    _write(base / "routes" / "old" / "route.json", {"decomposition": {**settings, "max_convex_hull": 16}, "route": "r",
                                                    "why_it_lost": "merged pieces"})
    _write(base / "pieces.json", {"rows": [{"category": "Bag", "outside_2mm_percent": 0.3},
                                           {"category": "Microwave", "outside_2mm_percent": 1.5}]})
    lines = tables.object_routes_table(tmp_path, "rt").splitlines()
    assert lines[2] == ("| **threshold 0.02, no piece limit, remeshing off** (the default) | `aaaaaaa` | Microwave 1.5% "
                        "| 72.0 vs 70.0 (-2.0) | 73.0 vs 72.5 (-0.5) | 68.0 vs 66.0 (-2.0) | 75.5 vs 74.0 (-1.5) | |")
    assert lines[3] == ("| threshold 0.02, at most 16 pieces (merged), remeshing off (`routes/old/`) | `bbbbbbb` | not measured "
                        "| not measured | not measured | not measured | 75.5 vs 67.0 (-8.5) | merged pieces |")
    _write(base / "grasp.json", _stage({"oracle": (75.5, 74.0)}, "a" * 40))  # measured without a record
    with pytest.raises(ValueError, match="must record the same decomposition settings"):
        tables.object_routes_table(tmp_path, "rt")


def test_the_object_roundtrip_table_adds_the_all_category_rows_when_they_were_run(tmp_path):
    row = {"env": "OpenADTouch-v0", "perception": "oracle", "episodes": 200, "native_success": 73.0, "mesh_success": 70.0,
           "difference_points": -3.0, "both": 136, "native_only": 10, "mesh_only": 4, "neither": 50}
    for stage in ("touch", "grasp"):
        _write(tmp_path / "rt" / f"{stage}.json", {"rows": [row]})
    _write(tmp_path / "reset.json", {"env": "OpenADTouch-v0", "resets": 200, "procedural_reset_ms_median": 50.0,
                                     "mesh_reset_ms_median": 70.0, "x_procedural": 1.4})
    lines = tables.object_roundtrip_table(tmp_path, "rt", "reset.json").splitlines()
    assert len(lines) == 2 + 2 + 1 and "all" not in "".join(lines[2:])
    _write(tmp_path / "rt" / "touch_all.json", {"rows": [{**row, "native_success": 60.0, "difference_points": 10.0}],
                                                "categories": ["Bed"] * 23})
    lines = tables.object_roundtrip_table(tmp_path, "rt", "reset.json").splitlines()
    assert lines[4] == ("| `OpenADTouch-v0` scripted | all 23 | oracle | 200 | 60.0% | 70.0% | +10.0 points "
                        "| 136 / 10 / 4 / 50 |")
    assert lines[-1] == "| `OpenADTouch-v0` reset, median of 200 | tabletop | oracle | | 50 ms | 70 ms | 1.40x | |"


def test_a_doc_table_is_rewritten_from_its_file_and_then_checks_clean(tmp_path, monkeypatch):
    _write(tmp_path / "r" / "summary.json", _summary("train", {"detector": (10, 20), "oracle": (15, 20)}))
    doc = tmp_path / "doc.md"
    doc.write_text("intro\n<!-- generated: t -->\n| stale |\n<!-- end generated: t -->\noutro\n")
    monkeypatch.setattr(tables, "TABLES", {"t": lambda root: tables.policy_table([tables.PolicyRow("X", "r/summary.json")], root)})
    monkeypatch.setattr(tables, "DOC_TABLES", {"doc.md": ("t",)})
    assert tables.sync_docs(check=True, root=tmp_path) == ["doc.md: t"]
    assert "| stale |" in doc.read_text()  # --check writes nothing
    assert tables.sync_docs(check=False, root=tmp_path) == ["doc.md: t"]
    text = doc.read_text()
    assert "| X | training words | 50.0% [40.0, 60.0] | 75.0% [65.0, 85.0] | 20 | 1000 |" in text
    assert text.startswith("intro\n") and text.endswith("outro\n")
    assert tables.sync_docs(check=True, root=tmp_path) == []
    _write(tmp_path / "r" / "summary.json", _summary("train", {"detector": (11, 20), "oracle": (15, 20)}))
    assert tables.sync_docs(check=True, root=tmp_path) == ["doc.md: t"]  # the file moved on: the text is stale


def test_a_doc_without_its_markers_is_refused_by_name():
    with pytest.raises(ValueError, match=r"docs/x.md needs exactly one block <!-- generated: headline -->"):
        tables.replace_block("no markers here", "headline", "body", "docs/x.md")
    twice = "<!-- generated: a -->\n<!-- end generated: a -->\n" * 2
    with pytest.raises(ValueError, match="exactly one block"):
        tables.replace_block(twice, "a", "body", "doc")


def _policy_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "policy"
    shutil.copytree(REPO / "assets" / "policies" / "OpenADTouch-v0", folder,
                    ignore=shutil.ignore_patterns("model.zip", "routes", "*.png"))
    return folder


def test_a_policy_card_and_its_policy_json_follow_the_folders_evaluations(tmp_path, capsys):
    folder = _policy_folder(tmp_path)
    assert main(["policy", "card", str(folder), "--check"]) == 0
    _write(folder / "eval" / "train" / "summary.json", _summary("train", {"detector": (1, 2)}))
    assert main(["policy", "card", str(folder), "--check"]) == 1
    err = capsys.readouterr().err
    assert f"{folder}/card.md: scores" in err and f"{folder}/policy.json: card.scores" in err
    assert main(["policy", "card", str(folder)]) == 0
    assert "| train | detector | 2 | 50.0% | [40.0, 60.0] | 12.5 |" in (folder / "card.md").read_text()
    meta = json.loads((folder / "policy.json").read_text())
    assert meta["card"]["scores"][0] == {"goals": "train", "perception": "detector", "n": 2, "successes": 1,
                                         "rate": 0.5, "ci_low": 0.4, "ci_high": 0.6}
    assert main(["policy", "card", str(folder), "--check"]) == 0


def test_a_policy_folder_without_evaluations_is_named(tmp_path, capsys):
    folder = _policy_folder(tmp_path)
    shutil.rmtree(folder / "eval")
    assert main(["policy", "card", str(folder), "--check"]) == 2
    assert f"policy folder {folder} has no eval/<goals>/summary.json" in capsys.readouterr().err


def test_the_env_reference_names_every_keyword_reset_option_and_control_mode():
    text = (REPO / "docs" / "envs.md").read_text()
    missing = [f.name for f in dataclasses.fields(EnvConfig) if f"`{f.name}`" not in text]
    missing += [o for o in (*RESET_OPTIONS, "scene") if f"`{o}`" not in text]
    missing += [m for m in CONTROL_MODES if f"`{m}`" not in text]
    assert missing == []


def test_the_readme_is_short_and_its_quickstart_has_two_commands():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    quick = text.split("## Quickstart", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    assert [line.split("#")[0].strip() for line in quick.strip().splitlines()] == [
        "bash scripts/demo.sh", "bash scripts/test.sh"]
    assert "bash scripts/test.sh" in (REPO / ".ci" / "run").read_text()


def test_speed_rows_without_provenance_are_left_out():
    row = {"env": "OpenADTouch-v0", "n_envs": 2, "n_steps": 1024, "scene_pool": None,
           "env_steps_per_s_with_resets": 270.0, "env_steps_per_s": 500.0, "learn_steps_per_s": 140.0,
           "learn_wall_steps_per_s": 139.0,
           "ms_per_step": {"env": 4.0, "wrappers": 1.0, "policy+buffer+callbacks": 1.0, "update": 0.8}}
    out = tables.speed_rows_table([row, {**row, "provenance": {"commit": "abcdef123"}}])
    assert out.count("| OpenADTouch-v0 |") == 1 and "| abcdef1 |" in out and "| off |" in out
    assert "| 270 (500) | - |" in out  # no reset timing in this row


def test_the_readmes_python_examples_run(capsys):
    text = (REPO / "README.md").read_text()
    blocks = [b.split("```", 1)[0] for b in text.split("```python\n")[1:]]
    assert len(blocks) == 2
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - our own README's examples
    assert "grab" in capsys.readouterr().out  # the first example prints the goal it drew
    assert namespace["env"].unwrapped.env_id == "OpenADGrasp-v0" and namespace["obs"] is not None
