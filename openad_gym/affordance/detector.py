"""The inference API: free-text affordance scores for any point cloud.

    det = AffordanceDetector.load("default")          # or a checkpoint path
    probs = det.predict(points, ["grasp", "pour"])    # (N, 2) probabilities, rows sum to 1

Points may be in any frame and at any scale and count: each cloud is centred on its mean and
scaled into the unit sphere (as OpenAD's loader does), reduced to the model's point count by
deterministic farthest point sampling (or tiled up when smaller), scored, and the scores are
copied back to every input point from its nearest sampled point.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from scipy.spatial import cKDTree

from openad_gym.affordance.checkpoint import model_from_checkpoint, read_checkpoint
from openad_gym.affordance.model import OpenADModel
from openad_gym.affordance.pointops import farthest_point_sample
from openad_gym.affordance.text import TextEncoder, check_phrases, shared_text_encoder
from openad_gym.vocabulary import TRAIN_LABELS

MIN_POINTS = 16
DEFAULT_NAME = "detector.pt"
TRAIN_COMMAND = (
    "openad-gym data build --out data/procedural && "
    "openad-gym detector train --data data/procedural --task partial_view --backbone fast "
    "--text-encoder minilm --out runs/detector && "
    "cp runs/detector/best.pt assets/detector/detector.pt"
)


def default_checkpoint_path() -> Path:
    """Where the shipped checkpoint lives: ``openad_gym/assets/detector/detector.pt``."""
    import openad_gym.assets

    return Path(openad_gym.assets.__file__).resolve().parent / "detector" / DEFAULT_NAME


def check_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    """``points`` as a finite float32 (N, 3) array with N >= 16, or a ValueError saying why not."""
    arr = np.asarray(points)
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
        raise ValueError(f"{name} must be a numeric (N, 3) array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if arr.shape[0] < MIN_POINTS:
        raise ValueError(f"{name} has {arr.shape[0]} points; the detector needs at least {MIN_POINTS}")
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).any(1).sum())
        raise ValueError(f"{name} holds {bad} points with NaN or infinite coordinates")
    return arr.astype(np.float32, copy=False)


def normalize_cloud(points: np.ndarray) -> np.ndarray:
    """Centre on the mean and scale so the farthest point lies on the unit sphere."""
    centred = points - points.mean(0, keepdims=True)
    radius = float(np.sqrt((centred ** 2).sum(1)).max())
    if radius <= 0:
        raise ValueError("all points coincide; the cloud has no extent")
    return (centred / radius).astype(np.float32)


def resample(points: np.ndarray, n: int) -> np.ndarray:
    """Indices of ``n`` points of a cloud: farthest point sampling when larger, tiling when smaller."""
    count = len(points)
    if count == n:
        return np.arange(n)
    if count < n:
        return np.resize(np.arange(count), n)
    return farthest_point_sample(torch.from_numpy(points)[None], n)[0].numpy()


class AffordanceDetector:
    """A trained OpenAD model with its frozen text encoder, ready to score point clouds."""

    def __init__(self, model: OpenADModel, text_encoder: TextEncoder | None,
                 labels: Sequence[str] = TRAIN_LABELS, meta: dict | None = None,
                 device: str | torch.device = "cpu") -> None:
        cfg = model.cfg
        if cfg.head != "linear":
            if text_encoder is None:
                raise ValueError(f"a {cfg.head} model needs a text encoder")
            if text_encoder.name != cfg.text_encoder or text_encoder.dim != cfg.text_dim:
                raise ValueError(
                    f"the model was trained with text encoder {cfg.text_encoder!r} (D={cfg.text_dim}), "
                    f"got {text_encoder.name!r} (D={text_encoder.dim})"
                )
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()
        self.text_encoder = text_encoder
        self.labels = tuple(labels)
        self.meta = dict(meta or {})
        self._label_cache: dict[tuple[str, ...], torch.Tensor] = {}

    # construction ---------------------------------------------------------------------------
    @classmethod
    def from_model(cls, model: OpenADModel, text_encoder: TextEncoder | None,
                   labels: Sequence[str] = TRAIN_LABELS, device: str | torch.device = "cpu") -> "AffordanceDetector":
        """Wrap an in-memory model (tests, training loops)."""
        return cls(model, text_encoder, labels, device=device)

    @classmethod
    def load(cls, path: str | os.PathLike = "default", text_encoder: TextEncoder | None = None,
             device: str | torch.device = "cpu") -> "AffordanceDetector":
        """Load a checkpoint file, or the shipped one with ``"default"``.

        ``text_encoder`` overrides the encoder named in the checkpoint (it must match it);
        by default that encoder is loaded from its usual place (see :mod:`text`).
        """
        if str(path) == "default":
            path = default_checkpoint_path()
            if not path.is_file():
                raise FileNotFoundError(
                    f"no shipped detector checkpoint at {path}; make one with: {TRAIN_COMMAND}"
                )
        data = read_checkpoint(path)
        model = model_from_checkpoint(data, path)
        cfg = model.cfg
        if text_encoder is None and cfg.head != "linear":
            saved = (data.get("meta") or {}).get("text_encoder_path")
            text_encoder = shared_text_encoder(cfg.text_encoder, saved if saved and Path(saved).is_dir() else None)
        if text_encoder is not None and (text_encoder.name != cfg.text_encoder or text_encoder.dim != cfg.text_dim):
            raise ValueError(
                f"checkpoint {path} was trained with text encoder {cfg.text_encoder!r} (D={cfg.text_dim}); "
                f"the given encoder is {text_encoder.name!r} (D={text_encoder.dim})"
            )
        return cls(model, text_encoder, data["labels"], data.get("meta"), device)

    # inference ------------------------------------------------------------------------------
    def label_embeddings(self, labels: Sequence[str]) -> torch.Tensor:
        """(m, D) embeddings of ``labels`` on the model's device (cached per label list)."""
        key = tuple(check_phrases(list(labels)))
        if key not in self._label_cache:
            self._label_cache[key] = self.text_encoder.encode(list(key)).to(self.device)
        return self._label_cache[key]

    def _linear_columns(self, labels: Sequence[str]) -> list[int]:
        labels = check_phrases(list(labels))
        unknown = [l for l in labels if l not in self.labels]
        if unknown:
            raise ValueError(f"the closed-set linear model knows only {self.labels}; got {unknown}")
        return [self.labels.index(l) for l in labels]

    @torch.no_grad()
    def _scores(self, clouds: list[np.ndarray], labels: Sequence[str], batch_size: int) -> list[np.ndarray]:
        n = self.model.cfg.npoints
        prepared = [normalize_cloud(c) for c in clouds]
        picks = [resample(c, n) for c in prepared]
        if self.model.cfg.head == "linear":
            cols, text = self._linear_columns(labels), None
        else:
            cols, text = None, self.label_embeddings(labels)
        out: list[np.ndarray] = []
        for start in range(0, len(prepared), batch_size):
            chunk = range(start, min(start + batch_size, len(prepared)))
            xyz = torch.from_numpy(np.stack([prepared[i][picks[i]] for i in chunk])).to(self.device)
            logits = self.model(xyz, text)
            if cols is not None:
                logits = logits[:, cols]
            probs = torch.softmax(logits.float(), dim=1).transpose(1, 2).cpu().numpy()  # (b, n, m)
            for j, i in enumerate(chunk):
                cloud, pick = prepared[i], picks[i]
                if len(cloud) == n and np.array_equal(pick, np.arange(n)):
                    out.append(probs[j])
                elif len(cloud) < n:
                    out.append(probs[j][: len(cloud)])  # tiling keeps the first copy in order
                else:
                    _, nearest = cKDTree(cloud[pick]).query(cloud, k=1)
                    out.append(probs[j][nearest])
        return out

    def predict(self, points: np.ndarray | Sequence[np.ndarray], labels: Sequence[str],
                batch_size: int = 16) -> np.ndarray | list[np.ndarray]:
        """Per-point probabilities over ``labels`` (softmax across the list).

        ``points``: one (N, 3) cloud -> (N, m) array; a (B, N, 3) array -> (B, N, m) array;
        a list of (N_i, 3) clouds -> a list of (N_i, m) arrays.
        """
        labels = check_phrases(list(labels))
        if isinstance(points, (list, tuple)):
            if not points:
                raise ValueError("empty batch: give at least one point cloud")
            clouds = [check_points(p, f"points[{i}]") for i, p in enumerate(points)]
            return self._scores(clouds, labels, batch_size)
        arr = np.asarray(points)
        if arr.ndim == 3:
            clouds = [check_points(p, f"points[{i}]") for i, p in enumerate(arr)]
            return np.stack(self._scores(clouds, labels, batch_size))
        return self._scores([check_points(arr)], labels, batch_size)[0]

    def segment(self, points: np.ndarray, labels: Sequence[str]) -> np.ndarray:
        """(N,) index into ``labels`` of the most likely label of each point."""
        return self.predict(points, labels).argmax(1)
