"""bench/soak.py: the soak runs each env's registered defaults (Grasp's grasp primitive) and its
output says what it ran on (commit, package versions, the detector checkpoint's SHA-256)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import torch

from openad_gym.affordance.detector import default_checkpoint_path
from openad_gym.affordance.text import sha256_file
from openad_gym.envs.config import GRASP_PRIMITIVE

torch.set_num_threads(1)
SOAK = Path(__file__).resolve().parents[1] / "bench" / "soak.py"


def _soak_module():
    spec = importlib.util.spec_from_file_location("soak", SOAK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_soak_runs_the_registered_defaults():
    soak = _soak_module()
    result = soak.soak(40, warmup=20, configs=(("OpenADGrasp-v0", "oracle", "state"),
                                               ("OpenADTouch-v0", "oracle", "state")), progress=False)
    assert result["steps"] == 40 and result["exceptions"] == 0 and result["failed_resets"] == 0
    assert result["control_modes"] == {"OpenADGrasp-v0": GRASP_PRIMITIVE, "OpenADTouch-v0": "pd_ee_delta_pos"}
    assert result["registered_defaults"]["OpenADGrasp-v0"]["control_mode"] == GRASP_PRIMITIVE


def test_soak_records_its_provenance():
    meta = _soak_module().provenance()
    assert len(meta["commit"]) == 40 and isinstance(meta["uncommitted"], list)
    assert meta["versions"]["mujoco"] == mujoco.__version__
    assert meta["checkpoint"]["sha256"] == sha256_file(default_checkpoint_path())
    assert meta["command"] and meta["time"]
