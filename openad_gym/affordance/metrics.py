"""Segmentation metrics: OpenAD's mIoU / Acc / mAcc and 3D AffordanceNet's soft-label scores.

OpenAD (Nguyen et al. 2023, as its released evaluation code): each point is predicted the argmax
over the label set; correct counts, ground-truth counts and union counts are summed over every
point of the whole split;
mIoU is the mean over *all* classes (``none`` included, absent classes scoring 0) of
I_c / (U_c + 1e-6); Acc is overall point accuracy; mAcc the mean over all classes of
I_c / (n_c + 1e-6).

3D AffordanceNet: per affordance, over the shapes that carry it (binarised ground truth at 0.5
has a positive point), the points' predicted scores give AP, AUC, aIoU (mean IoU over the 20
thresholds ``linspace(0, 1, 20)``) and MSE against the soft ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import rankdata


@dataclass
class SegmentationScores:
    """Per-point counts accumulated over a split; ``num_classes`` fixed at creation."""

    num_classes: int
    confusion: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if self.num_classes < 1:
            raise ValueError(f"num_classes must be >= 1, got {self.num_classes}")
        self.confusion = np.zeros((self.num_classes, self.num_classes), dtype=np.int64)

    def update(self, pred: np.ndarray, target: np.ndarray) -> None:
        """Add predicted and true class indices of any shape (same shape)."""
        pred = np.asarray(pred).reshape(-1).astype(np.int64)
        target = np.asarray(target).reshape(-1).astype(np.int64)
        if pred.shape != target.shape:
            raise ValueError(f"pred has {pred.size} points, target {target.size}")
        for name, a in (("pred", pred), ("target", target)):
            if a.size and (a.min() < 0 or a.max() >= self.num_classes):
                raise ValueError(f"{name} holds class indices outside [0, {self.num_classes})")
        self.confusion += np.bincount(target * self.num_classes + pred,
                                      minlength=self.num_classes ** 2).reshape(self.num_classes, -1)

    def merge(self, other: "SegmentationScores") -> None:
        """Add the counts of another accumulator (e.g. from another process)."""
        self.confusion += other.confusion

    @property
    def intersection(self) -> np.ndarray:
        return np.diag(self.confusion).astype(np.float64)

    @property
    def union(self) -> np.ndarray:
        return self.confusion.sum(0) + self.confusion.sum(1) - self.intersection

    def iou(self) -> np.ndarray:
        """(C,) per-class IoU, I / (U + 1e-6)."""
        return self.intersection / (self.union + 1e-6)

    def class_acc(self) -> np.ndarray:
        """(C,) per-class recall, I / (n + 1e-6)."""
        return self.intersection / (self.confusion.sum(1) + 1e-6)

    def summary(self) -> dict[str, float]:
        """``mIoU``, ``Acc``, ``mAcc`` as fractions (OpenAD's definitions)."""
        total = self.confusion.sum()
        return {
            "mIoU": float(self.iou().mean()),
            "Acc": float(self.intersection.sum() / total) if total else 0.0,
            "mAcc": float(self.class_acc().mean()),
        }


def iou_table(scores: SegmentationScores, names: list[str] | tuple[str, ...],
              shown: list[str] | tuple[str, ...] | None = None) -> str:
    """Markdown table of per-class IoU, accuracy and point count (percent)."""
    if len(names) != scores.num_classes:
        raise ValueError(f"{len(names)} names for {scores.num_classes} classes")
    shown = shown or names
    iou, acc, n = scores.iou(), scores.class_acc(), scores.confusion.sum(1)
    lines = ["| class | label | IoU | Acc | points |", "|---|---|---:|---:|---:|"]
    for i, (name, label) in enumerate(zip(names, shown)):
        lines.append(f"| {name} | {label} | {100 * iou[i]:.2f} | {100 * acc[i]:.2f} | {n[i]} |")
    s = scores.summary()
    lines.append(f"| **all** | | **{100 * s['mIoU']:.2f}** | **{100 * s['mAcc']:.2f}** | {n.sum()} |")
    return "\n".join(lines)


def average_precision(scores: np.ndarray, positive: np.ndarray) -> float:
    """Area under the precision-recall step curve (as scikit-learn's ``average_precision_score``)."""
    scores = np.asarray(scores, dtype=np.float64).ravel()
    positive = np.asarray(positive, dtype=bool).ravel()
    n_pos = positive.sum()
    if n_pos == 0:
        return float("nan")
    order = np.argsort(-scores, kind="mergesort")
    s, y = scores[order], positive[order]
    last = np.r_[np.nonzero(np.diff(s))[0], len(s) - 1]  # last index of each distinct score
    tp = np.cumsum(y)[last]
    fp = (last + 1) - tp
    precision = tp / (tp + fp)
    recall = tp / n_pos
    return float(np.sum(np.diff(np.r_[0.0, recall]) * precision))


def roc_auc(scores: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve by the rank-sum formula (ties count one half)."""
    scores = np.asarray(scores, dtype=np.float64).ravel()
    positive = np.asarray(positive, dtype=bool).ravel()
    n_pos, n_neg = positive.sum(), (~positive).sum()
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = rankdata(scores)
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def mean_iou_over_thresholds(scores: np.ndarray, positive: np.ndarray, steps: int = 20) -> float:
    """3D AffordanceNet's aIoU: IoU of ``scores >= t`` vs ``positive``, averaged over linspace(0, 1, steps)."""
    scores = np.asarray(scores, dtype=np.float64).ravel()
    positive = np.asarray(positive, dtype=bool).ravel()
    ious = []
    for t in np.linspace(0.0, 1.0, steps):
        pred = scores >= t
        inter = np.logical_and(pred, positive).sum()
        union = np.logical_or(pred, positive).sum()
        ious.append(inter / union if union else 0.0)
    return float(np.mean(ious))


def soft_label_scores(pred: np.ndarray, soft: np.ndarray, names: list[str] | tuple[str, ...],
                      threshold: float = 0.5) -> dict[str, dict[str, float]]:
    """3D AffordanceNet's per-affordance AP / AUC / aIoU / MSE and their means.

    ``pred`` and ``soft`` are (S, N, A) predicted scores and soft ground truth in [0, 1] for ``A``
    affordances named by ``names``; shapes without an affordance are skipped for it.
    Returns ``{name: {AP, AUC, aIoU, MSE, shapes}, ..., "mean": {AP, AUC, aIoU, MSE}}``.
    """
    pred, soft = np.asarray(pred, dtype=np.float64), np.asarray(soft, dtype=np.float64)
    if pred.shape != soft.shape or pred.ndim != 3 or pred.shape[2] != len(names):
        raise ValueError(f"pred {pred.shape} and soft {soft.shape} must both be (S, N, {len(names)})")
    out: dict[str, dict[str, float]] = {}
    for a, name in enumerate(names):
        gt = soft[:, :, a] >= threshold
        keep = gt.any(1)
        if not keep.any():
            continue
        p, g, s = pred[keep, :, a], gt[keep], soft[keep, :, a]
        out[name] = {"AP": average_precision(p, g), "AUC": roc_auc(p, g),
                     "aIoU": mean_iou_over_thresholds(p, g), "MSE": float(((p - s) ** 2).mean()),
                     "shapes": int(keep.sum())}
    if out:
        out["mean"] = {k: float(np.nanmean([v[k] for v in out.values()])) for k in ("AP", "AUC", "aIoU", "MSE")}
    return out
