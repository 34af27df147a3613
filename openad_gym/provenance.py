"""What a result was measured on: the command, the commit, the package versions, the detector checkpoint.

Every raw result file (evaluation reports, benches, soak runs) records :func:`provenance` so a
number can be traced to the code and the checkpoint that gave it.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("openad-gym", "gymnasium", "mujoco", "mink", "daqp", "numpy", "torch", "transformers",
            "stable-baselines3")


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=REPO, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.rstrip() if out.returncode == 0 else None


def provenance(checkpoint: Path | str | None = None, files: dict[str, Path | str] | None = None) -> dict[str, Any]:
    """The command, commit (with the files then uncommitted: [] when clean, None outside git),
    package versions, machine, time, and the SHA-256 of the detector ``checkpoint`` (default: the
    shipped one) and of each of ``files`` (name -> path; a missing file gets None)."""
    import torch

    from openad_gym.affordance.detector import default_checkpoint_path
    from openad_gym.affordance.text import sha256_file

    def digest(path: Path | str | None) -> dict[str, Any]:
        p = Path(path) if path is not None else None
        shown = None if p is None else str(p.resolve().relative_to(REPO) if p.resolve().is_relative_to(REPO) else p)
        return {"path": shown, "sha256": sha256_file(p) if p is not None and p.is_file() else None}

    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    status = _git("status", "--porcelain")
    return {
        "command": " ".join([Path(sys.executable).name] + sys.argv),
        "commit": _git("rev-parse", "HEAD"),
        "uncommitted": None if status is None else [line[3:] for line in status.splitlines()],
        "versions": {"python": platform.python_version(), **versions},
        "checkpoint": digest(checkpoint if checkpoint is not None else default_checkpoint_path()),
        "files": {name: digest(path) for name, path in (files or {}).items()},
        "machine": {"cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads(),
                    "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS")},
        "time": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
