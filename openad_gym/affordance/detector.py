"""The inference API: free-text affordance scores for any point cloud.

    det = AffordanceDetector.load("default")          # or a checkpoint path
    probs = det.predict(points, ["grasp", "pour"])    # (N, 2) probabilities, rows sum to 1
    many = det.predict_many([a, b], [["grasp", "none"], ["pour", "none"]])  # one backbone pass, own labels

Points may be in any frame and at any scale and count: each cloud is centred on its mean and
scaled into the unit sphere (as OpenAD's loader does; before any cast to float32, so a float64
cloud far from the origin keeps its detail; the package's one normalisation,
:func:`~openad_gym.perception.sampling.cloud_frame`), reduced to the model's point count by
deterministic farthest point sampling (or tiled up when smaller), scored, and the scores are
copied back to every input point from its nearest sampled point. Stray points far from the
object (:func:`~openad_gym.perception.sampling.inlier_mask`) are left out of the centre, the
scale and the network's input, and get the scores of their nearest sampled point; a clean cloud
has none, and is normalised exactly as in training.

Labels are a list of phrases, or one str for one phrase (``"grasp"`` means ``["grasp"]``; a str
with a comma is an error, see :func:`~openad_gym.affordance.text.check_phrases`).

A process forked after torch ran multi-threaded (``gymnasium.make_vec(..., vectorization_mode=
"async")`` forks its workers after building one env in the parent) would hang in its first
parallel torch op, because OpenMP's thread pool does not survive ``fork``: forked children of a
process that imported this module run torch on one thread (:func:`_one_thread_after_fork`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from openad_gym.affordance.checkpoint import model_from_checkpoint, read_checkpoint
from openad_gym.affordance.model import OpenADModel
from openad_gym.affordance.pointops import farthest_point_sample
from openad_gym.affordance.text import LRUCache, TextEncoder, check_phrases, embed_labels, shared_text_encoder
from openad_gym.perception.sampling import cloud_frame, nearest_indices
from openad_gym.vocabulary import TRAIN_LABELS

MIN_POINTS = 16


def _one_thread_after_fork() -> None:
    """In a forked child: torch on one thread, so no op waits on the parent's OpenMP pool."""
    torch.set_num_threads(1)


os.register_at_fork(after_in_child=_one_thread_after_fork)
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


FLOAT32_MAX = float(np.finfo(np.float32).max)
LABEL_CACHE_SIZE = 1024
"""Label lists whose embeddings a detector keeps (least recently used dropped first)."""


def check_batch_size(batch_size: int) -> int:
    """``batch_size`` if it is an integer >= 1, else a ValueError naming it."""
    if isinstance(batch_size, bool) or not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
        raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
    return int(batch_size)


