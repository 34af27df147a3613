"""Evaluation of a detector on a split: OpenAD's metrics, per-class IoU, 3D AffordanceNet scores.

Every cloud goes through :meth:`AffordanceDetector.predict` (what users get); the label set is
``closed`` (the 19 training names), ``open`` (OpenAD's synonyms) or a file of phrases mapped to
the training classes. ``rotation="z"`` / ``"so3"`` rotates each test cloud at random (seeded) for
the rotation-robustness check. Held-out-category protocol: train with ``exclude_categories`` and
evaluate with ``categories`` set to those.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from openad_gym.affordance.augment import ROTATIONS, random_rotation
from openad_gym.affordance.dataset import TASKS, Split, load_split
from openad_gym.affordance.detector import AffordanceDetector, check_batch_size
from openad_gym.affordance.labelsets import LabelSet, resolve_label_set
from openad_gym.affordance.metrics import SegmentationScores, iou_table, soft_label_scores
from openad_gym.atomic import write_text
from openad_gym.vocabulary import AFFORDANCES, NUM_CLASSES, TRAIN_LABELS


@dataclass
class EvalConfig:
    """What to evaluate: data folder, split, task, label set, test-time rotation, categories."""

    data: str
    split: str = "test"
    task: str = "full_shape"
    labels: str = "closed"
    rotation: str = "none"
    categories: tuple[str, ...] = ()
    seed: int = 0
    batch_size: int = 16

    def __post_init__(self) -> None:
        self.categories = tuple(self.categories)
        if self.task not in TASKS:
            raise ValueError(f"unknown task {self.task!r}; use one of {', '.join(TASKS)}")
        if self.rotation not in ROTATIONS:
            raise ValueError(f"unknown rotation {self.rotation!r}; use one of {', '.join(ROTATIONS)}")
        check_batch_size(self.batch_size)
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")


def class_probabilities(probs: np.ndarray, label_set: LabelSet) -> np.ndarray:
    """(N, 19) class probabilities from (N, P) phrase probabilities (summed per class)."""
    out = np.zeros((len(probs), NUM_CLASSES), dtype=np.float32)
    np.add.at(out.T, np.asarray(label_set.classes), probs.T)
    return out


def evaluate_split(det: AffordanceDetector, split: Split, label_set: LabelSet, rotation: str = "none",
                   seed: int = 0, batch_size: int = 16, progress: bool = True,
                   soft_scores: bool = True) -> tuple[dict, SegmentationScores]:
    """Score ``det`` on every cloud of ``split``; returns (result dict, accumulated counts)."""
    batch_size = check_batch_size(batch_size)
    scores = SegmentationScores(NUM_CLASSES)
    classes = np.asarray(label_set.classes)
    have_soft = soft_scores and all(s is not None for s in split.soft)
    pred_soft, true_soft = [], []
    order = range(0, len(split), batch_size)
    for start in tqdm(order, desc=f"eval {label_set.name}", disable=not progress, leave=False):
        idx = range(start, min(start + batch_size, len(split)))
        clouds = []
        for i in idx:
            rot = random_rotation(np.random.default_rng([seed, i]), rotation)
            clouds.append((split.coords[i] @ rot.T).astype(np.float32))
        probs = det.predict(clouds, list(label_set.phrases), batch_size=batch_size)
        for i, p in zip(idx, probs):
            scores.update(classes[p.argmax(1)], split.labels[i])
            if have_soft:
                pred_soft.append(class_probabilities(p, label_set)[:, : len(AFFORDANCES)])
                true_soft.append(split.soft[i])
    summary = scores.summary()
    iou, acc, n = scores.iou(), scores.class_acc(), scores.confusion.sum(1)
    result = {
        "label_set": label_set.name,
        "phrases": list(label_set.phrases),
        "clouds": len(split),
        "points": int(n.sum()),
        **summary,
        "per_class": {
            name: {"phrase": label_set.phrase_of(c), "IoU": float(iou[c]), "Acc": float(acc[c]), "points": int(n[c])}
            for c, name in enumerate(TRAIN_LABELS)
        },
    }
    if have_soft and pred_soft:
        same = len({len(p) for p in pred_soft}) == 1
        if same:
            result["affordancenet"] = soft_label_scores(np.stack(pred_soft), np.stack(true_soft), AFFORDANCES)
    return result, scores


def evaluate(det: AffordanceDetector, cfg: EvalConfig, progress: bool = True) -> tuple[dict, str]:
    """Run one evaluation; returns the result dict (with the config) and a markdown report."""
    split = load_split(cfg.data, cfg.split, cfg.task, categories=cfg.categories or None)
    label_set = resolve_label_set(cfg.labels)
    result, scores = evaluate_split(det, split, label_set, cfg.rotation, cfg.seed, cfg.batch_size, progress)
    result["config"] = asdict(cfg)
    result["model"] = det.model.cfg.to_dict()
    md = report_markdown(result, scores, label_set)
    return result, md


def report_markdown(result: dict, scores: SegmentationScores, label_set: LabelSet) -> str:
    """A markdown report: headline metrics, per-class IoU table, 3D AffordanceNet means."""
    cfg = result.get("config", {})
    lines = [
        f"# Detector evaluation: {cfg.get('task', '')} {cfg.get('split', '')}, labels {label_set.name}"
        + (f", rotation {cfg['rotation']}" if cfg.get("rotation", "none") != "none" else ""),
        "",
        f"{result['clouds']} clouds, {result['points']} points.",
        "",
        "| mIoU | Acc | mAcc |",
        "|---:|---:|---:|",
        f"| {100 * result['mIoU']:.2f} | {100 * result['Acc']:.2f} | {100 * result['mAcc']:.2f} |",
        "",
        iou_table(scores, TRAIN_LABELS, [label_set.phrase_of(c) for c in range(NUM_CLASSES)]),
    ]
    anet = result.get("affordancenet", {}).get("mean")
    if anet:
        lines += ["", "3D AffordanceNet scores (mean over affordances present):", "",
                  "| AP | AUC | aIoU | MSE |", "|---:|---:|---:|---:|",
                  f"| {100 * anet['AP']:.2f} | {100 * anet['AUC']:.2f} | {100 * anet['aIoU']:.2f} | {anet['MSE']:.4f} |"]
    return "\n".join(lines) + "\n"


def write_results(result: dict, md: str, out: str | Path) -> tuple[Path, Path]:
    """Write ``out``.json and ``out``.md (``out`` without suffix)."""
    out = Path(out)
    return (write_text(out.with_suffix(".json"), json.dumps(result, indent=2)),
            write_text(out.with_suffix(".md"), md))
