"""Splits of a data folder as in-memory clouds for training and evaluation.

Reads with :class:`openad_gym.data.formats.OpenADDataset` (the project's datasets, OpenAD's
release, or 3D AffordanceNet files), keeps the clouds in the unit sphere, and optionally keeps or
drops categories (the held-out-category protocol).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from openad_gym.affordance.detector import MIN_POINTS
from openad_gym.data.formats import OpenADDataset, data_file, read_openad
from openad_gym.vocabulary import NUM_CLASSES, TRAIN_LABELS

TASKS: tuple[str, ...] = ("full_shape", "partial_view", "both")
"""``both``: the full shapes and the partial views of a split together."""


@dataclass
class Split:
    """One split: ``coords`` list of (N, 3) float32, ``labels`` list of (N,) int64 (TRAIN_LABELS
    indices), ``soft`` list of (N, 18) or None, ``categories`` and ``names`` (shape/view ids)."""

    coords: list[np.ndarray]
    labels: list[np.ndarray]
    soft: list[np.ndarray | None]
    categories: list[str]
    names: list[str]

    def __len__(self) -> int:
        return len(self.coords)

    def class_counts(self) -> np.ndarray:
        """(19,) number of points of each class over the split."""
        counts = np.zeros(NUM_CLASSES, dtype=np.int64)
        for lab in self.labels:
            counts += np.bincount(lab, minlength=NUM_CLASSES)[:NUM_CLASSES]
        return counts


def _category_key(name: str) -> str:
    return name.lower().replace("_", "").replace(" ", "")


def load_split(data: str | Path, split: str, task: str = "full_shape",
               categories: list[str] | tuple[str, ...] | None = None,
               exclude: list[str] | tuple[str, ...] | None = None, soft: bool = True) -> Split:
    """Clouds of ``split`` ('train' | 'val' | 'test') for ``task`` ('full_shape' | 'partial_view').

    ``categories`` keeps only those, ``exclude`` drops those (names compared case-insensitively).
    ``soft=False`` skips the soft labels of a built data set (training needs only the hard ones,
    and the soft files are four times larger).
    """
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; use one of {', '.join(TASKS)}")
    if task == "both":
        full = load_split(data, split, "full_shape", categories, exclude, soft)
        part = load_split(data, split, "partial_view", categories, exclude, soft)
        return Split(*(getattr(full, f) + getattr(part, f) for f in ("coords", "labels", "soft", "categories", "names")))
    partial = task == "partial_view"
    hard_file = Path(data) / "openad" / data_file("openad", split, partial)
    if not soft and hard_file.is_file():
        samples = read_openad(hard_file, partial, normalize=True)
        label_names = samples[0].label_names if samples else TRAIN_LABELS
        found = sorted({s.category for s in samples})
    else:
        ds = OpenADDataset(data, split, partial=partial, normalize=True)
        samples, label_names, found = ds.samples, ds.label_names, ds.categories
    if tuple(label_names) != TRAIN_LABELS:
        raise ValueError(f"{data}: label names {label_names} are not the 19 OpenAD classes")
    keep = {_category_key(c) for c in categories} if categories else None
    drop = {_category_key(c) for c in exclude} if exclude else set()
    known = {_category_key(c) for c in found}
    for c in (keep or set()) | drop:
        if c not in known:
            raise ValueError(f"category {c!r} is not in {data} {split}; it has {', '.join(found)}")
    out = Split([], [], [], [], [])
    for s in samples:
        key = _category_key(s.category)
        if (keep is not None and key not in keep) or key in drop:
            continue
        if len(s.coords) < MIN_POINTS:
            view = "" if s.view_id is None else f" view {s.view_id}"
            raise ValueError(f"{data} {split}: {s.shape_id}{view} has {len(s.coords)} points; the detector "
                             f"needs at least {MIN_POINTS} (rebuild the data with more --points)")
        out.coords.append(np.ascontiguousarray(s.coords, dtype=np.float32))
        out.labels.append(np.asarray(s.labels, dtype=np.int64))
        out.soft.append(s.soft)
        out.categories.append(s.category)
        out.names.append(s.shape_id if s.view_id is None else f"{s.shape_id}/{s.view_id}")
    if not out.coords:
        raise ValueError(f"{data}: no clouds left in {split} ({task}) after the category filter")
    return out