def _checked(points: np.ndarray, name: str) -> np.ndarray:
    """``points`` as a finite (N, 3) array within the float32 range, N >= 16, or a ValueError.

    A float32 cloud stays float32 (it is centred in float32, exactly as the training data were:
    subtracting nearby float32 values is exact, so it loses nothing it had); every other dtype
    becomes float64, so a float64 cloud far from the origin is centred before any cast.
    """
    arr = np.asarray(points)
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number) or np.iscomplexobj(arr):
        raise ValueError(f"{name} must be a numeric (N, 3) array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if arr.shape[0] < MIN_POINTS:
        raise ValueError(f"{name} has {arr.shape[0]} points; the detector needs at least {MIN_POINTS}")
    arr = arr.astype(np.float32 if arr.dtype == np.float32 else np.float64, copy=False)
    finite = np.isfinite(arr)
    if not finite.all():
        bad = int((~finite).any(1).sum())
        raise ValueError(f"{name} holds {bad} points with NaN or infinite coordinates")
    big = float(np.abs(arr).max())
    if big > FLOAT32_MAX:
        raise ValueError(f"{name} has a coordinate of magnitude {big:.3g}, beyond the float32 range "
                         f"(|x| <= {FLOAT32_MAX:.3g})")
    return arr


def check_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    """``points`` as a finite float32 (N, 3) array with N >= 16, or a ValueError saying why not.

    (The detector itself keeps float64 until the cloud is centred, so far-away clouds keep
    their detail; this returns float32 for callers that want the checked array.)
    """
    return _checked(points, name).astype(np.float32)


def resample(points: np.ndarray, n: int) -> np.ndarray:
    """Indices of ``n`` points of a cloud: farthest point sampling when larger, tiling when smaller."""
    count = len(points)
    if count == n:
        return np.arange(n)
    if count < n:
        return np.resize(np.arange(count), n)
    return farthest_point_sample(torch.from_numpy(np.ascontiguousarray(points, dtype=np.float32))[None], n)[0].numpy()


def _back_to_every_point(cloud: np.ndarray, pick: np.ndarray) -> np.ndarray:
    """For each point of ``cloud``, the position in ``pick`` whose score it gets: its own (first)
    copy when it was picked, else the nearest picked point."""
    pos = np.full(len(cloud), -1, dtype=np.int64)
    picked, first = np.unique(pick, return_index=True)
    pos[picked] = first
    rest = np.flatnonzero(pos < 0)
    if len(rest):
        pos[rest] = nearest_indices(cloud[pick], cloud[rest])
    return pos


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
        self._label_cache: LRUCache = LRUCache(LABEL_CACHE_SIZE)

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

    # inference ---------------------------------------------------------------------------
    def label_embeddings(self, labels: str | Sequence[str]) -> torch.Tensor:
        """(m, D) embeddings of ``labels`` on the model's device, cached per label list (the
        ``LABEL_CACHE_SIZE`` most recently used lists). A bare str is one phrase."""
        key = tuple(check_phrases(labels))
        emb = self._label_cache.get(key)
        if emb is None:
            emb = embed_labels(self.text_encoder, list(key), self.model.cfg.prompts).to(self.device)
            self._label_cache.put(key, emb)
        return emb

    def _linear_columns(self, labels: str | Sequence[str]) -> list[int]:
        labels = check_phrases(labels)
        unknown = [l for l in labels if l not in self.labels]
        if unknown:
            raise ValueError(f"the closed-set linear model knows only {self.labels}; got {unknown}")
        return [self.labels.index(l) for l in labels]

    def _head_input(self, labels: tuple[str, ...]) -> tuple[list[int] | None, torch.Tensor | None]:
        """What the head needs for ``labels``: the closed-set model's columns, or the embeddings."""
        if self.model.cfg.head == "linear":
            return self._linear_columns(list(labels)), None
        return None, self.label_embeddings(list(labels))

    @torch.no_grad()
    def _scores(self, clouds: list[np.ndarray], label_sets: list[tuple[str, ...]],
                batch_size: int) -> list[np.ndarray]:
        """Probabilities of each cloud over its own label set. The backbone runs once per chunk
        of ``batch_size`` clouds; the head then runs once per distinct label set in the chunk (all
        of it when they share one: the model's plain forward). Per cloud this is the same
        arithmetic as scoring it alone (tests/test_detector_batch.py checks it)."""
        n = self.model.cfg.npoints
        prepared, picks = [], []
        for cloud in clouds:  # float32 or float64 in, centred before any cast
            centre, scale, inliers = cloud_frame(cloud)
            prepared.append(((cloud - centre) / scale).astype(np.float32))
            core = np.flatnonzero(inliers)
            picks.append(core[resample(prepared[-1][core], n)])  # outliers never reach the network
        heads = {labels: self._head_input(labels) for labels in dict.fromkeys(label_sets)}
        out: list[np.ndarray] = []
        for start in range(0, len(prepared), batch_size):
            chunk = list(range(start, min(start + batch_size, len(prepared))))
            xyz = torch.from_numpy(np.stack([prepared[i][picks[i]] for i in chunk])).to(self.device)
            feats = self.model.backbone(xyz)
            groups: dict[tuple[str, ...], list[int]] = {}
            for j, i in enumerate(chunk):
                groups.setdefault(label_sets[i], []).append(j)
            probs: list[np.ndarray | None] = [None] * len(chunk)
            for labels, rows in groups.items():
                cols, text = heads[labels]
                logits = self.model.head_logits(feats if len(rows) == len(chunk) else feats[rows], text)
                if cols is not None:
                    logits = logits[:, cols]
                group = torch.softmax(logits.float(), dim=1).transpose(1, 2).cpu().numpy()  # (b, n, m)
                for k, j in enumerate(rows):
                    probs[j] = group[k]
            for j, i in enumerate(chunk):
                out.append(probs[j][_back_to_every_point(prepared[i], picks[i])])
        return out

    def predict_many(self, clouds: Sequence[np.ndarray], labels: Sequence[str | Sequence[str]],
                     batch_size: int = 16) -> list[np.ndarray]:
        """Each cloud scored over its own label list, in one backbone pass per ``batch_size``
        clouds: ``clouds[i]`` (N_i, 3) with ``labels[i]`` -> (N_i, m_i) probabilities, the same as
        ``predict(clouds[i], labels[i])`` one by one (the batched vector env's resets use it).
        Clouds and label lists are checked as in :meth:`predict`."""
        batch_size = check_batch_size(batch_size)
        if isinstance(labels, str) or len(labels) != len(clouds):
            raise ValueError(f"predict_many needs one label list per cloud: got {len(clouds)} clouds and "
                             f"labels {labels!r}")
        if len(clouds) == 0:
            raise ValueError("empty batch: give at least one point cloud")
        label_sets = [tuple(check_phrases(lab)) for lab in labels]
        checked = [_checked(p, f"clouds[{i}]") for i, p in enumerate(clouds)]
        return self._scores(checked, label_sets, batch_size)

    def predict(self, points: np.ndarray | Sequence[np.ndarray], labels: str | Sequence[str],
                batch_size: int = 16) -> np.ndarray | list[np.ndarray]:
        """Per-point probabilities over ``labels`` (softmax across the list).

        ``points``: one (N, 3) cloud -> (N, m) array; a (B, N, 3) array -> (B, N, m) array;
        a list of (N_i, 3) clouds -> a list of (N_i, m) arrays. Each cloud needs N >= 16 finite
        points within the float32 range; an empty batch (``[]`` or B = 0) is a ValueError.
        ``labels``: a list of phrases, or one str for one phrase (``"grasp"`` is ``["grasp"]``; a
        str with a comma is a ValueError); a list is taken as is.
        Outliers (see :func:`~openad_gym.perception.sampling.inlier_mask`) get the scores of
        their nearest sampled inlier.
        """
        labels = check_phrases(labels)
        batch_size = check_batch_size(batch_size)
        if isinstance(points, (list, tuple)):
            if not points:
                raise ValueError("empty batch: give at least one point cloud")
            clouds = [_checked(p, f"points[{i}]") for i, p in enumerate(points)]
            return self._scores(clouds, [tuple(labels)] * len(clouds), batch_size)
        arr = np.asarray(points)
        if arr.ndim == 3:
            if arr.shape[0] == 0:
                raise ValueError(f"empty batch: points has shape {arr.shape}; give at least one point cloud")
            clouds = [_checked(p, f"points[{i}]") for i, p in enumerate(arr)]
            return np.stack(self._scores(clouds, [tuple(labels)] * len(clouds), batch_size))
        return self._scores([_checked(arr, "points")], [tuple(labels)], batch_size)[0]

    def segment(self, points: np.ndarray, labels: str | Sequence[str]) -> np.ndarray:
        """(N,) index into ``labels`` of the most likely label of each point (labels as in
        :meth:`predict`)."""
        return self.predict(points, labels).argmax(1)
