"""A saved policy on disk: a folder with the SB3 model, its ``VecNormalize`` statistics and a card.

Layout of a policy folder (what training writes for checkpoints, the best and the final model,
and what ``assets/policies/<env id>/`` ships)::

    model.zip          the SB3 model (algorithm, network weights, spaces)
    vecnormalize.pkl   the observation / reward normalisation statistics (absent if not used)
    policy.json        env id, algo, env keywords, timesteps trained, and any scores

Folders are written to a temporary sibling and moved into place, so a reader never sees half of one.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import tempfile
from pathlib import Path
from typing import Any

MODEL_FILE = "model.zip"
VECNORM_FILE = "vecnormalize.pkl"
META_FILE = "policy.json"


def write_json_atomic(path: Path | str, data: Any) -> Path:
    """Write ``data`` as indented JSON to ``path`` through a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=2, default=_json_default)
        f.write("\n")
    os.replace(tmp, path)
    return path


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def save_policy(model: Any, vecnorm: Any | None, directory: Path | str, meta: dict[str, Any]) -> Path:
    """Save ``model`` (+ normalisation stats and ``meta``) as a policy folder, atomically."""
    directory = Path(directory)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=directory.parent, prefix=f".{directory.name}.", suffix=".tmp"))
    try:
        model.save(tmp / MODEL_FILE)
        if vecnorm is not None:
            vecnorm.save(tmp / VECNORM_FILE)
        full_meta = {"num_timesteps": int(model.num_timesteps), **meta}
        write_json_atomic(tmp / META_FILE, full_meta)
        old = None
        if directory.exists():
            old = directory.with_name(f".{directory.name}.old{os.getpid()}")
            os.replace(directory, old)
        os.replace(tmp, directory)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return directory


def resolve_policy_dir(path: Path | str) -> Path:
    """The policy folder for ``path``: the folder itself, or the folder of a ``model.zip``."""
    path = Path(path)
    if path.is_file() and path.suffix == ".zip":
        return path.parent
    if path.is_dir():
        if not (path / MODEL_FILE).is_file():
            raise FileNotFoundError(f"policy folder {path} has no {MODEL_FILE}")
        return path
    raise FileNotFoundError(f"policy not found: {path} (expected a policy folder or a {MODEL_FILE})")


def read_meta(directory: Path | str) -> dict[str, Any]:
    """The ``policy.json`` of a policy folder (empty if it has none)."""
    path = Path(directory) / META_FILE
    if not path.is_file():
        return {}
    with open(path) as f:
        return json.load(f)


def load_vecnormalize(directory: Path | str) -> Any | None:
    """The saved ``VecNormalize`` of a policy folder, frozen for evaluation (None if there is none)."""
    path = Path(directory) / VECNORM_FILE
    if not path.is_file():
        return None
    with open(path, "rb") as f:
        vecnorm = pickle.load(f)
    vecnorm.training = False
    vecnorm.norm_reward = False
    return vecnorm
