"""bench/speed_table.py: docs/training_speed.md's table is what bench/results/bench_train_loop.jsonl gives."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))
import speed_table  # noqa: E402


def test_the_doc_table_is_current():
    res = subprocess.run([sys.executable, str(REPO / "bench" / "speed_table.py"), "--check"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_rows_without_provenance_are_left_out_and_a_stale_table_is_found():
    row = {"env": "OpenADTouch-v0", "n_envs": 2, "n_steps": 1024, "scene_pool": None,
           "env_steps_per_s_with_resets": 270.0, "env_steps_per_s": 500.0, "learn_steps_per_s": 140.0, "learn_wall_steps_per_s": 139.0,
           "ms_per_step": {"env": 4.0, "wrappers": 1.0, "policy+buffer+callbacks": 1.0, "update": 0.8}}
    doc = f"intro\n{speed_table.BEGIN}\nold\n{speed_table.END}\nrest\n"
    out = speed_table.render(doc, [row, {**row, "provenance": {"commit": "abcdef123"}}])
    assert out.count("| OpenADTouch-v0 |") == 1 and "| abcdef1 |" in out and "| off |" in out
    assert "| 270 (500) | - |" in out  # no reset timing in this row
    assert out.startswith("intro\n") and out.endswith("rest\n") and "old" not in out
    with pytest.raises(ValueError, match="no table markers"):
        speed_table.render("no markers", [row])
