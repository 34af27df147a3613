"""Same seeds, same episodes: the envs replay the recorded fingerprints (tests/episode_record.py).

Recorded before the env pipeline was split into parts; a change meant to keep behaviour keeps
them. A change meant to alter episodes re-records on purpose (``python tests/episode_record.py``)
and says why in its commit.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from episode_record import RECORD, play

RECORDS = json.loads(RECORD.read_text())


@pytest.mark.parametrize("rec", RECORDS, ids=[f"{r['env_id']}-{r['kwargs']['perception']}-"
                                              f"{r['kwargs']['obs_mode']}-s{r['seed']}" for r in RECORDS])
def test_replay_matches_the_record(rec):
    got = play(rec["env_id"], rec["kwargs"], rec["seed"], steps=len(rec["steps"]))
    assert got["draw"] == rec["draw"]
    _close(got["reset"], rec["reset"], "reset")
    assert len(got["steps"]) == len(rec["steps"])
    for i, (g, r) in enumerate(zip(got["steps"], rec["steps"])):
        assert (g["terminated"], g["truncated"], g["success"]) == (r["terminated"], r["truncated"], r["success"]), i
        assert g["reward"] == pytest.approx(r["reward"], rel=1e-6, abs=1e-7), f"step {i} reward"
        _close(g["obs"], r["obs"], f"step {i}")


def _close(got: dict, rec: dict, where: str) -> None:
    assert sorted(got) == sorted(rec), where
    for key in rec:
        np.testing.assert_allclose(got[key][0], rec[key][0], rtol=1e-6, atol=1e-6, err_msg=f"{where} {key} sum")
        np.testing.assert_allclose(got[key][1], rec[key][1], rtol=1e-6, atol=1e-6, err_msg=f"{where} {key} |sum|")
        np.testing.assert_allclose(got[key][2], rec[key][2], rtol=1e-6, atol=1e-6, err_msg=f"{where} {key} head")
