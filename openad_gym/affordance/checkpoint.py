"""Detector checkpoint files: written atomically, read back with clear errors.

A checkpoint is a ``torch.save`` dict with ``format``, ``version``, ``model_config`` (a
:class:`ModelConfig` as a dict), ``state_dict``, ``labels`` (the training class names) and
``meta`` (free-form: metrics, command, data). Training checkpoints also carry optimizer,
scheduler, epoch and RNG state for ``--resume``. Only tensors and plain Python values are stored,
so files load with ``weights_only=True``.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from openad_gym.atomic import atomic_path
from openad_gym.affordance.model import ModelConfig, OpenADModel

FORMAT = "openad-gym-detector"
VERSION = 1


def save_checkpoint(path: str | os.PathLike, payload: dict) -> Path:
    """Write ``payload`` (with format/version added) to ``path`` atomically; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"format": FORMAT, "version": VERSION, **payload}
    with atomic_path(path, fsync=True) as tmp:
        torch.save(data, tmp)
    return path


def read_checkpoint(path: str | os.PathLike) -> dict:
    """Load and check a checkpoint dict; FileNotFoundError / ValueError naming what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no detector checkpoint at {path}")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - torch raises many kinds for a damaged file
        raise ValueError(f"checkpoint {path} is truncated or corrupt ({type(err).__name__}: {err})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not an openad-gym detector checkpoint")
    if data.get("version") != VERSION:
        raise ValueError(f"checkpoint {path} has version {data.get('version')}, this code reads {VERSION}")
    for key in ("model_config", "state_dict", "labels"):
        if key not in data:
            raise ValueError(f"checkpoint {path} lacks {key!r}")
    return data


def model_from_checkpoint(data: dict, path: str | os.PathLike = "checkpoint") -> OpenADModel:
    """Rebuild the model stored in a checkpoint dict; mismatched weights give a ValueError."""
    try:
        cfg = ModelConfig(**data["model_config"])
    except TypeError as err:
        raise ValueError(f"checkpoint {path}: bad model_config ({err})") from None
    model = OpenADModel(cfg)
    try:
        model.load_state_dict(data["state_dict"])
    except RuntimeError as err:
        raise ValueError(f"checkpoint {path}: weights do not match its config {cfg}: {err}") from None
    return model.eval()
